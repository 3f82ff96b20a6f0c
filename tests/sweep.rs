//! `rcdpr sweep` and `rcdpr stress` end to end, with real processes: the sweep starts one
//! `rcdpr simulate` child per run. Every command runs under the watchdog of
//! `tests/common` (a hang fails the test), in a directory of its own; nothing is asserted
//! about wall-clock time.
//!
//! The short scenario cut to 12 s, cable A failing at 8 s, keeps each run small (and leaves
//! a feedforward-only run, slower along the path, the time to reach where its run failed); the grid
//! `model.noise_scale=0,1` × seeds 1..2 gives four rows, and six runs: the two noisy
//! ones each have their feedforward-only run for the §6.3 checks (run after them, each
//! failure placed where theirs happened), the noise-off ones judge none (issue 5's
//! noise-off requirements).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use common::Output;

const BIN: &str = env!("CARGO_BIN_EXE_rcdpr");
const SHORT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml");

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn start(args: &[&str]) -> common::Running {
    let mut cmd = Command::new(BIN);
    cmd.args(args);
    common::spawn(cmd, format!("rcdpr {}", args.join(" ")))
}

fn ok(o: Output) -> Output {
    assert!(o.status.success(), "expected success, got {}", o.describe());
    o
}

/// The sweep of the tests over `out`, with extra arguments (e.g. `--shard 1/2`, `--jobs 2`).
fn sweep_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec![
        "sweep",
        SHORT,
        "--set",
        "run.duration_s=12",
        "--set",
        "failure[0].at_s=8",
        "--grid",
        "model.noise_scale=0,1",
        "--seeds",
        "1..2",
        "--out",
        out,
    ];
    a.extend_from_slice(extra);
    a
}

/// `(header, rows)` of a CSV file.
fn csv(path: &Path) -> (String, Vec<String>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    let mut lines = text.lines().map(String::from);
    let header = lines.next().expect("a header");
    (header, lines.collect())
}

/// The whole sweep, once per test binary: its directory and what it printed.
fn whole() -> &'static (PathBuf, Output) {
    static RUN: OnceLock<(PathBuf, Output)> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = scratch("whole");
        let o = ok(start(&sweep_args(out.to_str().unwrap(), &["--jobs", "2"])).finish());
        (out, o)
    })
}

fn column(header: &str, name: &str) -> usize {
    header.split(',').position(|h| h == name).unwrap_or_else(|| panic!("no column {name} in {header}"))
}

/// A row's fields, quoted fields (the run names hold commas) kept whole.
fn fields(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut q) = (Vec::new(), String::new(), false);
    for c in line.chars() {
        match c {
            '"' => q = !q,
            ',' if !q => out.push(std::mem::take(&mut cur)),
            c => cur.push(c),
        }
    }
    out.push(cur);
    out
}

