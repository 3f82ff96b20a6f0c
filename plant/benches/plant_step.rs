//! One plant step (4 cables, 1 ms, Table 1 noise). Target ≤ 2 µs (issue: plant).

use rcdpr_plant::{Joints, Plant, PlantParams, PlantState, Robot};

fn main() {
    divan::main();
}

#[divan::bench]
fn plant_step_4_cables_1ms(bencher: divan::Bencher) {
    let robot = Robot::default();
    let params = PlantParams { noise_scale: 1.0, ..Default::default() };
    let joints = Joints { ls: [0.28; 4], lc: [0.36; 4] };
    let mut plant = Plant::new(robot, params, PlantState::at_rest([0.43, 0.43, 0.0], joints), 1);
    let mut t = 0.0;
    bencher.bench_local(|| {
        let out = plant.step(t, 1e-3, divan::black_box(&joints));
        t += 1e-3;
        out
    });
}
