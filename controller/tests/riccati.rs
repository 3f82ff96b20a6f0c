//! The Riccati solver (SDA) against `scipy.linalg.solve_discrete_are` on textbook systems
//! and the discretised linearised robot in each motion model (reference made by
//! `tests/reference/gen_dare_reference.py`), its residual, the discrete gain, and its
//! typed errors.

mod common {
    pub mod operating_points;
}

use common::operating_points::{REFERENCE_MODES, robot_system};
use nalgebra::SMatrix;
use rcdpr_controller::ControllerConfig;
use rcdpr_controller::riccati::{RiccatiError, SdaOptions, dare_residual, discrete_gain, solve_dare, spectral_radius};
use rcdpr_plant::{Mode, Robot};
use serde_json::Value;

const REFERENCE: &str = include_str!("reference/dare_reference.json");

fn mat<const R: usize, const C: usize>(v: &Value) -> SMatrix<f64, R, C> {
    let rows = v.as_array().expect("rows");
    assert_eq!(rows.len(), R);
    SMatrix::from_fn(|r, c| {
        let row = rows[r].as_array().expect("row");
        assert_eq!(row.len(), C);
        row[c].as_f64().expect("number")
    })
}

fn dims(s: &Value) -> (usize, usize) {
    let b = s["b"].as_array().expect("b");
    (b.len(), b[0].as_array().expect("b row").len())
}

