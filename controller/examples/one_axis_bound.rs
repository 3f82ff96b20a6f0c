//! How small can issue 5's speed error get under Table-1 noise? One translational axis of
//! the robot, studied on its own: the cable-held mass (stiffness and damping of the mode-1
//! linearisation), Table-1 process noise on the velocity, the steady-state Kalman filter of
//! the Table-1 pose noise at 1 kHz, and a state feedback `u = −kp x̂ − kv v̂ − ki ∫x̂` applied
//! every 20 ms (the LQR rate) through the 10 ms winch lag. The speed error is issue 5's: the
//! RMS of the 1-s centred average of the along-path velocity, here `(x(t+½) − x(t−½)) / 1 s`;
//! the smoothed maximum the largest 1-s average of `|x|`.
//!
//! The axis is taken twice at the paper path's start: with the feedforward's default
//! tension margin ([`rcdpr_controller::FeedforwardConfig::tension_margin_n`]), and
//! pretensioned (a 2 N margin: 5 N per cable in the plant), under which each cable's
//! stiffness `k0 / l'_c` is higher. For each it prints the controller's own gains mapped
//! onto the axis (`B K` of its designs there) and what they give, then searches
//! `(kp, kv, ki)` and prints, for each budget of corrective force (RMS, N), the smallest
//! speed error found. Feedback on the 3 mm pose measurement levels off (the estimate's own
//! error passes through); a stiffer robot starts lower.
//!
//! Each gain is also run with the estimate reaching the controller 5, 10 and 15 ms late
//! (on the same noise), and the search prints the smallest *worst case* over on time up
//! to each delay: what a loop that must keep working when a sample comes late can have.
//! The gains that reach the lowest on-time figures are the ones a few milliseconds undo.
//!
//! `cargo run --release -p rcdpr-controller --example one_axis_bound`

#[path = "../tests/common/splitmix.rs"]
mod splitmix;

use rcdpr_controller::{ControllerConfig, FeedforwardConfig, LqrWeights, initial_configuration, lqr};
use rcdpr_plant::{Joints, Mode, PlantParams, Robot};

/// One axis: `ẍ = −w0² x − c ẋ + u + w`, `w` white with intensity `q`.
struct Axis {
    w0sq: f64,
    c: f64,
    q: f64,
    r: f64,
    mass: f64,
    winch_s: f64,
}

const DT: f64 = 1e-3;
/// A stiff alternative to the default tension margin, N: eq. (22) plans 2.5 N per cable
/// and the plant realises 5 N.
const PRETENSION_MARGIN_N: f64 = 2.0;
const PERIOD: f64 = 0.02;
/// How late the estimate reaches the controller, ms, in the delay columns.
const DELAYS_MS: [usize; 4] = [0, 5, 10, 15];

/// The gain with the smallest value.
fn best(items: impl Iterator<Item = ([f64; 3], f64)>) -> Option<([f64; 3], f64)> {
    items.min_by(|a, b| a.1.total_cmp(&b.1))
}

/// What one run gave.
struct Outcome {
    rms_mm: f64,
    speed_mmps: f64,
    smoothed_max_mm: f64,
    force_n: f64,
}

