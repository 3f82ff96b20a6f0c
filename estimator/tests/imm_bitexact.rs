//! Issue 30: the faster IMM step computes what the step before it computed. The step as it
//! was is frozen in `reference/imm_baseline.rs`; here both run side by side on long
//! sequences — the plant with each of the seven modes' cables failing, measurements and
//! joints perturbed at random, non-default configurations (uniform Markov matrix, no
//! floor, a `−0` in `Q` that sends the covariance propagation to its dense path), and the
//! filterpy benchmark's dense linear modes — and after every step every state, covariance,
//! weight, log-likelihood, predicted weight and innovation must agree to [`REL_TOL`]
//! relative, and every error must be the same error.
//!
//! Not to the bit: the faster step reorders the arithmetic (the innovation covariance
//! inverted by its adjugate, the mixing spread as one product over all modes about a
//! common centre, reciprocals where the old step divided), so the results differ in their
//! last bits. The tolerance is far above that rounding (≈1e-15 relative; the tests print
//! the worst they see) and far below anything the filter's outputs are used for, so a
//! real change of the computation still fails here; the filterpy oracle
//! (`imm_filterpy.rs`) holds both steps to 1e-9 of an independent implementation.

#[path = "reference/imm_baseline.rs"]
mod baseline;
mod common;

use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rcdpr_estimator::ekf::{Matrix3, Matrix6, Vector6};
use rcdpr_estimator::{EstimatorConfig, EstimatorError, Imm, ImmParams, ModeBank, RobotImm};
use rcdpr_plant::{CableFailure, Mode, N_MODES, Plant, PlantParams, Robot};
use serde::Deserialize;

/// The relative tolerance per output (see the header).
const REL_TOL: f64 = 1e-9;

/// The worst relative difference seen so far, for the report.
static WORST: std::sync::Mutex<f64> = std::sync::Mutex::new(0.0);

/// `a` and `b` agree to [`REL_TOL`] relative, entry by entry; an entry's scale is its own
/// magnitude or, if larger, `scale[i]`: for a state its standard deviation `√P_ii` (a
/// velocity near zero is judged against its uncertainty), for a covariance entry
/// `√(P_ii P_jj)` (an off-diagonal that cancels to near zero is judged against the
/// variances it comes from), for an innovation — the difference of two nearly equal poses
/// — the pose, for a weight 1 (a probability; one far below the floor-free run's 1e-200 is
/// `exp` of a log-likelihood whose last bits it magnifies), for a log-likelihood 1 (its
/// absolute difference is the relative difference of the likelihood, and it is a sum of
/// terms that may cancel to near zero).
fn close_all(what: &str, k: usize, a: &[f64], b: &[f64], scale: &[f64]) {
    assert_eq!(a.len(), b.len());
    let mut worst = 0.0f64;
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let s = y.abs().max(scale[i]);
        let rel = if x == y { 0.0 } else { (x - y).abs() / s };
        assert!(rel <= REL_TOL, "step {k}: {what}[{i}] new {x:e} vs old {y:e} (relative {rel:.1e})");
        worst = worst.max(rel);
    }
    let mut w = WORST.lock().unwrap();
    *w = w.max(worst);
    if std::env::var("IMM_TOL_TRACE").is_ok() && worst > 1e-12 {
        println!("TRACE step {k} {what} {worst:.1e}");
    }
}

fn close(what: &str, k: usize, a: &[f64], b: &[f64]) {
    close_all(what, k, a, b, &vec![0.0; a.len()]);
}

/// A state against the standard deviations of its covariance `p` (column-major 6×6).
fn close_state(what: &str, k: usize, a: &[f64], b: &[f64], p: &[f64]) {
    let scale: Vec<f64> = (0..a.len()).map(|i| p[i * 7].abs().sqrt()).collect();
    close_all(what, k, a, b, &scale);
}

/// A 6×6 covariance (column-major slice), entries judged against `√(P_ii P_jj)`.
fn close_cov(what: &str, k: usize, a: &[f64], b: &[f64]) {
    let scale: Vec<f64> = (0..36).map(|n| (b[(n % 6) * 7] * b[(n / 6) * 7]).abs().sqrt()).collect();
    close_all(what, k, a, b, &scale);
}

