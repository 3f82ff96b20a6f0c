//! Instruction counts of the IMM step, repeatable where timings are not (issue 30):
//! `imm_callgrind new|baseline [steps]` runs the product step or the pre-issue-30 one
//! (`tests/reference/imm_baseline.rs`) on the bench's measurements. Under callgrind:
//!
//! ```text
//! cargo build --release -p rcdpr-estimator --example imm_callgrind
//! valgrind --tool=callgrind --toggle-collect='*imm_callgrind::run*' \
//!     target/release/examples/imm_callgrind new 10000
//! ```
//!
//! and divide the collected instructions by the steps.

#[path = "../tests/reference/imm_baseline.rs"]
mod baseline;

use rcdpr_estimator::{EstimatorConfig, RobotImm};
use rcdpr_plant::{Joints, Plant, PlantMeasurement, PlantParams, PlantState, Robot};

const X0: [f64; 6] = [0.43, 0.43, std::f64::consts::FRAC_PI_4, 0.0, 0.0, 0.0];

#[inline(never)]
fn run_new(meas: &[PlantMeasurement], steps: usize) -> f64 {
    let mut imm = RobotImm::new(Robot::default(), &EstimatorConfig::default(), X0).expect("valid config");
    let mut acc = 0.0;
    for k in 0..steps {
        let m = &meas[k % meas.len()];
        acc += imm.step(1e-3, std::hint::black_box(&m.pose), &m.joints).expect("step").weights[0];
    }
    acc
}

#[inline(never)]
fn run_baseline(meas: &[PlantMeasurement], steps: usize) -> f64 {
    let mut imm = baseline::baseline_robot_imm(Robot::default(), &EstimatorConfig::default(), X0).expect("config");
    let mut acc = 0.0;
    for k in 0..steps {
        let m = &meas[k % meas.len()];
        imm.step(1e-3, std::hint::black_box(&m.pose), &m.joints).expect("step");
        acc += imm.weights()[0];
    }
    acc
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map_or("new", String::as_str);
    let steps: usize = args.get(2).map_or(10_000, |s| s.parse().expect("steps"));
    let joints = Joints { ls: [0.28; 4], lc: [0.30; 4] };
    let params = PlantParams { noise_scale: 1.0, ..Default::default() };
    let mut plant = Plant::new(Robot::default(), params, PlantState::at_rest([X0[0], X0[1], X0[2]], joints), 7);
    let meas: Vec<_> = (0..1000).map(|k| plant.step(k as f64 * 1e-3, 1e-3, &joints).0).collect();
    let acc = match which {
        "new" => run_new(&meas, steps),
        "baseline" => run_baseline(&meas, steps),
        other => panic!("unknown variant {other:?} (new | baseline)"),
    };
    println!("{which}: {steps} steps, Σ w_1 = {acc}");
}