fn gauss(s: &mut u64) -> f64 {
    let (u1, u2) = (splitmix::uniform(s).max(1e-300), splitmix::uniform(s));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The steady-state Kalman gain of the axis at 1 kHz, and its position and velocity
/// standard deviations.
fn kalman(ax: &Axis) -> ([f64; 2], f64, f64) {
    let f = [[1.0, DT], [-ax.w0sq * DT, 1.0 - ax.c * DT]];
    let mut p = [[1e-4, 0.0], [0.0, 1e-2]];
    let mut k = [0.0; 2];
    for _ in 0..20_000 {
        // P ← F P Fᵀ + Q, then the update with H = [1 0].
        let fp = [
            [f[0][0] * p[0][0] + f[0][1] * p[1][0], f[0][0] * p[0][1] + f[0][1] * p[1][1]],
            [f[1][0] * p[0][0] + f[1][1] * p[1][0], f[1][0] * p[0][1] + f[1][1] * p[1][1]],
        ];
        p = [
            [fp[0][0] * f[0][0] + fp[0][1] * f[0][1], fp[0][0] * f[1][0] + fp[0][1] * f[1][1]],
            [fp[1][0] * f[0][0] + fp[1][1] * f[0][1], fp[1][0] * f[1][0] + fp[1][1] * f[1][1] + ax.q * DT],
        ];
        let s = p[0][0] + ax.r;
        k = [p[0][0] / s, p[1][0] / s];
        p = [[(1.0 - k[0]) * p[0][0], (1.0 - k[0]) * p[0][1]], [p[1][0] - k[1] * p[0][0], p[1][1] - k[1] * p[0][1]]];
    }
    (k, p[0][0].sqrt(), p[1][1].sqrt())
}

/// `seconds` of the axis under `u = −kp x̂ − kv v̂ − ki ∫x̂` (the truth with `perfect`);
/// `None` if it diverges.
fn run(
    ax: &Axis,
    k: [f64; 2],
    g: [f64; 3],
    perfect: bool,
    delay_ms: usize,
    seconds: f64,
    seed: u64,
) -> Option<Outcome> {
    let mut s = seed;
    // The controller's view of the state, `delay_ms` plant ticks late.
    let mut seen = std::collections::VecDeque::from(vec![(0.0, 0.0); delay_ms + 1]);
    let (mut x, mut v, mut u, mut cmd) = (0.0, 0.0, 0.0, 0.0);
    let (mut xh, mut vh, mut z) = (0.0, 0.0, 0.0);
    let (sq, sr) = ((ax.q * DT).sqrt(), ax.r.sqrt());
    let steps = (seconds / DT) as usize;
    let every = (PERIOD / DT).round() as usize;
    let (mut xs, mut us) = (Vec::with_capacity(steps / 10), Vec::with_capacity(steps / 10));
    for i in 0..steps {
        seen.pop_front();
        seen.push_back(if perfect { (x, v) } else { (xh, vh) });
        if i % every == 0 {
            let (px, pv) = seen[0];
            z += PERIOD * px;
            cmd = -(g[0] * px + g[1] * pv + g[2] * z);
        }
        u += (cmd - u) * DT / ax.winch_s;
        v += (-ax.w0sq * x - ax.c * v + u) * DT + sq * gauss(&mut s);
        x += v * DT;
        // The filter predicts with the applied input (the measured joints), then updates.
        (xh, vh) = (xh + vh * DT, vh + (-ax.w0sq * xh - ax.c * vh + u) * DT);
        let inn = x + sr * gauss(&mut s) - xh;
        xh += k[0] * inn;
        vh += k[1] * inn;
        if !x.is_finite() || x.abs() > 1.0 {
            return None;
        }
        if i % 10 == 0 && i as f64 * DT >= 5.0 {
            xs.push(x);
            us.push(u);
        }
    }
    let rms = |a: &[f64]| (a.iter().map(|v| v * v).sum::<f64>() / a.len() as f64).sqrt();
    let w = 50; // ±0.5 s at 100 Hz
    let speed: Vec<f64> = (w..xs.len() - w).map(|i| xs[i + w] - xs[i - w]).collect();
    let mut sum: f64 = xs[..2 * w + 1].iter().map(|v| v.abs()).sum();
    let mut smoothed_max = sum;
    for i in 2 * w + 1..xs.len() {
        sum += xs[i].abs() - xs[i - 2 * w - 1].abs();
        smoothed_max = smoothed_max.max(sum);
    }
    Some(Outcome {
        rms_mm: rms(&xs) * 1e3,
        speed_mmps: rms(&speed) * 1e3,
        smoothed_max_mm: smoothed_max / (2 * w + 1) as f64 * 1e3,
        force_n: rms(&us) * ax.mass,
    })
}

/// The gains of a design on this axis: `(B_c K)` and `(B_c K_i)` on `x` (row ẍ).
fn axis_gains(robot: &Robot, x0: &[f64; 6], q0: &Joints, w: &LqrWeights) -> [f64; 3] {
    let mode = Mode::new(1).expect("mode 1");
    let (_, b) = lqr::linearise(robot, mode, x0, q0);
    let d = lqr::design(robot, mode, x0, q0, w, PERIOD).expect("design");
    let (bk, bki) = (b * d.k, b * d.k_i);
    [bk[(3, 0)], bk[(3, 3)], bki[(3, 0)]]
}

/// Mode 1 at rest at the paper path's start, as the feedforward plans it with
/// `tension_margin_n = margin`.
fn rest_at_start(robot: &Robot, margin: f64) -> ([f64; 6], Joints) {
    let cfg = FeedforwardConfig { tension_margin_n: margin, ..FeedforwardConfig::default() };
    let (pose, q) = initial_configuration(robot, &cfg, [0.25, 0.43]).expect("initial configuration");
    ([pose[0], pose[1], pose[2], 0.0, 0.0, 0.0], q)
}

fn main() {
    let robot = Robot::default();
    let params = PlantParams::default();
    let cfg = ControllerConfig::default();
    let mode = Mode::new(1).expect("mode 1");
    let margin = cfg.feedforward.tension_margin_n;
    for (label, m) in [("with the default margin", margin), ("pretensioned", PRETENSION_MARGIN_N)] {
        let (x0, q0) = rest_at_start(&robot, m);
        let ev = rcdpr_plant::eval(&robot, &x0, &q0, &[1.0; 4]);
        let (a, _) = lqr::linearise(&robot, mode, &x0, &q0);
        let ax = Axis {
            w0sq: -a[(3, 0)],
            c: -a[(3, 3)],
            q: params.noise.process_var[3],
            r: params.noise.pose_var[0],
            mass: robot.body.mass_kg,
            winch_s: params.winch.settling_s,
        };
        let (k, sd_x, sd_v) = kalman(&ax);
        println!("\n== four cables {label} ({m} N): tensions in the plant {:.2?} N", ev.tau);
        println!(
            "axis: stiffness {:.1} s⁻², damping {:.2} s⁻¹, process noise {:.0e} m²/s³, pose noise {:.0e} m², winch lag {} s",
            ax.w0sq, ax.c, ax.q, ax.r, ax.winch_s
        );
        println!("Kalman filter at 1 kHz: position {:.3} mm, velocity {:.2} mm/s (1 σ)", sd_x * 1e3, sd_v * 1e3);
        let seconds = 300.0;
        let show = |name: &str, g: [f64; 3]| {
            for perfect in [false, true] {
                let o = run(&ax, k, g, perfect, 0, seconds, 1).expect("stable");
                println!(
                    "{name:<34} {:<8} kp {:>7.1} kv {:>6.2} ki {:>7.1} | rms {:.3} mm, speed {:.3} mm/s, smoothed max {:.3} mm, force {:.3} N",
                    if perfect { "truth" } else { "estimate" },
                    g[0],
                    g[1],
                    g[2],
                    o.rms_mm,
                    o.speed_mmps,
                    o.smoothed_max_mm,
                    o.force_n
                );
            }
            let late: Vec<String> = DELAYS_MS
                .iter()
                .map(|&d| match run(&ax, k, g, false, d, seconds, 1) {
                    Some(o) => format!("{d} ms {:.3}", o.speed_mmps),
                    None => format!("{d} ms unstable"),
                })
                .collect();
            println!("{:<34} speed error with the estimate late by {}", "", late.join(", "));
        };
        show("no feedback", [0.0; 3]);
        show("LQR weights (four cables)", axis_gains(&robot, &x0, &q0, &cfg.weights.four_cables));
        show("LQR confirmed weights", axis_gains(&robot, &x0, &q0, &cfg.confirmed_weights.0.four_cables));
        // The search: kp 10..2000 s⁻², kv 3..125 s⁻¹, ki 0 or 4 kp (the LQI's ratio); each
        // gain run with the estimate late by each of DELAYS_MS, on the same noise.
        let mut found: Vec<([f64; 3], Vec<Option<Outcome>>)> = Vec::new();
        for i in 0..15 {
            let kp = 10.0 * 200f64.powf(i as f64 / 14.0);
            for j in 0..11 {
                let kv = 3.0 * (125.0f64 / 3.0).powf(j as f64 / 10.0);
                for ki in [0.0, 4.0 * kp] {
                    let g = [kp, kv, ki];
                    let seed = 7 + found.len() as u64;
                    let late: Vec<Option<Outcome>> =
                        DELAYS_MS.iter().map(|&d| run(&ax, k, g, false, d, seconds, seed)).collect();
                    if late[0].is_some() {
                        found.push((g, late));
                    }
                }
            }
        }
        println!(
            "search over {} gains stable on the estimate; per budget of corrective force (on time), the smallest speed error,\n\
             and the smallest worst case over the estimate on time up to late by 5, 10, 15 ms:",
            found.len()
        );
        for budget in [0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 1.0] {
            let within: Vec<&([f64; 3], Vec<Option<Outcome>>)> =
                found.iter().filter(|(_, o)| o[0].as_ref().is_some_and(|o| o.force_n <= budget)).collect();
            let on_time = within.iter().map(|(g, o)| (*g, o[0].as_ref().map_or(f64::INFINITY, |o| o.speed_mmps)));
            let mut line = match best(on_time) {
                Some((g, s)) => {
                    format!("force ≤ {budget:.2} N: {s:.3} mm/s (kp {:.0}, kv {:.1}, ki {:.0})", g[0], g[1], g[2])
                }
                None => format!("force ≤ {budget:.2} N: no stable gain found"),
            };
            for upto in 1..DELAYS_MS.len() {
                let worst = within.iter().map(|(g, o)| {
                    let w = o[..=upto]
                        .iter()
                        .map(|o| o.as_ref().map_or(f64::INFINITY, |o| o.speed_mmps))
                        .fold(0.0, f64::max);
                    (*g, w)
                });
                if let Some((g, s)) = best(worst).filter(|(_, s)| s.is_finite()) {
                    line +=
                        &format!("; ≤ {} ms {s:.3} (kp {:.0}, kv {:.1}, ki {:.0})", DELAYS_MS[upto], g[0], g[1], g[2]);
                }
            }
            println!("{line}");
        }
    }
}