#[test]
fn two_values_and_two_seeds_give_four_rows_and_a_rerun_runs_nothing() {
    let (out, first) = whole();
    assert!(first.stdout.contains("6 runs, 0 done already, 6 to run"), "{}", first.stdout);
    let (header, rows) = csv(&out.join("sweep.csv"));
    assert_eq!(rows.len(), 4, "{rows:?}");
    let (noise, seed, status, ff) = (
        column(&header, "model.noise_scale"),
        column(&header, "seed"),
        column(&header, "status"),
        column(&header, "ff_only.run"),
    );
    for c in ["cross_track_rms_m", "A.detection_delay_s", "req.A.detection_delay_s", "all_met"] {
        column(&header, c);
    }
    let got: Vec<(String, String, String, String)> = rows
        .iter()
        .map(|r| {
            let f = fields(r);
            (f[noise].clone(), f[seed].clone(), f[status].clone(), f[ff].clone())
        })
        .collect();
    let want = |n: &str, s: &str, ff: &str| (n.to_string(), s.to_string(), "ok".to_string(), ff.to_string());
    assert_eq!(
        got,
        [
            want("0", "1", ""),
            want("0", "2", ""),
            want("1", "1", "ff-only,model.noise_scale=1,seed=1"),
            want("1", "2", "ff-only,model.noise_scale=1,seed=2"),
        ]
    );
    // Each run is an `rcdpr simulate` of the resolved scenario in its own directory.
    let run = out.join("model.noise_scale=1,seed=2");
    let m: serde_json::Value = serde_json::from_slice(&std::fs::read(run.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(
        (m["seed"].as_u64(), m["noise_scale"].as_f64(), m["sim_time_s"].as_f64()),
        (Some(2), Some(1.0), Some(12.0))
    );
    // §6.3 at the same place: the feedforward-only run fails the cable where its run did
    // (at its run's `at_path_m`, within one tick's travel: 5 mm/s × 1 ms plus the wiggle).
    let ff_m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("ff-only,model.noise_scale=1,seed=2/metrics.json")).unwrap())
            .unwrap();
    let (at, ff_at) =
        (m["failures"][0]["at_path_m"].as_f64().unwrap(), ff_m["failures"][0]["at_path_m"].as_f64().unwrap());
    assert!(
        ff_at >= at && ff_at - at < 1e-4,
        "the run failed at {at} m along the path, its feedforward-only run at {ff_at} m"
    );
    assert_eq!(m["failures"][0]["at_s"].as_f64(), Some(8.0));
    assert_ne!(ff_m["failures"][0]["at_s"].as_f64(), Some(8.0), "placed by position, not time: {ff_m}");
    let ff_scenario = std::fs::read_to_string(out.join("ff-only,model.noise_scale=1,seed=2/scenario.toml")).unwrap();
    assert!(ff_scenario.contains(&format!("at_path_m = {at:?}")), "{ff_scenario}");
    assert!(run.join("timeseries.csv").is_file() && !run.join("run.mcap").exists(), "run.mcap removed by default");
    let html = std::fs::read_to_string(out.join("sweep.html")).unwrap();
    assert!(
        html.contains("<svg")
            && html.contains("Requirements against model.noise_scale")
            && html.contains("Requirements against seed")
    );
    assert!(first.stdout.contains("runs met every requirement"), "{}", first.stdout);

    let stamp = |p: &Path| std::fs::metadata(p.join("metrics.json")).unwrap().modified().unwrap();
    let before = stamp(&run);
    let again = ok(start(&sweep_args(out.to_str().unwrap(), &["--jobs", "2"])).finish());
    assert!(again.stdout.contains("6 runs, 6 done already, 0 to run"), "{}", again.stdout);
    assert_eq!(stamp(&run), before, "a finished run is not redone");
    assert_eq!(csv(&out.join("sweep.csv")), (header, rows), "the same table");
    // The same directory with another configuration is refused (exit 2), nothing run.
    let mut other = sweep_args(out.to_str().unwrap(), &[]);
    other[3] = "run.duration_s=13";
    let r = start(&other).finish();
    assert_eq!(r.status.code(), Some(2), "{}", r.describe());
    assert!(r.stderr.contains("another configuration"), "{}", r.describe());
    assert_eq!(stamp(&run), before);
}

