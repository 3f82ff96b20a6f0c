//! LQR bank timings (issue 4): one LQR + mixing tick of the seven-mode bank with cached
//! gains (target ≤ 50 µs), and one gain recomputation (linearise + ZOH + DARE + gain) per
//! mode, which happens only when the feedforward moves that mode's operating point.

#[path = "../tests/common/operating_points.rs"]
mod operating_points;

use rcdpr_controller::mixing::{JointLimits, mix};
use rcdpr_controller::{Controller, ControllerConfig, LqrBank, Path, initial_configuration, lqr};
use rcdpr_plant::{Mode, Robot};

fn main() {
    divan::main();
}

fn bank() -> (LqrBank, [f64; 6]) {
    let robot = Robot::default();
    let cfg = ControllerConfig::default();
    let mut bank = LqrBank::new(robot.clone(), cfg.weights, cfg.confirmed_weights, cfg.lqr_period_s);
    for mode in Mode::ALL {
        let (x0, q0) = operating_points::operating_point(&robot, mode);
        bank.set_operating_point(mode, &x0, &q0).expect("design");
    }
    let (mut x, _) = operating_points::operating_point(&robot, Mode::ALL[0]);
    x[0] += 1e-3;
    x[3] += 5e-3;
    (bank, x)
}

/// Seven `q_n = q0_n − K_n (x̂ − x0_n)`, the weighted mix and the clamp.
#[divan::bench]
fn lqr_and_mixing_tick_7_modes(bencher: divan::Bencher) {
    let (bank, x) = bank();
    let cfg = ControllerConfig::default();
    let limits = JointLimits::new(&cfg.limits, &Robot::default().geometry);
    let w = [0.9, 0.04, 0.02, 0.01, 0.01, 0.01, 0.01];
    bencher.bench_local(|| {
        let cmds = bank.commands(divan::black_box(&x));
        mix(&cmds, divan::black_box(&w), &limits)
    });
}

/// One gain recomputation for mode `n`: linearise (dual numbers), ZOH (14×14 exponential),
/// DARE (doubling) and the discrete gain.
#[divan::bench(args = [1, 2, 6])]
fn gain_recomputation(bencher: divan::Bencher, n: u8) {
    let robot = Robot::default();
    let mode = Mode::new(n).expect("mode");
    let cfg = ControllerConfig::default();
    let w = cfg.weights.get(mode.motion_model()).clone();
    let (x0, q0) = operating_points::operating_point(&robot, mode);
    bencher.bench_local(|| lqr::design(&robot, mode, divan::black_box(&x0), &q0, &w, cfg.lqr_period_s));
}

/// The parts of one recomputation (mode 1).
#[divan::bench]
fn linearise_mode1(bencher: divan::Bencher) {
    let robot = Robot::default();
    let mode = Mode::ALL[0];
    let (x0, q0) = operating_points::operating_point(&robot, mode);
    bencher.bench_local(|| lqr::linearise(&robot, mode, divan::black_box(&x0), &q0));
}

/// ZOH of the mode-1 linearisation.
#[divan::bench]
fn zoh_mode1(bencher: divan::Bencher) {
    let robot = Robot::default();
    let mode = Mode::ALL[0];
    let (x0, q0) = operating_points::operating_point(&robot, mode);
    let (a, b) = lqr::linearise(&robot, mode, &x0, &q0);
    bencher.bench_local(|| lqr::zoh(divan::black_box(&a), &b, 0.02));
}

/// The whole [`Controller::command`] (seven LQR commands from the cached gains, weights
/// normalised, mix, clamp, report) as the 50 Hz loop calls it.
#[divan::bench]
fn controller_command(bencher: divan::Bencher) {
    let robot = Robot::default();
    let cfg = ControllerConfig::default();
    let path = Path::from_polyline(&[[0.43, 0.43], [0.47, 0.43]], 0.01).expect("path");
    let (pose, q) = initial_configuration(&robot, &cfg.feedforward, path.start()).expect("initial configuration");
    let mut ctl = Controller::new(robot, cfg, path, 0.005, &pose, &q).expect("controller");
    let x = [pose[0] + 1e-3, pose[1], pose[2], 5e-3, 0.0, 0.0];
    let w = [0.9, 0.04, 0.02, 0.01, 0.01, 0.01, 0.01];
    bencher.bench_local(|| ctl.command(0.02, divan::black_box(&x), divan::black_box(&w)));
}
