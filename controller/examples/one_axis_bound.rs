//! How small can issue 5's speed error get under Table-1 noise? One translational axis of
//! the robot, studied on its own: the cable-held mass (stiffness and damping of the mode's
//! linearisation), Table-1 process noise on the velocity, the steady-state Kalman filter of
//! the Table-1 pose noise at 1 kHz, and a feedback applied every 20 ms (the LQR rate)
//! through the actuator that moves the axis. The speed error is issue 5's: the RMS of the
//! 1-s centred average of the along-path velocity, here `(x(t+½) − x(t−½)) / 1 s`; the
//! smoothed maximum the largest 1-s average of `|x|`.
//!
//! Five axes:
//!
//! - four cables at the paper path's start, moved by the winches (10 ms lag): with the
//!   feedforward's default tension margin
//!   ([`rcdpr_controller::FeedforwardConfig::tension_margin_n`]), and pretensioned (a 2 N
//!   margin: 5 N per cable in the plant), under which each cable's stiffness `k0 / l'_c`
//!   is higher;
//! - three cables (mode 2, A failed) in the three-cable stretch of the path, along the
//!   path, moved by the three winches;
//! - two cables (mode 6, the pair taut at its confirmed tension, in the two-cable stretch
//!   of the path), across the cable line: there only the sliders move the end-effector
//!   (eq. 1's screw drive, a critically damped 40 rad/s loop), at most 50 mm/s; and the
//!   same axis with a speed limit ten times as high, to show what the limit costs.
//!
//! For each it prints the controller's own gains mapped onto the axis (`B K` of its designs
//! there) and what they give, then searches a state feedback `u = −kp x̂ − kv v̂ − ki ∫x̂`
//! and prints, for each budget of corrective force (RMS, N), the smallest speed error
//! found. Feedback on the 3 mm pose measurement levels off (the estimate's own error passes
//! through); a stiffer robot starts lower.
//!
//! Each gain is also run with the estimate reaching the controller 5, 10 and 15 ms late
//! (on the same noise), and the search prints the smallest *worst case* over on time up
//! to each delay: what a loop that must keep working when a sample comes late can have.
//! The gains that reach the lowest on-time figures are the ones a few milliseconds undo.
//! Last, an LQR designed with the actuator's dynamics in its model (the axis augmented by
//! the actuator's position and rate, which the feedback then reads exactly): how much a
//! lag-aware design would buy over the search's gains, on time and late.
//!
//! `cargo run --release -p rcdpr-controller --example one_axis_bound` (about 3 min on two
//! cores)

#[path = "../tests/common/splitmix.rs"]
mod splitmix;

use nalgebra::{SMatrix, SVector};
use rcdpr_controller::riccati::{SdaOptions, discrete_gain, solve_dare};
use rcdpr_controller::{
    ControllerConfig, FeedforwardConfig, LqrWeights, initial_configuration, lqr, mode_initial_configuration,
    redundancy::two_cable_line,
};
use rcdpr_plant::{Joints, Mode, PlantParams, Robot};

/// What moves the axis: its position `a` enters as the acceleration `b a`.
#[derive(Clone, Copy)]
enum Actuator {
    /// The winches: `Ts ȧ = a_cmd − a`.
    Winch { settling_s: f64 },
    /// A slider: `m ä + d ȧ = g (a_cmd − a)`, `|ȧ| ≤ max_speed`.
    Slider { mass_kg: f64, damping: f64, gain: f64, max_speed: f64 },
}

/// One axis: `ẍ = −w0² x − c ẋ + b a + w`, `w` white with intensity `q`; the pose
/// measured with variance `r`.
struct Axis {
    w0sq: f64,
    c: f64,
    b: f64,
    q: f64,
    r: f64,
    mass: f64,
    actuator: Actuator,
}

/// Feedback gains on `[x̂, v̂, a, ȧ, z]` (`z = ∫x̂`): `a_cmd = −g · s`.
type Gains = [f64; 5];

