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
    ] {
        let r = start(&args).finish();
        assert_eq!(r.status.code(), Some(2), "{}", r.describe());
        assert!(r.stderr.contains(what), "{what}: {}", r.describe());
    }
    let runs = std::fs::read_dir(&out).map_or(0, |d| d.filter(|e| e.as_ref().is_ok_and(|e| e.path().is_dir())).count());
    assert_eq!(runs, 0, "nothing ran");
}

/// `rcdpr stress` on the short scenario with two delays and two seeds: `stress.csv` with four
/// rows per design and a `stress.html`.
#[test]
fn stress_with_two_delays_and_two_seeds_writes_four_rows_per_design() {
    let out = scratch("stress");
    let o = out.to_str().unwrap();
    let r = ok(start(&[
        "stress",
        SHORT,
        "--set",
        "run.duration_s=12",
        "--channel",
        "estimate",
        "--delay-ms",
        "0,20",
        "--seeds",
        "2",
        "--out",
        o,
    ])
    .finish());
    let (header, rows) = csv(&out.join("stress.csv"));
    assert!(header.starts_with("design,delay_ms,jitter_ms,drop_prob,seed,run,status,"), "{header}");
    for d in ["paper", "predict"] {
        assert_eq!(rows.iter().filter(|r| r.starts_with(&format!("{d},"))).count(), 4, "{rows:?}");
    }
    assert!(std::fs::read_to_string(out.join("stress.html")).unwrap().contains("Detection delay"));
    assert!(r.stdout.contains("holds up to (pass rate ≥ 95 %)"), "{}", r.stdout);
}