fn report(name: &str) {
    println!("{name}: worst relative difference so far (all tests) {:.1e}", *WORST.lock().unwrap());
}

fn same_bits(what: &str, k: usize, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            x.to_bits() == y.to_bits(),
            "step {k}: {what}[{i}] new {x:e} ({:#x}) vs old {y:e} ({:#x})",
            x.to_bits(),
            y.to_bits()
        );
    }
}

/// Every output of the two filters, to the tolerance.
fn compare<B: ModeBank<K>, C: ModeBank<K>, const K: usize>(
    k: usize,
    new: &Imm<B, K>,
    old: &baseline::BaselineImm<C, K>,
) {
    close_state("x", k, new.x().as_slice(), old.x().as_slice(), old.p().as_slice());
    close_cov("P", k, new.p().as_slice(), old.p().as_slice());
    close_all("weights", k, new.weights(), old.weights(), &[1.0; K]);
    close_all("log-likelihoods", k, new.log_likelihoods(), old.log_likelihoods(), &[1.0; K]);
    close("predicted weights", k, new.predicted_weights(), old.predicted_weights());
    for j in 0..K {
        let (xj, pj) = (old.mode_x(j).as_slice(), old.mode_p(j).as_slice());
        close_state(&format!("mode {j} x"), k, new.mode_x(j).as_slice(), xj, pj);
        close_cov(&format!("mode {j} P"), k, new.mode_p(j).as_slice(), old.mode_p(j).as_slice());
        let pose: Vec<f64> = xj[..3].iter().map(|v| v.abs()).collect();
        close_all(
            &format!("mode {j} innovation"),
            k,
            new.innovations()[j].as_slice(),
            old.innovations()[j].as_slice(),
            &pose,
        );
    }
}

/// Plant with `mode`'s cables failing at 0.4 s; measured poses (and, if `perturb`, joints)
/// disturbed at random on top of the plant's own noise; both filters on every measurement
/// for `steps` steps. Returns the steps on which each mode was the most probable.
fn robot_run(seed: u64, mode: Mode, cfg: &EstimatorConfig, steps: usize, perturb: bool) -> [usize; N_MODES] {
    let q = common::joints();
    let failures = mode.failed().iter().map(|cable| CableFailure { cable, at_s: 0.4, ramp_s: 0.1 }).collect();
    let params = PlantParams { noise_scale: 1.0, failures, ..Default::default() };
    let mut plant = Plant::new(Robot::default(), params, common::rest(), seed);
    let m0 = plant.measure(0.0);
    let x0 = [m0.pose[0], m0.pose[1], m0.pose[2], 0.0, 0.0, 0.0];
    let mut new = RobotImm::new(Robot::default(), cfg, x0).expect("valid estimator");
    let mut old = baseline::baseline_robot_imm(Robot::default(), cfg, x0).expect("valid estimator");
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x30);
    let pose_noise = Normal::new(0.0, 2e-3).unwrap();
    let joint_noise = Normal::new(0.0, 1e-3).unwrap();
    let mut most_probable = [0; N_MODES];
    let mut t = 0.0;
    for k in 0..steps {
        let (mut m, _) = plant.step(t, common::DT, &q);
        t += common::DT;
        if perturb {
            for v in &mut m.pose {
                *v += pose_noise.sample(&mut rng);
            }
            for v in m.joints.ls.iter_mut().chain(m.joints.lc.iter_mut()) {
                *v += joint_noise.sample(&mut rng);
            }
        }
        let a = new.step(common::DT, &m.pose, &m.joints).map(|e| e.most_probable);
        let b = old.step(common::DT, &m.pose, &m.joints);
        match (a, b) {
            (Ok(best), Ok(())) => most_probable[best.number() as usize - 1] += 1,
            (Err(ea), Err(eb)) => assert_eq!(format!("{ea:?}"), format!("{eb:?}"), "step {k}: different errors"),
            (a, b) => panic!("step {k}: new {a:?}, old {b:?}"),
        }
        compare(k, new.imm(), &old);
    }
    most_probable
}

