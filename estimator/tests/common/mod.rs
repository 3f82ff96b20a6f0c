//! Shared scenario for the detection tests: the robot at rest with fixed joint commands,
//! the Table-1 plant noise, and a closed run of plant + estimator that records what the
//! issue judges (most probable mode, NaN, covariance symmetry and definiteness).

#![allow(dead_code)]

use std::sync::OnceLock;

use nalgebra::SMatrix;
use rcdpr_estimator::{EstimatorConfig, RobotImm};
use rcdpr_plant::{Cable, CableFailure, CableSet, Joints, Mode, Plant, PlantParams, PlantState, Robot};

/// Estimator and plant period, s (§6.1: 1 kHz).
pub const DT: f64 = 1e-3;

/// Fixed joint command: sliders mid-rail, equal payouts 0.30 m (≈0.77 N per cable at
/// rest, inside the 0.5–1 N the controller would command).
pub fn joints() -> Joints {
    Joints { ls: [0.28; 4], lc: [0.30; 4] }
}

/// The state the robot settles in with [`joints`] held, noise-free (rotated ≈ π/4).
pub fn rest() -> PlantState {
    static REST: OnceLock<PlantState> = OnceLock::new();
    *REST.get_or_init(|| {
        let q = joints();
        let params = PlantParams { noise_scale: 0.0, ..Default::default() };
        let mut plant = Plant::new(Robot::default(), params, PlantState::at_rest([0.43, 0.43, 0.0], q), 0);
        let mut t = 0.0;
        for _ in 0..30_000 {
            plant.integrate(t, DT, &q);
            t += DT;
        }
        *plant.state()
    })
}

/// What one run recorded.
pub struct Run {
    /// Most probable mode after each step `k` (time `(k + 1) DT`).
    pub mode: Vec<Mode>,
    /// Largest `|P − Pᵀ|` entry seen.
    pub max_asym: f64,
    /// Whether every combined covariance was positive definite and every estimate finite.
    pub all_finite_pd: bool,
    /// Weights and log-likelihoods after each step (only when asked for).
    pub trace: Vec<([f64; 7], [f64; 7])>,
}

impl Run {
    /// Time of the estimate after step `k`.
    pub fn time(k: usize) -> f64 {
        (k + 1) as f64 * DT
    }

    /// Detection delay of `mode` for an onset at `onset_s`, judged up to `until_s`: the
    /// time from onset until the most probable mode is `mode` and stays so until
    /// `until_s`. `None` if it is not `mode` at the end of the window.
    pub fn detection_delay(&self, mode: Mode, onset_s: f64, until_s: f64) -> Option<f64> {
        let k0 = (onset_s / DT).round() as usize;
        let k1 = ((until_s / DT).round() as usize).min(self.mode.len());
        let last_wrong = (k0..k1).rev().find(|&k| self.mode[k] != mode);
        match last_wrong {
            None => Some(0.0),
            Some(k) if k + 1 < k1 => Some(Self::time(k + 1) - onset_s),
            Some(_) => None,
        }
    }

    /// Steps in `[from_s, until_s)` whose most probable mode is not `mode`.
    pub fn wrong_steps(&self, mode: Mode, from_s: f64, until_s: f64) -> usize {
        let k0 = (from_s / DT).round() as usize;
        let k1 = ((until_s / DT).round() as usize).min(self.mode.len());
        (k0..k1).filter(|&k| self.mode[k] != mode).count()
    }
}

/// The mode with exactly `failed` cables failed.
pub fn mode_of(failed: &[Cable]) -> Mode {
    Mode::from_failed(failed.iter().fold(CableSet::EMPTY, |s, c| s.with(*c))).expect("a working mode")
}

/// Plant (Table-1 noise, `noise_scale = 1`) from [`rest`] with the joints held, and the
/// default estimator started from the first measured pose at zero velocity; runs to
/// `t_end_s`.
pub fn run(seed: u64, failures: &[(Cable, f64)], t_end_s: f64, cfg: &EstimatorConfig) -> Run {
    run_traced(seed, failures, t_end_s, cfg, false)
}

/// [`run`], optionally recording the weights and log-likelihoods of every step.
pub fn run_traced(seed: u64, failures: &[(Cable, f64)], t_end_s: f64, cfg: &EstimatorConfig, traced: bool) -> Run {
    let q = joints();
    let failures = failures.iter().map(|&(cable, at_s)| CableFailure { cable, at_s, ramp_s: 0.1 }).collect();
    let params = PlantParams { noise_scale: 1.0, failures, ..Default::default() };
    let mut plant = Plant::new(Robot::default(), params, rest(), seed);
    let m0 = plant.measure(0.0);
    let x0 = [m0.pose[0], m0.pose[1], m0.pose[2], 0.0, 0.0, 0.0];
    let mut imm = RobotImm::new(Robot::default(), cfg, x0).expect("valid estimator");
    let n = (t_end_s / DT).round() as usize;
    let mut out = Run { mode: Vec::with_capacity(n), max_asym: 0.0, all_finite_pd: true, trace: Vec::new() };
    let mut t = 0.0;
    for _ in 0..n {
        let (m, _) = plant.step(t, DT, &q);
        t += DT;
        let e = imm.step(DT, &m.pose, &m.joints).expect("estimator step");
        let p = SMatrix::<f64, 6, 6>::from_fn(|r, c| e.p[r][c]);
        out.max_asym = out.max_asym.max((p - p.transpose()).abs().max());
        let finite = e.x.iter().chain(e.weights.iter()).chain(e.p.iter().flatten()).all(|v| v.is_finite());
        if !finite || p.cholesky().is_none() {
            out.all_finite_pd = false;
        }
        out.mode.push(e.most_probable);
        if traced {
            out.trace.push((e.weights, e.log_likelihood));
        }
    }
    out
}

/// Run `f(seed)` for seeds `0..n` on two threads (the machine has two cores).
pub fn over_seeds<T: Send>(n: u64, f: impl Fn(u64) -> T + Sync) -> Vec<T> {
    let f = &f;
    std::thread::scope(|s| {
        let odd = s.spawn(move || (1..n).step_by(2).map(f).collect::<Vec<_>>());
        let even: Vec<T> = (0..n).step_by(2).map(f).collect();
        let odd = odd.join().expect("worker thread");
        let mut all = Vec::with_capacity(n as usize);
        let (mut e, mut o) = (even.into_iter(), odd.into_iter());
        for k in 0..n {
            all.push(if k % 2 == 0 { e.next() } else { o.next() }.expect("one result per seed"));
        }
        all
    })
}

/// `(min, median, max)` of a non-empty list.
pub fn stats(v: &[f64]) -> (f64, f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    (s[0], s[s.len() / 2], s[s.len() - 1])
}