const DT: f64 = 1e-3;
/// A stiff alternative to the default tension margin, N: eq. (22) plans 2.5 N per cable
/// and the plant realises 5 N.
const PRETENSION_MARGIN_N: f64 = 2.0;
const PERIOD: f64 = 0.02;
/// How late the estimate reaches the controller, ms, in the delay columns.
const DELAYS_MS: [usize; 4] = [0, 5, 10, 15];
/// Simulated seconds per run.
const SECONDS: f64 = 300.0;
/// The paper path's start, a point of its three-cable stretch (a waypoint, where the
/// end-effector is at 60 s) with the path's direction there, and a point of its two-cable
/// stretch (the end-effector at 100 s).
const PATH_START: [f64; 2] = [0.25, 0.43];
const THREE_CABLE_POINT: [f64; 2] = [0.43, 0.43];
const THREE_CABLE_PATH_DIRECTION: [f64; 2] = [0.01, -0.0174];
const TWO_CABLE_POINT: [f64; 2] = [0.55, 0.34];

/// What one run gave.
struct Outcome {
    rms_mm: f64,
    speed_mmps: f64,
    smoothed_max_mm: f64,
    force_n: f64,
    /// Share of the time the slider ran at its speed limit.
    saturated: f64,
}

/// A candidate feedback and its outcome with the estimate late by each of [`DELAYS_MS`].
struct Candidate {
    label: String,
    late: Vec<Option<Outcome>>,
}

impl Candidate {
    fn speed(&self, i: usize) -> f64 {
        self.late[i].as_ref().map_or(f64::INFINITY, |o| o.speed_mmps)
    }

    /// The worst speed error from on time up to `DELAYS_MS[upto]` late.
    fn worst(&self, upto: usize) -> f64 {
        (0..=upto).map(|i| self.speed(i)).fold(0.0, f64::max)
    }

    fn late_summary(&self) -> String {
        let cell = |(d, o): (&usize, &Option<Outcome>)| match o {
            Some(o) if o.saturated > 0.005 => {
                format!("{d} ms {:.3} ({:.0} % at the speed limit)", o.speed_mmps, 100.0 * o.saturated)
            }
            Some(o) => format!("{d} ms {:.3}", o.speed_mmps),
            None => format!("{d} ms unstable"),
        };
        DELAYS_MS.iter().zip(&self.late).map(cell).collect::<Vec<_>>().join(", ")
    }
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

/// `SECONDS` of the axis under `a_cmd = −g · [x̂, v̂, a, ȧ, ∫x̂]` (the truth for `x̂, v̂`
/// with `perfect`), the estimate reaching the controller `delay_ms` late; `None` if it
/// diverges.
fn run(ax: &Axis, k: [f64; 2], g: &Gains, perfect: bool, delay_ms: usize, seed: u64) -> Option<Outcome> {
    let mut s = seed;
    let (mut x, mut v, mut a, mut a_dot, mut cmd) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut xh, mut vh, mut z) = (0.0, 0.0, 0.0);
    let (sq, sr) = ((ax.q * DT).sqrt(), ax.r.sqrt());
    let steps = (SECONDS / DT) as usize;
    let every = (PERIOD / DT).round() as usize;
    // The controller's view of the state, `delay_ms` plant ticks late.
    let mut seen = std::collections::VecDeque::from(vec![(0.0, 0.0); delay_ms + 1]);
    let (mut xs, mut us) = (Vec::with_capacity(steps / 10), Vec::with_capacity(steps / 10));
    let mut saturated = 0usize;
    for i in 0..steps {
        seen.pop_front();
        seen.push_back(if perfect { (x, v) } else { (xh, vh) });
        if i % every == 0 {
            let (px, pv) = seen[0];
            z += PERIOD * px;
            cmd = -(g[0] * px + g[1] * pv + g[2] * a + g[3] * a_dot + g[4] * z);
        }
        match ax.actuator {
            Actuator::Winch { settling_s } => {
                a_dot = (cmd - a) / settling_s;
                a += a_dot * DT;
            }
            Actuator::Slider { mass_kg, damping, gain, max_speed } => {
                a_dot += (gain * (cmd - a) - damping * a_dot) / mass_kg * DT;
                if a_dot.abs() > max_speed {
                    a_dot = a_dot.signum() * max_speed;
                    saturated += 1;
                }
                a += a_dot * DT;
            }
        }
        let u = ax.b * a;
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
        saturated: saturated as f64 / steps as f64,
    })
}

