//! The paper scenario end to end in one process (`rcdpr simulate`'s code path).
//!
//! - `golden_paper_run` pins what the shipped `scenarios/paper.toml` (Table-1 noise, seed 1)
//!   produces: the judged metrics and a SHA-256 of `timeseries.csv`. It guards the whole
//!   chain — plant, estimator, controller, recorder — against unintended change: any change
//!   of behaviour, however small, moves the digest. When a change is intended, rerun
//!   `rcdpr simulate scenarios/paper.toml --out out/paper`, check the new numbers against the
//!   requirements of issue 5, and update the pins here in the same commit.
//! - `noise_off_paper_run_meets_the_requirements` checks the requirements
//!   ([`rcdpr::requirements`], issue 5's noise-off set) for the paper path and failures
//!   without noise (`model.noise_scale = 0`).
//! - `table1_noise_requirements_paper_seed` checks the Table-1-noise requirements (issue 5
//!   as revised in issue 19, the §6.3 ones against `paper-ff-only.toml`) on the shipped
//!   seed, on the golden test's run (simulated once for both). The same on seeds 1–10 is
//!   `rcdpr sweep scenarios/paper.toml --seeds 1..10 --out out/sweep-paper --check`
//!   (README, "Checks").

use std::path::PathBuf;
use std::sync::OnceLock;

use rcdpr::requirements::{Requirements, judge};
use rcdpr::scenario;
use sha2::{Digest, Sha256};

fn run(overrides: &[&str], tag: &str) -> (rcdpr::record::Metrics, PathBuf) {
    run_file("paper", overrides, tag)
}

fn run_file(scenario: &str, overrides: &[&str], tag: &str) -> (rcdpr::record::Metrics, PathBuf) {
    let path = format!("{}/scenarios/{scenario}.toml", env!("CARGO_MANIFEST_DIR"));
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let s = scenario::load(std::path::Path::new(&path), &overrides).expect("paper scenario");
    let out = std::env::temp_dir().join(format!("rcdpr-paper-{tag}-{}", std::process::id()));
    let (m, report) = rcdpr::simulate::simulate(&s, &out).expect("simulate");
    assert!(report.exists());
    (m, out)
}

/// The shipped `paper.toml` as it is (seed 1), simulated once for the tests that judge it.
fn paper_seed_run() -> &'static (rcdpr::record::Metrics, PathBuf) {
    static RUN: OnceLock<(rcdpr::record::Metrics, PathBuf)> = OnceLock::new();
    RUN.get_or_init(|| run(&[], "golden"))
}

fn close(name: &str, got: f64, pinned: f64) {
    assert!((got - pinned).abs() <= 1e-12 * pinned.abs().max(1e-3), "{name}: {got:?}, pinned {pinned:?}");
}

#[test]
fn golden_paper_run() {
    let (m, out) = paper_seed_run();
    let j = &m.judgement;
    close("wrong_mode_fraction", j.wrong_mode_fraction, 0.0);
    close("cross_track_rms_m", j.cross_track_rms_m, 0.0009152133730760502);
    close("cross_track_max_m", j.cross_track_max_m, 0.002941768565745665);
    close("cross_track_smoothed_max_m", j.cross_track_smoothed_max_m, 0.001557381381382203);
    close("speed_rms_error_mps", j.speed_rms_error_mps, 0.0013040216704833898);
    close("min_tension_healthy_n", j.min_tension_healthy_n, 0.444451114203417);
    close("estimation_rms_m", j.estimation_rms_m, 0.0005896789845792578);
    assert_eq!(j.completion_time_s, Some(121.0));
    let a = &j.failures[0];
    close("A detected_at_s", a.detected_at_s.unwrap(), 40.079);
    close("A recovery_time_s", a.recovery_time_s.unwrap(), 4.122);
    close("A rejoin_offset_m", a.rejoin_offset_m.unwrap(), 0.0007205535280612185);
    close("A post_failure_max", a.post_failure_max_cross_track_m, 0.04848181687575784);
    let c = &j.failures[1];
    close("C detected_at_s", c.detected_at_s.unwrap(), 80.074);
    close("C recovery_time_s", c.recovery_time_s.unwrap(), 6.021000000000001);
    close("C rejoin_offset_m", c.rejoin_offset_m.unwrap(), 0.0012133281807485963);
    close("C post_failure_max", c.post_failure_max_cross_track_m, 0.2422028503114731);
    let csv = std::fs::read(out.join("timeseries.csv")).unwrap();
    let digest: String = Sha256::digest(&csv).iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(digest, "85d94ed4690c2bddf23b6b4d9dffabf5a46e1a89f745f071c8207fa7da16b9b3", "timeseries.csv digest");
    // `rcdpr report <dir>` rebuilds the report from the files alone.
    let report = out.join("report.html");
    let first = std::fs::read(&report).unwrap();
    std::fs::remove_file(&report).unwrap();
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_rcdpr")).arg("report").arg(out).status().unwrap();
    assert!(status.success());
    assert_eq!(std::fs::read(&report).unwrap(), first, "rebuilt report differs");
    let _ = std::fs::remove_dir_all(out);
}

/// A run judged against its scenario's requirements ([`rcdpr::requirements`]): the checks
/// not met, each with its value.
fn unmet(overrides: &[&str], m: &rcdpr::record::Metrics, ff: Option<&rcdpr::record::Metrics>) -> Vec<String> {
    let path = format!("{}/scenarios/paper.toml", env!("CARGO_MANIFEST_DIR"));
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let s = scenario::load(std::path::Path::new(&path), &overrides).expect("paper scenario");
    let checks = judge(&Requirements::of(&s), m, ff);
    for c in &checks {
        println!("{:<44} {:>9} {}", c.what, c.value_text(), if c.ok { "" } else { "NOT MET" });
    }
    checks.iter().filter(|c| !c.ok).map(|c| format!("{}: {}", c.what, c.value_text())).collect()
}

#[test]
fn noise_off_paper_run_meets_the_requirements() {
    let (m, out) = run(&["model.noise_scale=0"], "quiet");
    assert_eq!(m.judgement.failures.len(), 2);
    let unmet = unmet(&["model.noise_scale=0"], &m, None);
    assert!(unmet.is_empty(), "requirements not met noise off: {unmet:?}");
    let _ = std::fs::remove_dir_all(out);
}

/// Every Table-1-noise requirement on the shipped seed of `paper.toml`, the §6.3 ones
/// against `paper-ff-only.toml`.
#[test]
fn table1_noise_requirements_paper_seed() {
    let (m, _) = paper_seed_run();
    let (ff, out_ff) = run_file("paper-ff-only", &[], "table1-ff");
    let unmet = unmet(&[], m, Some(&ff));
    assert!(unmet.is_empty(), "requirements not met on the paper seed: {unmet:?}");
    let _ = std::fs::remove_dir_all(out_ff);
}
