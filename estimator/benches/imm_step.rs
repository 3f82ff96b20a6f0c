//! One IMM step with the seven robot modes (eqs. 9–15) on a noisy measurement near the
//! rest configuration. Target ≤ 10 µs (issue 3; filterpy's IMM with seven linear 6-state
//! filters takes ≈2 ms per step on this machine).
//!
//! Issue 30: `imm_step_7_modes` (the product step) is timed beside
//! `imm_step_7_modes_baseline` (the step before the speed-up, `tests/reference/
//! imm_baseline.rs`; the same results to rounding, `tests/imm_bitexact.rs`) on the same
//! measurements in the same run, so their ratio is meaningful on a noisy machine; `fma_throughput` times a loop of
//! independent f64 multiply-adds, the machine's floating-point rate the step is compared
//! with (the crate docs, "Speed").

#[path = "../tests/reference/imm_baseline.rs"]
mod baseline;

use rcdpr_estimator::{EstimatorConfig, RobotImm};
use rcdpr_plant::{Joints, Plant, PlantMeasurement, PlantParams, PlantState, Robot};

fn main() {
    divan::main();
}

const X0: [f64; 6] = [0.43, 0.43, std::f64::consts::FRAC_PI_4, 0.0, 0.0, 0.0]; // the rest configuration

/// A pool of measurements, replayed in a loop so the bench times the estimator alone.
fn measurements() -> Vec<PlantMeasurement> {
    let joints = Joints { ls: [0.28; 4], lc: [0.30; 4] };
    let params = PlantParams { noise_scale: 1.0, ..Default::default() };
    let mut plant = Plant::new(Robot::default(), params, PlantState::at_rest([X0[0], X0[1], X0[2]], joints), 7);
    (0..1000).map(|k| plant.step(k as f64 * 1e-3, 1e-3, &joints).0).collect()
}

#[divan::bench]
fn imm_step_7_modes(bencher: divan::Bencher) {
    let meas = measurements();
    let mut imm = RobotImm::new(Robot::default(), &EstimatorConfig::default(), X0).expect("valid config");
    let mut k = 0;
    bencher.bench_local(|| {
        let m = &meas[k % meas.len()];
        k += 1;
        imm.step(1e-3, divan::black_box(&m.pose), divan::black_box(&m.joints)).map(|e| e.weights[0]).unwrap_or(f64::NAN)
    });
}

#[divan::bench]
fn imm_step_7_modes_baseline(bencher: divan::Bencher) {
    let meas = measurements();
    let mut imm =
        baseline::baseline_robot_imm(Robot::default(), &EstimatorConfig::default(), X0).expect("valid config");
    let mut k = 0;
    bencher.bench_local(|| {
        let m = &meas[k % meas.len()];
        k += 1;
        imm.step(1e-3, divan::black_box(&m.pose), divan::black_box(&m.joints))
            .map(|()| imm.weights()[0])
            .unwrap_or(f64::NAN)
    });
}

/// Independent accumulator chains of `a = a * b + c` on f64: a multiply and an add, each
/// rounded (the build targets baseline x86-64, no FMA, and Rust never fuses, so this is
/// the step's own arithmetic); `FMA_CHAINS × FMA_ROUNDS` multiply-adds per iteration, in
/// enough independent chains to hide the latency (the compiler may pack them two to an
/// SSE2 register, as it may the step's). The time per multiply-add is the machine's
/// throughput bound for the step's flops.
const FMA_CHAINS: usize = 16;
const FMA_ROUNDS: usize = 1000;

#[divan::bench]
fn fma_throughput(bencher: divan::Bencher) {
    bencher.counter(divan::counter::ItemsCount::new(FMA_CHAINS * FMA_ROUNDS)).bench_local(|| {
        let b = divan::black_box(0.999_999_9_f64);
        let c = divan::black_box(1e-9_f64);
        let mut acc = divan::black_box([1.0_f64; FMA_CHAINS]);
        for _ in 0..FMA_ROUNDS {
            for a in acc.iter_mut() {
                *a = *a * b + c;
            }
        }
        acc
    });
}
