//! One IMM step with the seven robot modes (eqs. 9–15) on a noisy measurement near the
//! rest configuration. Target ≤ 10 µs (issue 3; filterpy's IMM with seven linear 6-state
//! filters takes ≈2 ms per step on this machine).

use rcdpr_estimator::{EstimatorConfig, RobotImm};
use rcdpr_plant::{Joints, Plant, PlantParams, PlantState, Robot};

fn main() {
    divan::main();
}

#[divan::bench]
fn imm_step_7_modes(bencher: divan::Bencher) {
    let robot = Robot::default();
    let joints = Joints { ls: [0.28; 4], lc: [0.30; 4] };
    let x0 = [0.43, 0.43, std::f64::consts::FRAC_PI_4, 0.0, 0.0, 0.0]; // the rest configuration
    let params = PlantParams { noise_scale: 1.0, ..Default::default() };
    let mut plant = Plant::new(robot.clone(), params, PlantState::at_rest([x0[0], x0[1], x0[2]], joints), 7);
    // A pool of measurements, replayed in a loop so the bench times the estimator alone.
    let meas: Vec<_> = (0..1000).map(|k| plant.step(k as f64 * 1e-3, 1e-3, &joints).0).collect();
    let mut imm = RobotImm::new(robot, &EstimatorConfig::default(), x0).expect("valid config");
    let mut k = 0;
    bencher.bench_local(|| {
        let m = &meas[k % meas.len()];
        k += 1;
        imm.step(1e-3, divan::black_box(&m.pose), divan::black_box(&m.joints)).map(|e| e.weights[0]).unwrap_or(f64::NAN)
    });
}