#[test]
fn every_mode_failing_agrees_with_the_old_step() {
    let cfg = EstimatorConfig::default();
    let seen = common::over_seeds(N_MODES as u64 * 2, |s| {
        let mode = Mode::ALL[(s / 2) as usize];
        (mode, robot_run(s, mode, &cfg, 3000, s % 2 == 1))
    });
    // The runs exercise every mode as the leading one, not only the healthy robot.
    let mut led = [0; N_MODES];
    for (_, counts) in &seen {
        for j in 0..N_MODES {
            led[j] += counts[j];
        }
    }
    println!("steps led by each mode: {led:?}");
    for (mode, counts) in &seen {
        println!("{mode:?}: {counts:?}");
    }
    assert!(seen.iter().filter(|(m, c)| c[m.number() as usize - 1] > 1000).count() >= 10, "{seen:?}");
    report("every mode failing");
}

#[test]
fn other_configurations_agree_with_the_old_step() {
    // The 2022 setup's uniform 0.70 / 0.05 matrix without a floor.
    let loose = EstimatorConfig {
        markov: core::array::from_fn(|i| core::array::from_fn(|j| if i == j { 0.70 } else { 0.05 })),
        prob_floor: 0.0,
        ..Default::default()
    };
    robot_run(101, Mode::ALL[3], &loose, 1500, true);
    // A −0 on the diagonal of Q: the noise term keeps that sign, so the propagation takes
    // its dense path (and the structured one for none of the modes).
    let mut neg_zero = EstimatorConfig::default();
    neg_zero.q[2] = -0.0;
    robot_run(102, Mode::ALL[5], &neg_zero, 1500, true);
    // Zero process noise on the pose, a large initial covariance.
    let mut other = EstimatorConfig::default();
    other.q[0] = 0.0;
    other.q[1] = 0.0;
    other.initial_cov = [1e-2, 1e-2, 1e-2, 1.0, 1.0, 1.0];
    robot_run(103, Mode::ALL[6], &other, 1500, true);
    report("other configurations");
}

// ---- The filterpy benchmark's dense linear modes (`imm_filterpy.rs`), through the generic IMM.

#[derive(Deserialize)]
struct Reference {
    dt: f64,
    f: Vec<Vec<Vec<f64>>>,
    b: Vec<Vec<Vec<f64>>>,
    q: Vec<Vec<f64>>,
    r: Vec<Vec<f64>>,
    markov: Vec<Vec<f64>>,
    mu0: Vec<f64>,
    x0: Vec<f64>,
    p0: Vec<Vec<f64>>,
    u: Vec<Vec<f64>>,
    z: Vec<Vec<f64>>,
}

fn mat<const R: usize, const C: usize>(rows: &[Vec<f64>]) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|r, c| rows[r][c])
}

#[derive(Clone)]
struct LinearModes {
    f: [Matrix6; 3],
    b: [SMatrix<f64, 6, 3>; 3],
}

impl ModeBank<3> for LinearModes {
    type Input = SVector<f64, 3>;
    fn check_input(&self, _: &Self::Input) -> Result<(), EstimatorError> {
        Ok(())
    }
    fn propagate(&self, mode: usize, x: &Vector6, _dt: f64, u: &Self::Input) -> (Vector6, Matrix6) {
        (self.f[mode] * x + self.b[mode] * u, self.f[mode])
    }
}

