//! Feedforward bank timing (issue 4): one 2 Hz tick of the seven-mode bank (target ≤ 5 ms):
//! carrot, slider search, tension QP, winch set-points, FK and the IK–FK consistency
//! correction for every mode. Measured from a bank that has run along the path for a
//! while (warm Broyden Jacobians and offsets, as in a run), and right after the start.

use rcdpr_controller::{FeedforwardBank, FeedforwardConfig, Path, initial_configuration};
use rcdpr_plant::Robot;

const V_REF: f64 = 0.005;
const DT_FF: f64 = 0.5;

fn main() {
    divan::main();
}

/// A bank on a 20 cm square, after `ticks` ticks of a perfect kinematic loop.
fn bank_after(ticks: usize) -> (FeedforwardBank, [f64; 6]) {
    let robot = Robot::default();
    let cfg = FeedforwardConfig::default();
    let path = Path::from_polyline(&[[0.33, 0.33], [0.53, 0.33], [0.53, 0.53], [0.33, 0.53]], 0.01).expect("path");
    let (pose, q) = initial_configuration(&robot, &cfg, path.start()).expect("initial configuration");
    let mut bank = FeedforwardBank::new(robot, cfg, path, V_REF, pose, q).expect("feedforward bank");
    let mut x = bank.targets()[0].x0;
    for k in 1..=ticks {
        x = bank.tick(DT_FF * k as f64, DT_FF, &x)[0].x0;
    }
    (bank, x)
}

/// One tick on a straight stretch (tick 21).
#[divan::bench]
fn ff_tick_7_modes_on_path(bencher: divan::Bencher) {
    let (bank, x) = bank_after(20);
    bencher.with_inputs(|| bank.clone()).bench_local_values(|mut b| {
        let t = b.tick(10.5, DT_FF, divan::black_box(&x));
        t[0].x0[0]
    });
}

/// One tick through the first corner (tick 81, where the slider optima move most).
#[divan::bench]
fn ff_tick_7_modes_at_corner(bencher: divan::Bencher) {
    let (bank, x) = bank_after(80);
    bencher.with_inputs(|| bank.clone()).bench_local_values(|mut b| {
        let t = b.tick(40.5, DT_FF, divan::black_box(&x));
        t[0].x0[0]
    });
}

/// The first tick after construction (cold Broyden Jacobians).
#[divan::bench]
fn ff_tick_7_modes_first(bencher: divan::Bencher) {
    let (bank, x) = bank_after(0);
    bencher.with_inputs(|| bank.clone()).bench_local_values(|mut b| {
        let t = b.tick(0.5, DT_FF, divan::black_box(&x));
        t[0].x0[0]
    });
}