/// Every candidate run at every delay, on the same noise per candidate, over the cores.
fn evaluate(ax: &Axis, k: [f64; 2], gains: Vec<(String, Gains)>) -> Vec<Candidate> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunk = gains.len().div_ceil(threads).max(1);
    std::thread::scope(|scope| {
        let jobs: Vec<_> = gains
            .chunks(chunk)
            .enumerate()
            .map(|(c, part)| {
                scope.spawn(move || {
                    part.iter()
                        .enumerate()
                        .map(|(i, (label, g))| {
                            let seed = 7 + (c * chunk + i) as u64;
                            let late = DELAYS_MS.iter().map(|&d| run(ax, k, g, false, d, seed)).collect();
                            Candidate { label: label.clone(), late }
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        jobs.into_iter().flat_map(|j| j.join().expect("search thread")).collect()
    })
}

/// The search's static gains: `kp b` 10..2000 s⁻², `kv b` 3..125 s⁻¹, `ki` 0 or 4 `kp`
/// (the LQI's ratio), in the actuator's units.
fn static_gains(ax: &Axis) -> Vec<(String, Gains)> {
    let mut out = Vec::new();
    for i in 0..15 {
        let kp = 10.0 * 200f64.powf(i as f64 / 14.0);
        for j in 0..11 {
            let kv = 3.0 * (125.0f64 / 3.0).powf(j as f64 / 10.0);
            for ki in [0.0, 4.0 * kp] {
                out.push((format!("kp {kp:.0}, kv {kv:.1}, ki {ki:.0}"), [kp / ax.b, kv / ax.b, 0.0, 0.0, ki / ax.b]));
            }
        }
    }
    out
}

/// An LQR on the axis with the actuator in its model: the states `[x, v, a, ȧ]` (for the
/// winch `ȧ` is not a state of its own; a decoupled, decaying placeholder keeps the shape),
/// the input `a_cmd`, zero-order hold over the period, and the integral `z` of `x`.
fn actuator_lqr(ax: &Axis, w: [f64; 4]) -> Option<Gains> {
    let [qx, qv, qz, r] = w;
    let mut m = SMatrix::<f64, 5, 5>::zeros();
    m[(0, 1)] = 1.0;
    m[(1, 0)] = -ax.w0sq;
    m[(1, 1)] = -ax.c;
    m[(1, 2)] = ax.b;
    match ax.actuator {
        Actuator::Winch { settling_s } => {
            m[(2, 2)] = -1.0 / settling_s;
            m[(2, 4)] = 1.0 / settling_s;
            m[(3, 3)] = -1.0 / settling_s;
        }
        Actuator::Slider { mass_kg, damping, gain, .. } => {
            m[(2, 3)] = 1.0;
            m[(3, 2)] = -gain / mass_kg;
            m[(3, 3)] = -damping / mass_kg;
            m[(3, 4)] = gain / mass_kg;
        }
    }
    let e = (m * PERIOD).exp();
    let mut a = SMatrix::<f64, 5, 5>::zeros();
    let mut b = SMatrix::<f64, 5, 1>::zeros();
    a.fixed_view_mut::<4, 4>(0, 0).copy_from(&e.fixed_view::<4, 4>(0, 0));
    b.fixed_view_mut::<4, 1>(0, 0).copy_from(&e.fixed_view::<4, 1>(0, 4));
    a[(4, 0)] = PERIOD;
    a[(4, 4)] = 1.0;
    let q = SMatrix::<f64, 5, 5>::from_diagonal(&SVector::<f64, 5>::from([qx, qv, 0.0, 0.0, qz]));
    let r = SMatrix::<f64, 1, 1>::new(r);
    let x = solve_dare(&a, &b, &q, &r, &SdaOptions::default()).ok()?.x;
    let k = discrete_gain(&a, &b, &r, &x).ok()?;
    Some([k[0], k[1], k[2], k[3], k[4]])
}

fn actuator_lqr_gains(ax: &Axis) -> Vec<(String, Gains)> {
    let mut out = Vec::new();
    for qx in [1e2, 1e3, 1e4, 1e5, 1e6] {
        for qv in [1e0, 1e1, 1e2, 1e3] {
            for qz in [0.0, 1e4, 1e6] {
                for r in [1e-4, 1e-2, 1.0, 1e2] {
                    if let Some(g) = actuator_lqr(ax, [qx, qv, qz, r]) {
                        out.push((format!("Q ({qx:.0e}, {qv:.0e}, ∫ {qz:.0e}), R {r:.0e}"), g));
                    }
                }
            }
        }
    }
    out
}

/// The gains of a design on this axis, read on the direction `n` and the inputs `cols`:
/// `nᵀ (B_c K) n` on position and velocity and `nᵀ (B_c K_i) n`, per unit of `b`.
fn axis_gains(robot: &Robot, ax: &Axis, op: &OperatingPoint, w: &LqrWeights) -> Gains {
    let (_, b) = lqr::linearise(robot, op.mode, &op.x0, &op.q0);
    let d = lqr::design(robot, op.mode, &op.x0, &op.q0, w, PERIOD).expect("design");
    let mut b_used = b;
    for j in 0..8 {
        if !op.cols.contains(&j) {
            b_used.column_mut(j).fill(0.0);
        }
    }
    let (bk, bki) = (b_used * d.k, b_used * d.k_i);
    let kp = on_axis(op.n, |r, c| bk[(r, c)], 3, 0);
    let kv = on_axis(op.n, |r, c| bk[(r, c)], 3, 3);
    let ki = on_axis(op.n, |r, c| bki[(r, c)], 3, 0);
    [kp / ax.b, kv / ax.b, 0.0, 0.0, ki / ax.b]
}

/// The controller's own gains on the axis: its weights for the mode's motion model
/// (labelled `label`), then its confirmed weights.
fn own_gains(
    robot: &Robot,
    ax: &Axis,
    op: &OperatingPoint,
    cfg: &ControllerConfig,
    label: &'static str,
) -> [(&'static str, Gains); 2] {
    let model = op.mode.motion_model();
    [
        (label, axis_gains(robot, ax, op, cfg.weights.get(model))),
        ("LQR confirmed weights", axis_gains(robot, ax, op, cfg.confirmed_weights.0.get(model))),
    ]
}

/// `nᵀ M n` of the 2 × 2 block of `m` at `(r0, c0)`.
fn on_axis(n: [f64; 2], m: impl Fn(usize, usize) -> f64, r0: usize, c0: usize) -> f64 {
    n[0] * (m(r0, c0) * n[0] + m(r0, c0 + 1) * n[1]) + n[1] * (m(r0 + 1, c0) * n[0] + m(r0 + 1, c0 + 1) * n[1])
}

/// Where an axis is taken: the mode, its operating point, the direction and the inputs
/// that move it.
struct OperatingPoint {
    mode: Mode,
    x0: [f64; 6],
    q0: Joints,
    /// Unit direction of the axis in the plane.
    n: [f64; 2],
    /// The joints (indices into `[l_s, l_c]`) that move the axis.
    cols: Vec<usize>,
}

/// Mode 1 at rest at the paper path's start, as the feedforward plans it with
/// `tension_margin_n = margin`; the axis is world x, moved by the winches.
fn four_cables_at_start(robot: &Robot, margin: f64) -> OperatingPoint {
    let cfg = FeedforwardConfig { tension_margin_n: margin, ..FeedforwardConfig::default() };
    let (pose, q0) = initial_configuration(robot, &cfg, PATH_START).expect("initial configuration");
    let mode = Mode::new(1).expect("mode 1");
    OperatingPoint { mode, x0: [pose[0], pose[1], pose[2], 0.0, 0.0, 0.0], q0, n: [1.0, 0.0], cols: (4..8).collect() }
}

/// Mode 2 (A failed) at rest in the three-cable stretch, as the feedforward plans it; the
/// axis is the path's direction there, moved by the three winches.
fn three_cables_along_path(robot: &Robot) -> OperatingPoint {
    let cfg = FeedforwardConfig::default();
    let mode = Mode::new(2).expect("mode 2");
    let mid = [0.5 * robot.geometry.rail_span_m; 4];
    let (pose, q0) =
        mode_initial_configuration(robot, &cfg, mode, THREE_CABLE_POINT, 0.7, &mid).expect("three-cable configuration");
    let [dx, dy] = THREE_CABLE_PATH_DIRECTION;
    let n = [dx / dx.hypot(dy), dy / dx.hypot(dy)];
    let cols = mode.healthy().iter().map(|c| 4 + c.index()).collect();
    OperatingPoint { mode, x0: [pose[0], pose[1], pose[2], 0.0, 0.0, 0.0], q0, n, cols }
}

/// Mode 6 (B and D) at rest in the two-cable stretch with the pair at its confirmed
/// tension; the axis is across the B–D line, moved by the two sliders.
fn two_cables_across(robot: &Robot) -> OperatingPoint {
    let d = FeedforwardConfig::default();
    let cfg = FeedforwardConfig { two_cable_tension_n: d.two_cable_confirmed_tension_n, ..d };
    let mode = Mode::new(6).expect("mode 6");
    let mid = [0.5 * robot.geometry.rail_span_m; 4];
    let (pose, q0) =
        mode_initial_configuration(robot, &cfg, mode, TWO_CABLE_POINT, 0.5, &mid).expect("two-cable configuration");
    let line = two_cable_line(&robot.geometry, &q0.ls, mode.healthy(), pose[2]).expect("cable line");
    let n = [-line.direction[1], line.direction[0]];
    let cols = mode.healthy().iter().map(|c| c.index()).collect();
    OperatingPoint { mode, x0: [pose[0], pose[1], pose[2], 0.0, 0.0, 0.0], q0, n, cols }
}

/// The axis of `op`: stiffness, damping and input gain along `n` from the linearisation.
/// With several inputs (two sliders) the input is their combination that moves the axis
/// most per metre, and a speed limit on each slider limits that combination.
fn axis_of(robot: &Robot, params: &PlantParams, op: &OperatingPoint, slider_limit: Option<f64>) -> Axis {
    let (a, b) = lqr::linearise(robot, op.mode, &op.x0, &op.q0);
    let n = op.n;
    let per_input: Vec<f64> = op.cols.iter().map(|&j| n[0] * b[(3, j)] + n[1] * b[(4, j)]).collect();
    let gain = per_input.iter().map(|v| v * v).sum::<f64>().sqrt();
    let actuator = match slider_limit {
        None => Actuator::Winch { settling_s: params.winch.settling_s },
        Some(limit) => {
            let s = &params.slider;
            // The fastest slider of the combination reaches the limit first.
            let share = per_input.iter().map(|v| v.abs()).fold(0.0, f64::max) / gain;
            Actuator::Slider {
                mass_kg: s.mass_kg,
                damping: s.damping_ns_per_m,
                gain: s.gain_n_per_m,
                max_speed: limit / share,
            }
        }
    };
    // The winches (four or three cables) move the axis together: per unit of `b a` the
    // axis moves as one input (b = 1, `a` an acceleration).
    let b_axis = if slider_limit.is_some() { gain } else { 1.0 };
    Axis {
        w0sq: -on_axis(n, |r, c| a[(r, c)], 3, 0),
        c: -on_axis(n, |r, c| a[(r, c)], 3, 3),
        b: b_axis,
        q: params.noise.process_var[3],
        r: params.noise.pose_var[0],
        mass: robot.body.mass_kg,
        actuator,
    }
}

fn study(title: &str, ax: &Axis, own: &[(&str, Gains)]) {
    let (k, sd_x, sd_v) = kalman(ax);
    println!("\n== {title}");
    let act = match ax.actuator {
        Actuator::Winch { settling_s } => format!("winch lag {settling_s} s"),
        Actuator::Slider { max_speed, .. } => {
            format!("sliders {:.0} m/s² per m, at most {:.0} mm/s", ax.b, 1e3 * max_speed)
        }
    };
    println!(
        "axis: stiffness {:.1} s⁻², damping {:.2} s⁻¹, process noise {:.0e} m²/s³, pose noise {:.0e} m², {act}",
        ax.w0sq, ax.c, ax.q, ax.r
    );
    println!("Kalman filter at 1 kHz: position {:.3} mm, velocity {:.2} mm/s (1 σ)", sd_x * 1e3, sd_v * 1e3);
    let show = |name: &str, g: &Gains| {
        for perfect in [false, true] {
            let line = match run(ax, k, g, perfect, 0, 1) {
                Some(o) => format!(
                    "rms {:.3} mm, speed {:.3} mm/s, smoothed max {:.3} mm, force {:.3} N",
                    o.rms_mm, o.speed_mmps, o.smoothed_max_mm, o.force_n
                ),
                None => "unstable".to_string(),
            };
            println!(
                "{name:<34} {:<8} kp {:>7.1} kv {:>6.2} ki {:>7.1} | {line}",
                if perfect { "truth" } else { "estimate" },
                g[0] * ax.b,
                g[1] * ax.b,
                g[4] * ax.b,
            );
        }
        let c =
            Candidate { label: String::new(), late: DELAYS_MS.iter().map(|&d| run(ax, k, g, false, d, 1)).collect() };
        println!("{:<34} speed error with the estimate late by {}", "", c.late_summary());
    };
    show("no feedback", &[0.0; 5]);
    for (name, g) in own {
        show(name, g);
    }
    let found = evaluate(ax, k, static_gains(ax));
    let stable: Vec<&Candidate> = found.iter().filter(|c| c.late[0].is_some()).collect();
    println!(
        "search over {} gains stable on the estimate; per budget of corrective force (on time), the smallest speed error,\n\
         and the smallest worst case over the estimate on time up to late by 5, 10, 15 ms:",
        stable.len()
    );
    for budget in [0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 1.0] {
        let within: Vec<&Candidate> =
            stable.iter().copied().filter(|c| c.late[0].as_ref().is_some_and(|o| o.force_n <= budget)).collect();
        let mut line = match within.iter().min_by(|a, b| a.speed(0).total_cmp(&b.speed(0))) {
            Some(c) => format!("force ≤ {budget:.2} N: {:.3} mm/s ({})", c.speed(0), c.label),
            None => format!("force ≤ {budget:.2} N: no stable gain found"),
        };
        for upto in 1..DELAYS_MS.len() {
            if let Some(c) = within.iter().min_by(|a, b| a.worst(upto).total_cmp(&b.worst(upto)))
                && c.worst(upto).is_finite()
            {
                line += &format!("; ≤ {} ms {:.3} ({})", DELAYS_MS[upto], c.worst(upto), c.label);
            }
        }
        println!("{line}");
    }
    let lqrs = evaluate(ax, k, actuator_lqr_gains(ax));
    println!("LQR with the actuator in its model ({} designs), the smallest worst case up to each delay:", lqrs.len());
    for upto in 0..DELAYS_MS.len() {
        if let Some(c) = lqrs.iter().min_by(|a, b| a.worst(upto).total_cmp(&b.worst(upto))) {
            println!("≤ {:>2} ms: {:.3} mm/s, {}: {}", DELAYS_MS[upto], c.worst(upto), c.label, c.late_summary());
        }
    }
}

fn main() {
    let robot = Robot::default();
    let params = PlantParams::default();
    let cfg = ControllerConfig::default();
    let margin = cfg.feedforward.tension_margin_n;
    for (label, m) in [("with the default margin", margin), ("pretensioned", PRETENSION_MARGIN_N)] {
        let op = four_cables_at_start(&robot, m);
        let ax = axis_of(&robot, &params, &op, None);
        let ev = rcdpr_plant::eval(&robot, &op.x0, &op.q0, &[1.0; 4]);
        let own = own_gains(&robot, &ax, &op, &cfg, "LQR weights (four cables)");
        let title = format!("four cables {label} ({m} N), world x: tensions in the plant {:.2?} N", ev.tau);
        study(&title, &ax, &own);
    }
    let op = three_cables_along_path(&robot);
    let ax = axis_of(&robot, &params, &op, None);
    let ev = rcdpr_plant::eval(&robot, &op.x0, &op.q0, &[0.0, 1.0, 1.0, 1.0]);
    let own = own_gains(&robot, &ax, &op, &cfg, "LQR weights (three cables)");
    let title = format!(
        "three cables (mode 2) at {THREE_CABLE_POINT:?}, along the path {:.3?}: tensions in the plant {:.2?} N",
        op.n, ev.tau
    );
    study(&title, &ax, &own);
    let op = two_cables_across(&robot);
    let ev = rcdpr_plant::eval(&robot, &op.x0, &op.q0, &[0.0, 1.0, 0.0, 1.0]);
    let limit = params.slider.max_speed_mps;
    for (label, lim) in [("as the plant has them", limit), ("ten times as fast", 10.0 * limit)] {
        let ax = axis_of(&robot, &params, &op, Some(lim));
        let own = own_gains(&robot, &ax, &op, &cfg, "LQR weights (two cables)");
        let title = format!(
            "two cables (mode 6) at {TWO_CABLE_POINT:?} across the B–D line {:.3?}, sliders {label}: pair tensions {:.2} N, {:.2} N",
            op.n, ev.tau[1], ev.tau[3]
        );
        study(&title, &ax, &own);
    }
}
