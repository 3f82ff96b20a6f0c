//! Issue 3, detection on the simulated plant with fixed joint commands (no controller):
//! for each single failure (A, B, C, D) and each recoverable pair (A then C, B then D),
//! over 20 seeds, the most probable mode becomes the true mode within 0.3 s of each onset
//! and stays; in 30 s healthy runs over 20 seeds no wrong mode is ever the most probable
//! after the first second; the estimate never goes NaN and its covariance stays symmetric
//! positive definite. The measured delays are printed (`--nocapture`).

mod common;

use common::{Run, mode_of, over_seeds, run, stats};
use rcdpr_estimator::EstimatorConfig;
use rcdpr_plant::{Cable, Mode};

const SEEDS: u64 = 20;
const MAX_DELAY_S: f64 = 0.3;

fn check_sane(label: &str, seed: u64, r: &Run) {
    assert!(r.all_finite_pd, "{label} seed {seed}: NaN or non-PD covariance");
    assert!(r.max_asym <= 1e-12, "{label} seed {seed}: covariance asymmetry {}", r.max_asym);
}

/// One failure sequence over all seeds: returns the delays per onset.
fn failure_case(label: &str, seq: &[(Cable, f64)], t_end: f64) -> Vec<Vec<f64>> {
    let cfg = EstimatorConfig::default();
    let runs = over_seeds(SEEDS, |seed| run(seed, seq, t_end, &cfg));
    let mut delays = vec![Vec::new(); seq.len()];
    for (seed, r) in runs.iter().enumerate() {
        check_sane(label, seed as u64, r);
        let wrong = r.wrong_steps(Mode::ALL[0], 1.0, seq[0].1);
        assert_eq!(wrong, 0, "{label} seed {seed}: a wrong mode was most probable before the first onset");
        for (n, &(_, onset)) in seq.iter().enumerate() {
            let failed: Vec<Cable> = seq[..=n].iter().map(|s| s.0).collect();
            let mode = mode_of(&failed);
            let until = seq.get(n + 1).map_or(t_end, |s| s.1);
            let d = r.detection_delay(mode, onset, until);
            let d = d.unwrap_or_else(|| panic!("{label} seed {seed}: mode {} not held at {until} s", mode.number()));
            assert!(d <= MAX_DELAY_S, "{label} seed {seed}: mode {} detected after {d:.3} s", mode.number());
            delays[n].push(d);
        }
    }
    for (n, d) in delays.iter().enumerate() {
        let (lo, med, hi) = stats(d);
        println!("{label} onset {n}: delay min {lo:.3} s, median {med:.3} s, max {hi:.3} s");
    }
    delays
}

#[test]
fn single_failure_a() {
    failure_case("A", &[(Cable::A, 2.0)], 5.0);
}

#[test]
fn single_failure_b() {
    failure_case("B", &[(Cable::B, 2.0)], 5.0);
}

#[test]
fn single_failure_c() {
    failure_case("C", &[(Cable::C, 2.0)], 5.0);
}

#[test]
fn single_failure_d() {
    failure_case("D", &[(Cable::D, 2.0)], 5.0);
}

#[test]
fn pair_a_then_c() {
    failure_case("A then C", &[(Cable::A, 2.0), (Cable::C, 6.0)], 9.0);
}

#[test]
fn pair_b_then_d() {
    failure_case("B then D", &[(Cable::B, 2.0), (Cable::D, 6.0)], 9.0);
}

#[test]
fn healthy_30_s_no_false_alarm() {
    let cfg = EstimatorConfig::default();
    let runs = over_seeds(SEEDS, |seed| run(seed, &[], 30.0, &cfg));
    let mut first_s = Vec::new();
    for (seed, r) in runs.iter().enumerate() {
        check_sane("healthy", seed as u64, r);
        let wrong = r.wrong_steps(Mode::ALL[0], 1.0, 30.0);
        assert_eq!(wrong, 0, "healthy seed {seed}: a wrong mode was most probable for {wrong} steps after 1 s");
        first_s.push(r.wrong_steps(Mode::ALL[0], 0.0, 1.0) as f64 * common::DT);
    }
    let (lo, med, hi) = stats(&first_s);
    println!("healthy: time in a wrong mode during the first second min {lo:.3} s, median {med:.3} s, max {hi:.3} s");
}
