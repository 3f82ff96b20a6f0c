//! Issue 3, the API contract: configuration validation (keys named, rows summing to 1,
//! unknown keys refused), the default Markov matrix's shape (cables fail, do not heal),
//! typed errors instead of panics for NaN/Inf measurements and joints, bad time steps,
//! non-positive-definite covariances and non-finite predictions — each leaving the filter
//! unchanged — log-domain normalisation that cannot underflow, and a wrongly chosen mode
//! being abandoned again.

mod common;

use rcdpr_estimator::ekf::{Matrix3, Matrix6, Vector3, Vector6};
use rcdpr_estimator::{EstimatorConfig, EstimatorError, Imm, ImmParams, ModeBank, RobotImm, normalize_log};
use rcdpr_plant::{Joints, Mode, Plant, PlantParams, Robot};

#[test]
fn default_config_is_valid_and_rows_sum_to_one() {
    let cfg = EstimatorConfig::default();
    let mut errs = Vec::new();
    cfg.validate("estimator", &mut errs);
    assert!(errs.is_empty(), "{errs:?}");
    for row in cfg.markov {
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn default_markov_lets_cables_fail_but_not_heal() {
    use rcdpr_estimator::{DEFAULT_MARKOV_HEAL_FACTOR, DEFAULT_MARKOV_STAY};
    let a = EstimatorConfig::default().markov;
    let off = (1.0 - DEFAULT_MARKOV_STAY) / 6.0;
    // Mode 1's row is the uniform matrix's.
    let uniform = EstimatorConfig::uniform_markov(DEFAULT_MARKOV_STAY);
    for j in 0..7 {
        assert!((a[0][j] - uniform[0][j]).abs() < 1e-15, "a[0][{j}] = {}", a[0][j]);
    }
    // From mode 2 (A failed): on to mode 6 (A and C) at the switch probability; back to
    // mode 1, or over to modes that need A intact, at 1 % of it.
    assert!((a[1][5] - off).abs() < 1e-18);
    for j in [0, 2, 3, 4, 6] {
        assert!((a[1][j] - off * DEFAULT_MARKOV_HEAL_FACTOR).abs() < 1e-18, "a[1][{j}] = {}", a[1][j]);
    }
    // From mode 6 every switch restores a cable; mode 4 (C alone) only by restoring A.
    assert!((a[5][3] - off * DEFAULT_MARKOV_HEAL_FACTOR).abs() < 1e-18);
    assert!((a[5][5] - (1.0 - 6.0 * off * DEFAULT_MARKOV_HEAL_FACTOR)).abs() < 1e-15);
    // Mode 3 (B) → 7 (B and D), mode 5 (D) → 7, mode 4 (C) → 6.
    for (i, j) in [(2, 6), (4, 6), (3, 5)] {
        assert!((a[i][j] - off).abs() < 1e-18, "a[{i}][{j}] = {}", a[i][j]);
    }
    // heal_factor = 1 is the uniform matrix.
    let h1 = EstimatorConfig::no_heal_markov(DEFAULT_MARKOV_STAY, 1.0);
    for i in 0..7 {
        for j in 0..7 {
            assert!((h1[i][j] - uniform[i][j]).abs() < 1e-15, "[{i}][{j}]");
        }
    }
}

#[test]
fn bad_config_values_are_reported_by_key() {
    let mut cfg = EstimatorConfig::default();
    cfg.markov[2][3] += 0.01;
    cfg.markov[4][4] = 1.5;
    cfg.r[1] = 0.0;
    cfg.q[3] = f64::NAN;
    cfg.prob_floor = 0.2;
    cfg.initial_cov[0] = -1.0;
    let mut errs = Vec::new();
    cfg.validate("estimator", &mut errs);
    let keys: Vec<&str> = errs.iter().map(|e| e.key.as_str()).collect();
    for k in [
        "estimator.markov[2]",
        "estimator.markov[4][4]",
        "estimator.markov[4]",
        "estimator.r[1]",
        "estimator.q[3]",
        "estimator.prob_floor",
        "estimator.initial_cov[0]",
    ] {
        assert!(keys.contains(&k), "missing {k} in {keys:?}");
    }
    assert_eq!(errs.len(), 7, "{keys:?}");
    let err = RobotImm::new(Robot::default(), &cfg, [0.43, 0.43, 0.6, 0.0, 0.0, 0.0]).unwrap_err();
    assert!(matches!(err, EstimatorError::Config(ref e) if e.len() == 7));
}

#[test]
fn config_deserialises_with_defaults_and_refuses_unknown_keys() {
    let cfg: EstimatorConfig = serde_json::from_str(r#"{"prob_floor": 1e-6, "r": [1e-4, 1e-4, 1e-4]}"#).unwrap();
    assert_eq!(cfg.prob_floor, 1e-6);
    assert_eq!(cfg.r, [1e-4; 3]);
    assert_eq!(cfg.markov, EstimatorConfig::default().markov);
    assert!(serde_json::from_str::<EstimatorConfig>(r#"{"markov_stay": 0.9}"#).is_err());
}

fn imm_at_rest() -> (RobotImm, Joints) {
    let x = common::rest().x;
    (RobotImm::new(Robot::default(), &EstimatorConfig::default(), x).unwrap(), common::joints())
}

#[test]
fn bad_inputs_are_refused_and_leave_the_filter_unchanged() {
    let (mut imm, q) = imm_at_rest();
    let pose = [common::rest().x[0], common::rest().x[1], common::rest().x[2]];
    imm.step(1e-3, &pose, &q).unwrap();
    let before = *imm.estimate();
    let mut nan_pose = pose;
    nan_pose[2] = f64::NAN;
    assert!(matches!(imm.step(1e-3, &nan_pose, &q), Err(EstimatorError::NonFiniteMeasurement { index: 2, .. })));
    let mut bad = q;
    bad.ls[1] = f64::INFINITY;
    assert!(matches!(imm.step(1e-3, &pose, &bad), Err(EstimatorError::BadJoints { index: 1, .. })));
    let mut bad = q;
    bad.lc[3] = 0.0;
    assert!(matches!(imm.step(1e-3, &pose, &bad), Err(EstimatorError::BadJoints { index: 7, .. })));
    for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        assert!(matches!(imm.step(dt, &pose, &q), Err(EstimatorError::BadTimeStep(_))));
    }
    assert_eq!(*imm.estimate(), before);
    // And it carries on normally.
    imm.step(1e-3, &pose, &q).unwrap();
    assert!(imm.reset([f64::NAN; 6]).is_err());
    imm.reset(common::rest().x).unwrap();
    assert_eq!(imm.estimate().most_probable, Mode::ALL[0]);
}

struct Constant(f64);
impl ModeBank<2> for Constant {
    type Input = ();
    fn check_input(&self, _: &()) -> Result<(), EstimatorError> {
        Ok(())
    }
    fn propagate(&self, mode: usize, x: &Vector6, _: f64, _: &()) -> (Vector6, Matrix6) {
        let v = if mode == 1 { self.0 } else { 0.0 };
        (x.add_scalar(v), Matrix6::identity())
    }
}

fn params(r: f64) -> ImmParams<2> {
    ImmParams {
        markov: [[0.9, 0.1], [0.1, 0.9]],
        q: Matrix6::identity() * 1e-3,
        r: Matrix3::from_diagonal(&Vector3::from_element(r)),
        prob_floor: 0.0,
    }
}

#[test]
fn numerical_failures_are_typed_errors() {
    let p0 = Matrix6::identity() * 1e-2;
    // Innovation covariance E = P + R not positive definite.
    let mut imm = Imm::new(Constant(0.0), params(-1.0), Vector6::zeros(), p0, [0.5, 0.5]).unwrap();
    assert!(matches!(imm.step(0.01, &[0.0; 3], &()), Err(EstimatorError::NotPositiveDefinite { mode: 0, .. })));
    // A model producing NaN.
    let mut imm = Imm::new(Constant(f64::NAN), params(1e-2), Vector6::zeros(), p0, [0.5, 0.5]).unwrap();
    assert_eq!(imm.step(0.01, &[0.0; 3], &()), Err(EstimatorError::NonFinitePrediction { mode: 1 }));
    assert_eq!(*imm.x(), Vector6::zeros());
    // Initial covariance not positive definite.
    let bad = Imm::new(Constant(0.0), params(1e-2), Vector6::zeros(), -p0, [0.5, 0.5]);
    assert!(matches!(bad, Err(EstimatorError::NotPositiveDefinite { .. })));
}

#[test]
fn log_domain_weights_do_not_underflow_and_respect_the_floor() {
    // Raw densities e^-100000 would all be 0.0: normalised in logs they are fine.
    let w = normalize_log(&[-1e5, -1e5 - 1.0, -1e5 - 2000.0], 0.0);
    assert!((w[0] - 1.0 / (1.0 + (-1.0f64).exp())).abs() < 1e-15);
    assert!((w[0] + w[1] - 1.0).abs() < 1e-15 && w[2] == 0.0);
    let w = normalize_log(&[0.0, -3000.0, -3000.0], 1e-6);
    assert!(w.iter().all(|&v| v > 0.99e-6));
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
}

#[test]
fn a_wrongly_chosen_mode_is_abandoned() {
    // Start certain of mode 7 (B and D failed) on a healthy robot: mode 1 must take over
    // quickly and keep it.
    let mut cfg = EstimatorConfig::default();
    cfg.initial_weights = [cfg.prob_floor; 7];
    cfg.initial_weights[6] = 1.0 - 6.0 * cfg.prob_floor;
    let rest = common::rest();
    let mut plant = Plant::new(Robot::default(), PlantParams { noise_scale: 1.0, ..Default::default() }, rest, 5);
    let mut imm = RobotImm::new(Robot::default(), &cfg, rest.x).unwrap();
    assert_eq!(imm.estimate().most_probable, Mode::new(7).unwrap());
    let q = common::joints();
    let mut t = 0.0;
    let mut last_wrong = 0.0;
    while t < 3.0 {
        let (m, _) = plant.step(t, common::DT, &q);
        t += common::DT;
        if imm.step(common::DT, &m.pose, &m.joints).unwrap().most_probable != Mode::ALL[0] {
            last_wrong = t;
        }
    }
    println!("wrong initial mode abandoned after {last_wrong:.3} s");
    assert!(last_wrong < 0.3, "mode 1 only held from {last_wrong} s");
}
