//! `rcdpr bench ipc` with a small sample count: `ipc.json` is valid and sane (every series
//! of both modes, as many samples as asked, ordered percentiles within the histogram's
//! range, histograms that count every sample, the payload sizes of the wire's types) and
//! `ipc.svg` is an SVG.

mod common;

use std::process::Command;

#[test]
fn bench_ipc_writes_a_sane_ipc_json() {
    let dir = std::env::temp_dir().join(format!("rcdpr-bench-ipc-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rcdpr"));
    cmd.args(["bench", "ipc", "--samples", "301", "--out"]).arg(&dir);
    let out = common::spawn(cmd, "rcdpr bench ipc".into()).finish();
    assert!(out.status.success(), "{}", out.describe());
    assert!(out.stdout.contains("one-way / plain one-way: p50 "), "{}", out.describe());

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("ipc.json")).unwrap()).expect("ipc.json is JSON");
    assert_eq!(json["samples"], 301);
    let edges: Vec<f64> = json["histogram_edges_us"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(edges.windows(2).all(|w| w[0] < w[1]), "increasing bin edges");
    let bytes = &json["payload_bytes"];
    assert_eq!(bytes["measurement"], size_of::<rcdpr_bridge::Measurement>());
    assert_eq!(bytes["estimate"], size_of::<rcdpr_bridge::Estimate>());
    assert_eq!(bytes["plain_ping"], bytes["measurement"]);
    assert_eq!(bytes["plain_pong"], bytes["estimate"]);
    for mode in ["event", "polling"] {
        let m = &json["modes"][mode];
        for series in ["one_way", "round_trip", "plain_one_way", "plain_round_trip"] {
            let s = &m[series];
            let f = |k: &str| s[k].as_f64().unwrap_or_else(|| panic!("{mode}.{series}.{k}: {s}"));
            assert_eq!(s["n"], 301, "{mode}.{series}");
            let q = [f("p50_us"), f("p90_us"), f("p99_us"), f("p999_us"), f("max_us")];
            assert!(q[0] > 0.0 && q.windows(2).all(|w| w[0] <= w[1]), "{mode}.{series}: {q:?}");
            // Far below the peer timeout: a latency of seconds would be a broken bench.
            assert!(q[4] < 5e6, "{mode}.{series}: max {} µs", q[4]);
            assert!(f("mean_us") >= q[0] * 0.1 && f("mean_us") <= q[4], "{mode}.{series}");
            let counts: Vec<u64> = s["histogram"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
            assert_eq!(counts.len(), edges.len() - 1);
            assert_eq!(counts.iter().sum::<u64>(), 301, "{mode}.{series}: every sample in the histogram");
        }
        // A round trip is at least one hand-over longer than a one-way hop, at the median.
        assert!(m["round_trip"]["p50_us"].as_f64() > m["one_way"]["p50_us"].as_f64(), "{mode}: {m}");
        assert!(m["one_way_p50_over_plain"].as_f64().is_some_and(|r| r > 0.0), "{mode}: {m}");
        assert!(m["one_way_p99_over_plain"].as_f64().is_some_and(|r| r > 0.0), "{mode}: {m}");
    }
    let svg = std::fs::read_to_string(dir.join("ipc.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.ends_with("</svg>") && svg.contains("plain_one_way"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_ipc_refuses_a_bad_sample_count() {
    for bad in ["0", "-1", "x", "1e3"] {
        let out = Command::new(env!("CARGO_BIN_EXE_rcdpr"))
            .args(["bench", "ipc", "--out", "/nonexistent", &format!("--samples={bad}")])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "--samples {bad}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("--samples"), "--samples {bad}");
    }
}
