//! Failures placed by path position (`[[failure]] at_path_m`, issue 27), end to end:
//!
//! - the cable fails at the first plant tick at which the true end-effector's progress
//!   along the path (`path_s_m`) reaches the position: every earlier row's `path_s_m` is
//!   short of it, the health is 1 up to that tick and below 1 after it, and `metrics.json`
//!   reports that tick as the onset, with the progress there;
//! - the run is the run with the failure at that time (`at_s`), byte for byte, and
//!   `launch` ≡ `simulate` with it, impairments on;
//! - a position beyond the path's end, both placements in one entry, and neither, are
//!   refused by name; a position the run never reaches is a failure that never happened.

mod common;

use std::path::{Path, PathBuf};

use common::{Output, assert_same_csv, metrics, read, refused_scenario};

const SHORT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml");
/// A position the short run (20 s at 5 mm/s) passes at about 9.8 s, before its own 10 s.
const AT: f64 = 0.05;

fn scratch(name: &str) -> PathBuf {
    common::scratch_dir("placed", name)
}

fn run(args: &[&str]) -> Output {
    common::rcdpr_ok(args)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `timeseries.csv` as (header, rows).
fn series(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = String::from_utf8(read(dir, "timeseries.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_owned).collect();
    let rows = lines.map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect()).collect();
    (header, rows)
}

#[test]
fn the_cable_fails_at_the_tick_the_position_is_reached_and_the_run_is_that_of_its_time() {
    let placed = format!("failure[0].at_path_m={AT}");
    let sim = scratch("sim");
    run(&["simulate", SHORT, "--set", &placed, "--out", s(&sim)]);
    let m = metrics(&sim);
    let f = &m["failures"][0];
    let onset = f["at_s"].as_f64().expect("the failure happened");
    let at_path = f["at_path_m"].as_f64().unwrap();
    assert!(onset > 5.0 && onset < 10.0, "onset {onset} s");
    // At most one tick's travel (5 mm/s × 1 ms, plus the noise's wiggle) past the position.
    assert!((AT..AT + 1e-4).contains(&at_path), "progress at onset {at_path} m");
    assert!((onset * 1000.0 - (onset * 1000.0).round()).abs() < 1e-9, "onset {onset} is a tick");

    let (h, rows) = series(&sim);
    let col = |name: &str| h.iter().position(|c| c == name).unwrap_or_else(|| panic!("no column {name}"));
    let (t, ps, health) = (col("t_s"), col("path_s_m"), col("health_A"));
    for r in &rows {
        if r[t] < onset {
            assert!(r[ps] < AT, "at t = {} s, before the onset, path_s = {} m already reached {AT}", r[t], r[ps]);
        }
        if r[t] <= onset {
            assert_eq!(r[health], 1.0, "health before the onset, t = {}", r[t]);
        } else {
            assert!(r[health] < 1.0, "health after the onset, t = {}", r[t]);
        }
    }

    // The same run as the failure at that time.
    let timed = scratch("timed");
    run(&["simulate", SHORT, "--set", &format!("failure[0].at_s={onset}"), "--out", s(&timed)]);
    assert_same_csv(&read(&sim, "timeseries.csv"), &read(&timed, "timeseries.csv"), "at_path_m vs its at_s");
    assert_eq!(metrics(&timed)["failures"], m["failures"]);
}

#[test]
fn launch_places_it_as_simulate_does_with_impairments_on() {
    let dir = scratch("launch");
    let text = std::fs::read_to_string(SHORT).unwrap()
        + "\n[[impairment]]\nchannel = \"estimate\"\ndelay_ms = 7.0\njitter_ms = 2.0\ndrop_prob = 0.01\n\
           \n[[impairment]]\nchannel = \"command\"\ndelay_ms = 5.0\n";
    let scenario = dir.join("short-placed.toml");
    std::fs::write(&scenario, text).unwrap();
    let placed = format!("failure[0].at_path_m={AT}");
    let (sim, launch) = (dir.join("sim"), dir.join("launch"));
    run(&["simulate", s(&scenario), "--set", &placed, "--out", s(&sim)]);
    let id = format!("t{}-placed", std::process::id());
    run(&["launch", s(&scenario), "--set", &placed, "--out", s(&launch), "--run-id", &id]);
    assert_same_csv(&read(&sim, "timeseries.csv"), &read(&launch, "timeseries.csv"), "launch vs simulate");
    assert_eq!(metrics(&sim)["failures"], metrics(&launch)["failures"]);
    assert!(metrics(&sim)["failures"][0]["at_s"].as_f64().is_some());
    let resolved = String::from_utf8(read(&launch, "scenario.toml")).unwrap();
    assert!(resolved.contains("at_path_m = 0.05") && !resolved.contains("at_s = 10.0"), "{resolved}");
}

#[test]
fn a_position_never_reached_is_a_failure_that_never_happened() {
    let dir = scratch("never");
    let o = run(&["simulate", SHORT, "--set", "failure[0].at_path_m=0.3", "--out", s(&dir)]);
    let m = metrics(&dir);
    let f = &m["failures"][0];
    assert!(f["at_s"].is_null() && f["detected_at_s"].is_null() && f["recovery_time_s"].is_null(), "{f}");
    assert!(o.stdout.contains("cable A: never failed (the run did not reach its at_path_m)"), "{}", o.stdout);
    let (h, rows) = series(&dir);
    let health = h.iter().position(|c| c == "health_A").unwrap();
    assert!(rows.iter().all(|r| r[health] == 1.0));
}

#[test]
fn bad_placements_are_refused_by_name() {
    let text = std::fs::read_to_string(SHORT).unwrap();
    let beyond = refused_scenario(&text, "short.toml", &["failure[0].at_path_m=5"]);
    assert!(beyond.contains("failure[0].at_path_m") && beyond.contains("path length"), "{beyond}");
    let negative = refused_scenario(&text, "short.toml", &["failure[0].at_path_m=-0.1"]);
    assert!(negative.contains("failure[0].at_path_m"), "{negative}");
    let both = text.replace("at_s = 10.0", "at_s = 10.0\nat_path_m = 0.05");
    assert_ne!(both, text);
    let e = refused_scenario(&both, "short.toml", &[]);
    assert!(e.contains("failure[0].at_path_m") && e.contains("not both"), "{e}");
    let neither = text.replace("at_s = 10.0", "");
    let e = refused_scenario(&neither, "short.toml", &[]);
    assert!(e.contains("failure[0].at_s") && e.contains("at_path_m"), "{e}");
    // One --set replaces the other placement, each way.
    let moved = rcdpr::scenario::parse(&text, "short.toml", "short", &["failure[0].at_path_m=0.05".into()]).unwrap();
    assert!(moved.failures.is_empty() && moved.path_failures.len() == 1);
    let back =
        rcdpr::scenario::parse(&both, "short.toml", "short", &["failure[0].at_s=3".into()]).expect("at_s replaces");
    assert_eq!(back.failures[0].at_s, 3.0);
    assert!(back.path_failures.is_empty());
}