#[test]
fn dense_linear_modes_agree_with_the_old_step() {
    let rf: Reference = serde_json::from_str(include_str!("reference/imm_reference.json")).expect("reference JSON");
    let bank = LinearModes {
        f: core::array::from_fn(|j| mat::<6, 6>(&rf.f[j])),
        b: core::array::from_fn(|j| mat::<6, 3>(&rf.b[j])),
    };
    let markov: [[f64; 3]; 3] = core::array::from_fn(|i| core::array::from_fn(|j| rf.markov[i][j]));
    let params = ImmParams { markov, q: mat::<6, 6>(&rf.q), r: mat::<3, 3>(&rf.r) as Matrix3, prob_floor: 0.0 };
    let (x0, p0) = (Vector6::from_column_slice(&rf.x0), mat::<6, 6>(&rf.p0));
    let mu0 = [rf.mu0[0], rf.mu0[1], rf.mu0[2]];
    let mut new = Imm::new(bank.clone(), params, x0, p0, mu0).expect("imm");
    let mut old = baseline::BaselineImm::new(bank, params, x0, p0, mu0).expect("imm");
    // The benchmark's 500 steps, then its measurements replayed with random offsets of
    // the size of its measurement noise (R = 1e-3 I). Not larger: with offsets of 0.5
    // (16 σ) the weights saturate at 0 and 1 on log-likelihoods down to −1e6, and the old
    // step itself is ill-conditioned there — one ulp more in one measurement moves its own
    // outputs by 1e-9 within 260 steps — so no reordering of its arithmetic could be held
    // to a tolerance; with 0.02 that sensitivity stays ≈1e-12 over the 5000 steps.
    let mut rng = ChaCha8Rng::seed_from_u64(30);
    let jitter = Normal::new(0.0, 0.02).unwrap();
    for k in 0..5000 {
        let (z, u) = (&rf.z[k % rf.z.len()], SVector::<f64, 3>::from_column_slice(&rf.u[k % rf.u.len()]));
        let dz: [f64; 3] = if k < rf.z.len() { [0.0; 3] } else { core::array::from_fn(|_| jitter.sample(&mut rng)) };
        let z = [z[0] + dz[0], z[1] + dz[1], z[2] + dz[2]];
        let a = new.step(rf.dt, &z, &u);
        let b = old.step(rf.dt, &z, &u);
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "step {k}");
        compare(k, &new, &old);
    }
    report("dense linear modes");
}

#[test]
fn written_out_jacobian_is_the_dual_pass_over_the_plant_dynamics() {
    use rand::RngExt;
    use rcdpr_estimator::RobotModes;
    let (new, old) = (RobotModes::new(Robot::default()), baseline::BaselineRobotModes::new(Robot::default()));
    let rest = common::rest();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for n in 0..20_000 {
        // Around the rest pose, far from it, and with payouts long enough to slacken cables.
        let spread = if n % 2 == 0 { 0.02 } else { 0.15 };
        let mut x = Vector6::from(rest.x);
        for i in 0..6 {
            x[i] += spread * (rng.random::<f64>() - 0.5) * if i < 3 { 1.0 } else { 10.0 };
        }
        let mut q = common::joints();
        for i in 0..4 {
            q.ls[i] += 0.1 * (rng.random::<f64>() - 0.5);
            q.lc[i] += if n % 3 == 0 { 0.3 * rng.random::<f64>() } else { 0.02 * (rng.random::<f64>() - 0.5) };
        }
        for mode in 0..N_MODES {
            let (f1, j1) = new.f_and_jacobian(mode, &x, &q);
            let (f0, j0) = old.f_and_jacobian(mode, &x, &q);
            // f and x⁻ = x + f Δt are the plant's operations: the same bits …
            same_bits("f", n, f1.as_slice(), f0.as_slice());
            let (xp1, phi1) = new.propagate(mode, &x, 1e-3, &q);
            let (xp0, phi0) = old.propagate(mode, &x, 1e-3, &q);
            same_bits("x⁻", n, xp1.as_slice(), xp0.as_slice());
            // … F is written out: the dual pass's value to rounding, each row of ∂a/∂x_e
            // against its largest entry (the terms of a row are of that size and cancel in
            // the small ones), and Φ = I + F Δt with it.
            for r in 0..6 {
                let scale = (0..6).map(|c| j0[(r, c)].abs()).fold(0.0, f64::max);
                for c in 0..6 {
                    let (a, b) = (j1[(r, c)], j0[(r, c)]);
                    assert!((a - b).abs() <= 1e-12 * scale, "sample {n}, mode {mode}: F[{r}][{c}] {a:e} vs {b:e}");
                    let (a, b) = (phi1[(r, c)], phi0[(r, c)]);
                    assert!((a - b).abs() <= 1e-12 * scale * 1e-3 + 0.0, "sample {n}, mode {mode}: Φ[{r}][{c}]");
                }
            }
        }
    }
}