#[test]
fn two_shards_give_the_rows_of_the_whole_sweep() {
    let out = scratch("shards");
    let o = out.to_str().unwrap();
    // Both shards at once, one job each, into one directory.
    let a = start(&sweep_args(o, &["--shard", "1/2", "--jobs", "1"]));
    let b = start(&sweep_args(o, &["--shard", "2/2", "--jobs", "1"]));
    let (a, b) = (ok(a.finish()), ok(b.finish()));
    assert!(
        a.stdout.contains("(shard 1/2): 3 runs") && b.stdout.contains("(shard 2/2): 3 runs"),
        "{}\n{}",
        a.stdout,
        b.stdout
    );
    let (h1, r1) = csv(&out.join("sweep.shard-1-of-2.csv"));
    let (h2, r2) = csv(&out.join("sweep.shard-2-of-2.csv"));
    assert_eq!(h1, h2);
    assert_eq!((r1.len(), r2.len()), (2, 2));
    assert!(!out.join("sweep.csv").exists(), "a shard writes only its own rows");
    // The merge: the same command without --shard runs nothing and writes the whole table.
    let merged = ok(start(&sweep_args(o, &[])).finish());
    assert!(merged.stdout.contains("6 done already, 0 to run"), "{}", merged.stdout);
    let (h, rows) = csv(&out.join("sweep.csv"));
    assert_eq!(h, h1);
    let mut shards: Vec<String> = r1.into_iter().chain(r2).collect();
    shards.sort();
    let mut sorted = rows.clone();
    sorted.sort();
    assert_eq!(sorted, shards);
    // And the rows are those of the unsharded sweep, but for the wall time of each run.
    let (wh, wrows) = csv(&whole().0.join("sweep.csv"));
    assert_eq!(wh, h);
    let skip: Vec<usize> = h
        .split(',')
        .enumerate()
        .filter(|(_, c)| c.ends_with("wall_time_s") || c.ends_with("realtime_factor"))
        .map(|(i, _)| i)
        .collect();
    assert_eq!(skip.len(), 4, "wall time and real-time factor of the run and of its feedforward-only run");
    let strip = |r: &String| -> Vec<String> {
        fields(r).into_iter().enumerate().filter(|(i, _)| !skip.contains(i)).map(|(_, f)| f).collect()
    };
    assert_eq!(rows.iter().map(strip).collect::<Vec<_>>(), wrows.iter().map(strip).collect::<Vec<_>>());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_sweep_and_stress_input_is_refused_by_name_before_anything_runs() {
    let out = scratch("bad");
    let o = out.to_str().unwrap();
    for (args, what) in [
        (vec!["sweep", SHORT, "--grid", "model.noise_scale=0,-1", "--out", o], "noise_scale"),
        (vec!["sweep", SHORT, "--grid", "model.noise_scale", "--out", o], "--grid"),
        (vec!["sweep", SHORT, "--seeds", "3..1", "--out", o], "--seeds"),
        (
            vec!["sweep", SHORT, "--set", "requirements.speed_rms_error_mps=-1", "--out", o],
            "requirements.speed_rms_error_mps",
        ),
        (vec!["stress", SHORT, "--delay-ms", "0,x", "--seeds", "2", "--out", o], "--delay-ms"),
        (vec!["stress", SHORT, "--designs", "paper,lqr", "--seeds", "2", "--out", o], "--designs"),
        (vec!["stress", SHORT, "--drop", "0,1.5", "--seeds", "2", "--out", o], "--drop"),
        (vec!["stress", SHORT, "--channel", "estimate,truth", "--seeds", "2", "--out", o], "--channel"),
        (vec!["stress", SHORT, "--channel", "all,command,all", "--seeds", "2", "--out", o], "--channel"),
    ] {
        let r = start(&args).finish();
        assert_eq!(r.status.code(), Some(2), "{}", r.describe());
        assert!(r.stderr.contains(what), "{what}: {}", r.describe());
    }
    let runs = std::fs::read_dir(&out).map_or(0, |d| d.filter(|e| e.as_ref().is_ok_and(|e| e.path().is_dir())).count());
    assert_eq!(runs, 0, "nothing ran");
}

/// `rcdpr stress` on the short scenario with two delays, three seeds and two channels, one
/// of them `all`: `stress.csv` with a channel column and six rows per design and channel,
/// the zero-delay run shared by both channels, the `all` runs' delay split 7/7/6 over the
/// links, a verdict line and a paired table per design and channel, and `stress.html`.
#[test]
fn stress_over_two_channels_one_of_them_all_writes_rows_paired_changes_and_a_page() {
    let out = scratch("stress");
    let o = out.to_str().unwrap();
    let r = ok(start(&[
        "stress",
        SHORT,
        "--set",
        "run.duration_s=12",
        "--channel",
        "estimate,all",
        "--delay-ms",
        "0,20",
        "--seeds",
        "3",
        "--out",
        o,
    ])
    .finish());
    let (header, rows) = csv(&out.join("stress.csv"));
    assert!(header.starts_with("design,channel,delay_ms,jitter_ms,drop_prob,seed,run,status,"), "{header}");
    assert_eq!(rows.len(), 2 * 2 * 2 * 3, "{rows:?}");
    for d in ["paper", "predict"] {
        for c in ["estimate", "all"] {
            let head = format!("{d},{c},");
            assert_eq!(rows.iter().filter(|r| r.starts_with(&head)).count(), 6, "{head}: {rows:?}");
        }
    }
    let (run, status, channel) = (column(&header, "run"), column(&header, "status"), column(&header, "channel"));
    let rows: Vec<Vec<String>> = rows.iter().map(|r| fields(r)).collect();
    assert!(rows.iter().all(|f| f[status] == "ok"), "{rows:?}");
    // Both channels at 0 ms are one configuration: one run, named after the first channel,
    // whose row each channel's line holds; at 20 ms each channel has its own.
    let find = |d: &str, c: &str, delay: &str, seed: &str| -> &Vec<String> {
        rows.iter().find(|f| f[0] == d && f[channel] == c && f[2] == delay && f[5] == seed).expect("a row")
    };
    for d in ["paper", "predict"] {
        for seed in ["1", "2", "3"] {
            let (e0, a0) = (find(d, "estimate", "0", seed), find(d, "all", "0", seed));
            assert_eq!(a0[run], format!("design={d},channel=estimate,delay_ms=0,jitter_ms=0,drop_prob=0,seed={seed}"));
            assert_eq!(a0[run], e0[run]);
            assert_eq!(a0[channel + 1..], e0[channel + 1..], "the same run, the same numbers");
            assert_ne!(find(d, "all", "20", seed)[run], find(d, "estimate", "20", seed)[run]);
        }
    }
    assert!(!out.join("design=paper,channel=all,delay_ms=0,jitter_ms=0,drop_prob=0,seed=1").exists());
    // 2 designs × 3 seeds × (the shared 0 ms run + one per channel at 20 ms), each with its
    // feedforward-only run: 36 (without the sharing, 24 + 18).
    assert!(r.stdout.contains("sweep: 36 runs, 0 done already, 36 to run"), "{}", r.stdout);
    // `all` at 20 ms: 7, 7 and 6 ms on the measurement, estimate and command links.
    let all20 = out.join("design=paper,channel=all,delay_ms=20,jitter_ms=0,drop_prob=0,seed=1");
    let resolved: toml::Table = toml::from_str(&std::fs::read_to_string(all20.join("scenario.toml")).unwrap()).unwrap();
    let entries: Vec<(String, f64)> = resolved["impairment"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| (e["channel"].as_str().unwrap().to_string(), e["delay_ms"].as_float().unwrap()))
        .collect();
    let want = [("measurement", 7.0), ("estimate", 7.0), ("command", 6.0)].map(|(c, d)| (c.to_string(), d));
    assert_eq!(entries, want);
    let m = common::metrics(&all20);
    assert_eq!(m["impairments"]["command"]["age_at_release_max_ms"].as_f64(), Some(6.0), "{}", m["impairments"]);
    assert_eq!(m["impairments"]["measurement"]["age_at_release_max_ms"].as_f64(), Some(7.0));
    // The verdict and the paired changes per design and channel.
    for line in ["paper on estimate", "paper on all", "predict on estimate", "predict on all"] {
        assert_eq!(r.stdout.lines().filter(|l| l.starts_with(line)).count(), 2, "{line}: held + paired: {}", r.stdout);
    }
    assert!(r.stdout.contains("holds up to (pass rate ≥ 95 %)"), "{}", r.stdout);
    assert!(r.stdout.contains("paired change against delay_ms = 0, the same design, channel and seed"), "{}", r.stdout);
    assert!(r.stdout.contains("n=3"), "three seeds paired: {}", r.stdout);
    let html = std::fs::read_to_string(out.join("stress.html")).unwrap();
    for want in ["Detection delay", "paper on all", "predict on estimate", "Requirements against channel"] {
        assert!(html.contains(want), "stress.html: no {want}");
    }
    let _ = std::fs::remove_dir_all(&out);
}
