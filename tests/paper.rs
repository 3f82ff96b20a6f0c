//! The paper scenario end to end in one process (`rcdpr simulate`'s code path).
//!
//! - `golden_paper_run` pins what the shipped `scenarios/paper.toml` (Table-1 noise, seed 1)
//!   produces: the judged metrics and a SHA-256 of `timeseries.csv`. It guards the whole
//!   chain — plant, estimator, controller, recorder — against unintended change: any change
//!   of behaviour, however small, moves the digest. When a change is intended, rerun
//!   `rcdpr simulate scenarios/paper.toml --out out/paper`, check the new numbers against the
//!   requirements of issue 5, and update the pins here in the same commit.
//! - `noise_off_paper_run_meets_the_requirements` checks issue 5's requirements for the
//!   paper path and failures without noise (`model.noise_scale = 0`).

use std::path::PathBuf;

use rcdpr::scenario;
use sha2::{Digest, Sha256};

fn run(overrides: &[&str], tag: &str) -> (rcdpr::record::Metrics, PathBuf) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/paper.toml");
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let s = scenario::load(std::path::Path::new(path), &overrides).expect("paper scenario");
    let out = std::env::temp_dir().join(format!("rcdpr-paper-{tag}-{}", std::process::id()));
    let (m, report) = rcdpr::simulate::simulate(&s, &out).expect("simulate");
    assert!(report.exists());
    (m, out)
}

fn close(name: &str, got: f64, pinned: f64) {
    assert!((got - pinned).abs() <= 1e-12 * pinned.abs().max(1e-3), "{name}: {got:?}, pinned {pinned:?}");
}

#[test]
fn golden_paper_run() {
    let (m, out) = run(&[], "golden");
    let j = &m.judgement;
    close("wrong_mode_fraction", j.wrong_mode_fraction, 0.0);
    close("cross_track_rms_m", j.cross_track_rms_m, 0.001794588717414056);
    close("cross_track_max_m", j.cross_track_max_m, 0.00670575821161358);
    close("cross_track_smoothed_max_m", j.cross_track_smoothed_max_m, 0.0048610575767686634);
    close("speed_rms_error_mps", j.speed_rms_error_mps, 0.0031831407416137818);
    close("min_tension_healthy_n", j.min_tension_healthy_n, 0.4441091326617474);
    close("estimation_rms_m", j.estimation_rms_m, 0.0006382615184669753);
    assert_eq!(j.completion_time_s, Some(133.5));
    let a = &j.failures[0];
    close("A detected_at_s", a.detected_at_s.unwrap(), 40.08);
    close("A recovery_time_s", a.recovery_time_s.unwrap(), 6.756999999999998);
    close("A rejoin_offset_m", a.rejoin_offset_m.unwrap(), 0.011824011128735351);
    close("A post_failure_max", a.post_failure_max_cross_track_m, 0.025836432658353628);
    let c = &j.failures[1];
    close("C detected_at_s", c.detected_at_s.unwrap(), 80.078);
    close("C recovery_time_s", c.recovery_time_s.unwrap(), 20.393);
    close("C rejoin_offset_m", c.rejoin_offset_m.unwrap(), 0.059276774164708335);
    close("C post_failure_max", c.post_failure_max_cross_track_m, 0.23137062470174177);
    let csv = std::fs::read(out.join("timeseries.csv")).unwrap();
    let digest: String = Sha256::digest(&csv).iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(digest, "35836957f24aa01ea00692cccf11a4f8e04864ee1070c5281d7973be0336cc27", "timeseries.csv digest");
    // `rcdpr report <dir>` rebuilds the report from the files alone.
    let report = out.join("report.html");
    let first = std::fs::read(&report).unwrap();
    std::fs::remove_file(&report).unwrap();
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_rcdpr")).arg("report").arg(&out).status().unwrap();
    assert!(status.success());
    assert_eq!(std::fs::read(&report).unwrap(), first, "rebuilt report differs");
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn noise_off_paper_run_meets_the_requirements() {
    let (m, out) = run(&["model.noise_scale=0"], "quiet");
    let j = &m.judgement;
    let spacing = 0.01;
    assert_eq!(j.failures.len(), 2);
    for f in &j.failures {
        let d = f.detection_delay_s.unwrap_or(f64::INFINITY);
        assert!(d <= 0.3, "cable {}: detection delay {d}", f.cable);
        let r = f.recovery_time_s.unwrap_or(f64::INFINITY);
        assert!(r <= 10.0, "cable {}: recovery {r} s", f.cable);
        let o = f.rejoin_offset_m.unwrap_or(f64::INFINITY);
        assert!(o <= 2.0 * spacing, "cable {}: rejoin offset {o} m", f.cable);
    }
    assert!(j.wrong_mode_fraction <= 0.01, "wrong mode {}", j.wrong_mode_fraction);
    assert!(j.cross_track_rms_m <= 0.0005, "cross-track rms {}", j.cross_track_rms_m);
    assert!(j.cross_track_max_m <= 0.002, "cross-track max {}", j.cross_track_max_m);
    assert!(j.speed_rms_error_mps <= 0.0005, "speed error {}", j.speed_rms_error_mps);
    assert!(j.min_tension_healthy_n >= 0.4, "min tension {}", j.min_tension_healthy_n);
    assert!(j.path_completed, "path not completed");
    let _ = std::fs::remove_dir_all(out);
}