/// Solve one reference system with the SDA and compare with scipy; returns the SDA's
/// doubling count.
fn check<const N: usize, const M: usize>(s: &Value) -> usize
where
    nalgebra::Const<N>: nalgebra::DimMin<nalgebra::Const<N>, Output = nalgebra::Const<N>>,
{
    let name = s["name"].as_str().expect("name");
    let a = mat::<N, N>(&s["a"]);
    let b = mat::<N, M>(&s["b"]);
    let q = mat::<N, N>(&s["q"]);
    let r = mat::<M, M>(&s["r"]);
    let x_ref = mat::<N, N>(&s["x"]);
    let k_ref = mat::<M, N>(&s["k"]);
    let sol = solve_dare(&a, &b, &q, &r, &SdaOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
    let x = sol.x;
    let dx = (x - x_ref).norm() / x_ref.norm();
    let res = dare_residual(&a, &b, &q, &r, &x);
    let k = discrete_gain(&a, &b, &r, &x).expect("gain");
    let dk = (k - k_ref).norm() / k_ref.norm();
    let rho = spectral_radius(&(a - b * k));
    println!(
        "{name}: {} doublings, residual {res:.1e}, |X-X_scipy|/|X| {dx:.1e}, |K-K_scipy|/|K| {dk:.1e}, rho {rho:.6}",
        sol.iterations
    );
    assert!(res <= 1e-9, "{name}: residual {res}");
    assert!(dx <= 1e-9, "{name}: X differs from scipy by {dx}");
    assert!(dk <= 1e-9, "{name}: K differs from scipy by {dk}");
    assert!(rho < 1.0, "{name}: closed loop spectral radius {rho}");
    assert!((rho - s["spectral_radius"].as_f64().expect("rho")).abs() < 1e-9, "{name}: rho");
    // X symmetric positive semi-definite.
    assert!((x - x.transpose()).norm() <= 1e-14 * x.norm(), "{name}: X not symmetric");
    let ev = nalgebra::DMatrix::from_column_slice(N, N, x.as_slice()).symmetric_eigenvalues();
    assert!(ev.iter().all(|&l| l >= -1e-12 * x.norm()), "{name}: X not PSD: {ev}");
    sol.iterations
}

fn systems() -> Vec<Value> {
    let doc: Value = serde_json::from_str(REFERENCE).expect("reference JSON");
    doc["systems"].as_array().expect("systems").clone()
}

#[test]
fn sda_matches_scipy_on_every_reference_system() {
    let systems = systems();
    assert!(systems.len() >= 5, "at least five reference systems");
    for s in &systems {
        let its = match dims(s) {
            (1, 1) => check::<1, 1>(s),
            (2, 1) => check::<2, 1>(s),
            (3, 2) => check::<3, 2>(s),
            (4, 1) => check::<4, 1>(s),
            (5, 2) => check::<5, 2>(s),
            (6, 3) => check::<6, 3>(s),
            (6, 4) => check::<6, 4>(s),
            d => panic!("no dispatch for dimensions {d:?}"),
        };
        // Quadratic convergence: a few dozen doublings at most, where the plain Riccati
        // recursion needs thousands.
        assert!(its <= 30, "{}: {its} doublings", s["name"]);
    }
    // The linearised robot in each motion model is among them.
    for n in REFERENCE_MODES {
        assert!(systems.iter().any(|s| s["name"] == format!("robot_mode{n}")), "robot mode {n} missing");
    }
}

/// The robot systems in the reference are the ones the current code designs for: the
/// plant's linearisation, the ZOH, the input selection and the default weights have not
/// moved since the reference was made (else: rerun the example and the script).
#[test]
fn reference_robot_systems_are_current() {
    let robot = Robot::default();
    let cfg = ControllerConfig::default();
    let systems = systems();
    for n in REFERENCE_MODES {
        let mode = Mode::new(n).expect("mode");
        let now = robot_system(&robot, mode, cfg.weights.get(mode.motion_model()), cfg.lqr_period_s);
        let s = systems.iter().find(|s| s["name"] == now.name.as_str()).expect("robot system in reference");
        for (key, m) in [("a", &now.a), ("b", &now.b), ("q", &now.q), ("r", &now.r)] {
            let stored = s[key].as_array().expect("matrix");
            assert_eq!(stored.len(), m.len(), "{} {key} rows", now.name);
            for (sr, mr) in stored.iter().zip(m) {
                for (sv, mv) in sr.as_array().expect("row").iter().zip(mr) {
                    let sv = sv.as_f64().expect("number");
                    assert!((sv - mv).abs() <= 1e-12 * (1.0 + mv.abs()), "{} {key}: stored {sv}, now {mv}", now.name);
                }
            }
        }
    }
}

/// The discrete gain satisfies the closed-loop Lyapunov identity
/// `X = Q + KᵀRK + (A − BK)ᵀ X (A − BK)` (true only for `K = (R + BᵀXB)⁻¹BᵀXA`); the
/// continuous-time formula `R⁻¹BᵀX` does not, and with a cheap input (`R = 10⁻³`) it
/// destabilises the sampled double integrator.
#[test]
fn gain_is_the_discrete_one() {
    let t = 0.1;
    let a = SMatrix::<f64, 2, 2>::new(1.0, t, 0.0, 1.0);
    let b = SMatrix::<f64, 2, 1>::new(0.5 * t * t, t);
    let q = SMatrix::<f64, 2, 2>::new(1.0, 0.0, 0.0, 0.1);
    let r = SMatrix::<f64, 1, 1>::new(1e-3);
    let x = solve_dare(&a, &b, &q, &r, &SdaOptions::default()).expect("dare").x;
    let k = discrete_gain(&a, &b, &r, &x).expect("gain");
    let acl = a - b * k;
    let lyap = q + k.transpose() * r * k + acl.transpose() * x * acl;
    assert!((lyap - x).norm() <= 1e-12 * x.norm());
    assert!(spectral_radius(&acl) < 1.0);
    let k_cont = r.cholesky().expect("R").solve(&(b.transpose() * x));
    let acl_c = a - b * k_cont;
    let lyap_c = q + k_cont.transpose() * r * k_cont + acl_c.transpose() * x * acl_c;
    assert!((lyap_c - x).norm() > 1e-3 * x.norm());
    assert!(spectral_radius(&acl_c) > 1.1, "ρ = {}", spectral_radius(&acl_c));
}

#[test]
fn scalar_dare_has_the_closed_form_root() {
    // x = a²x − a²b²x²/(r + b²x) + q  ⇔  b²x² + (r(1 − a²) − q b²) x − q r = 0.
    let (a, b, q, r) = (1.2_f64, 0.5_f64, 2.0_f64, 0.3_f64);
    let (qa, qb, qc) = (b * b, r * (1.0 - a * a) - q * b * b, -q * r);
    let root = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
    let sol = solve_dare(
        &SMatrix::<f64, 1, 1>::new(a),
        &SMatrix::<f64, 1, 1>::new(b),
        &SMatrix::<f64, 1, 1>::new(q),
        &SMatrix::<f64, 1, 1>::new(r),
        &SdaOptions::default(),
    )
    .expect("dare");
    assert!((sol.x[(0, 0)] - root).abs() <= 1e-12 * root);
}

#[test]
fn typed_errors_not_panics() {
    let one = SMatrix::<f64, 1, 1>::new(1.0);
    let opts = SdaOptions::default();
    // Non-finite input.
    let nan = SMatrix::<f64, 1, 1>::new(f64::NAN);
    assert_eq!(solve_dare(&nan, &one, &one, &one, &opts), Err(RiccatiError::NonFinite { what: "A" }));
    // R not positive definite.
    let neg = SMatrix::<f64, 1, 1>::new(-1.0);
    assert_eq!(solve_dare(&one, &one, &one, &neg, &opts), Err(RiccatiError::NotPositiveDefinite { what: "R" }));
    // Indefinite Q with G₀ = 1 makes W = 1 + G₀H₀ = 0 exactly.
    assert_eq!(solve_dare(&one, &one, &neg, &one, &opts), Err(RiccatiError::SingularW { iteration: 0 }));
    // Not stabilisable: an unstable mode no input reaches. H_k grows like 4^(2^k).
    let two = SMatrix::<f64, 1, 1>::new(2.0);
    let zero = SMatrix::<f64, 1, 1>::new(0.0);
    let e = solve_dare(&two, &zero, &one, &one, &opts).expect_err("unstabilisable");
    assert!(matches!(e, RiccatiError::NonFinite { .. } | RiccatiError::NoConvergence { .. }), "{e:?}");
    // Too few doublings allowed.
    let t = 0.1;
    let a = SMatrix::<f64, 2, 2>::new(1.0, t, 0.0, 1.0);
    let b = SMatrix::<f64, 2, 1>::new(0.5 * t * t, t);
    let q = SMatrix::<f64, 2, 2>::identity();
    let e = solve_dare(&a, &b, &q, &one, &SdaOptions { max_iter: 2, ..opts }).expect_err("two doublings");
    assert!(matches!(e, RiccatiError::NoConvergence { iterations: 2, .. }), "{e:?}");
}
