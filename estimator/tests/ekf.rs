//! Issue 3, the model-matched filters: on a linear system the EKF (dual-number Jacobian,
//! `Φ = I + F Δt`, Joseph update) reproduces a textbook linear Kalman filter to 1e-12; the
//! robot modes' exact Jacobian `F = ∂f/∂x` matches central differences (relative error
//! ≤ 1e-6) at random states for every mode; the log-likelihood is the Gaussian density.

use nalgebra::{DMatrix, DVector, SMatrix};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rcdpr_estimator::ekf::{self, Matrix3, Matrix6, Vector3, Vector6};
use rcdpr_estimator::{EstimatorError, Imm, ImmParams, ModeBank, RobotModes};
use rcdpr_plant::{Dual, Joints, Mode, Robot, Scalar};

/// A linear continuous model `ẋ = A x + B u` written generically like the plant
/// dynamics, linearised by dual numbers exactly as an EKF would.
struct LinearContinuous {
    a: [[f64; 6]; 6],
    b: [[f64; 2]; 6],
}

impl LinearContinuous {
    fn f<T: Scalar>(&self, x: &[T; 6], u: &[f64; 2]) -> [T; 6] {
        core::array::from_fn(|i| {
            let mut s = T::cst(self.b[i][0] * u[0] + self.b[i][1] * u[1]);
            for (xj, aij) in x.iter().zip(self.a[i]) {
                s += *xj * aij;
            }
            s
        })
    }
}

impl ModeBank<1> for LinearContinuous {
    type Input = [f64; 2];
    fn check_input(&self, _: &[f64; 2]) -> Result<(), EstimatorError> {
        Ok(())
    }
    fn propagate(&self, _mode: usize, x: &Vector6, dt: f64, u: &[f64; 2]) -> (Vector6, Matrix6) {
        let xd: [Dual<6>; 6] = core::array::from_fn(|i| Dual::var(x[i], i));
        let fd = self.f(&xd, u);
        let jac = Matrix6::from_fn(|r, c| fd[r].eps[c]);
        let f = Vector6::from_fn(|r, _| fd[r].re);
        (x + f * dt, Matrix6::identity() + jac * dt)
    }
}

#[test]
fn ekf_on_a_linear_system_is_the_linear_kalman_filter() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut n = || -> f64 { StandardNormal.sample(&mut rng) };
    // Spring–damper per axis plus weak couplings, two inputs.
    let mut a = [[0.0; 6]; 6];
    for i in 0..3 {
        a[i][i + 3] = 1.0;
        a[3 + i][i] = -(4.0 + i as f64);
        a[3 + i][3 + i] = -0.5;
    }
    a[3][1] = 0.3;
    a[5][0] = -0.2;
    let b = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.5, -0.5]];
    let model = LinearContinuous { a, b };
    let dt = 0.01;
    let qc = [1e-6, 1e-6, 1e-6, 1e-2, 2e-2, 3e-2];
    let r = Matrix3::from_diagonal(&Vector3::new(1e-3, 2e-3, 1.5e-3));
    let params = ImmParams { markov: [[1.0]], q: Matrix6::from_diagonal(&qc.into()), r, prob_floor: 0.0 };
    let x0 = Vector6::new(0.1, -0.2, 0.05, 0.0, 0.0, 0.0);
    let p0 = Matrix6::from_diagonal(&Vector6::from_element(0.01));
    let mut imm = Imm::new(model, params, x0, p0, [1.0]).expect("imm");

    // Independent linear KF: dynamic matrices, textbook (non-Joseph) update, explicit inverse.
    let fd = DMatrix::from_fn(6, 6, |i, j| if i == j { 1.0 } else { 0.0 } + a[i][j] * dt);
    let bd = DMatrix::from_fn(6, 2, |i, j| b[i][j] * dt);
    let h = DMatrix::from_fn(3, 6, |i, j| if i == j { 1.0 } else { 0.0 });
    let qd = DMatrix::from_fn(6, 6, |i, j| if i == j { qc[i] * dt } else { 0.0 });
    let rd = DMatrix::from_fn(3, 3, |i, j| r[(i, j)]);
    let mut x = DVector::from_column_slice(x0.as_slice());
    let mut p = DMatrix::from_fn(6, 6, |i, j| p0[(i, j)]);
    let mut truth = DVector::from_column_slice(&[0.12, -0.18, 0.04, 0.1, 0.0, -0.1]);
    for k in 0..400 {
        let u = [(k as f64 * 0.05).sin(), 0.5 * (k as f64 * 0.03).cos()];
        let ud = DVector::from_column_slice(&u);
        truth = &fd * &truth + &bd * &ud + DVector::from_fn(6, |i, _| n() * (qc[i] * dt).sqrt());
        let z: [f64; 3] = core::array::from_fn(|i| truth[i] + n() * r[(i, i)].sqrt());

        x = &fd * &x + &bd * &ud;
        p = &fd * &p * fd.transpose() + &qd;
        let s = &h * &p * h.transpose() + &rd;
        let kg = &p * h.transpose() * s.try_inverse().expect("S invertible");
        x = &x + &kg * (DVector::from_column_slice(&z) - &h * &x);
        p = (DMatrix::identity(6, 6) - &kg * &h) * &p;

        imm.step(dt, &z, &u).expect("step");
        for i in 0..6 {
            let e = (imm.x()[i] - x[i]).abs();
            assert!(e <= 1e-12 * x[i].abs().max(1.0), "step {k}: x[{i}] differs by {e:e}");
            for j in 0..6 {
                let e = (imm.p()[(i, j)] - p[(i, j)]).abs();
                assert!(e <= 1e-12 * p[(i, i)].abs().max(p[(j, j)].abs()), "step {k}: P[{i}][{j}] differs by {e:e}");
            }
        }
        assert_eq!(imm.weights()[0], 1.0);
    }
}

#[test]
fn update_log_likelihood_is_the_gaussian_density() {
    let x = Vector6::new(0.4, 0.5, 0.6, 0.01, -0.02, 0.1);
    let mut p = Matrix6::from_diagonal(&Vector6::new(2e-6, 3e-6, 1e-6, 1e-4, 1e-4, 1e-4));
    p[(0, 1)] = 5e-7;
    p[(1, 0)] = 5e-7;
    p[(0, 3)] = 1e-6;
    p[(3, 0)] = 1e-6;
    let r = Matrix3::from_diagonal(&Vector3::from_element(1e-5));
    let z = Vector3::new(0.403, 0.498, 0.601);
    let up = ekf::update(&x, &p, &z, &r).expect("PD");
    let s: Matrix3 = p.fixed_view::<3, 3>(0, 0) + r;
    let e = z - x.fixed_rows::<3>(0);
    let dens = (-0.5 * (e.transpose() * s.try_inverse().unwrap() * e)[0]).exp()
        / ((2.0 * std::f64::consts::PI).powi(3) * s.determinant()).sqrt();
    assert!((up.log_likelihood - dens.ln()).abs() < 1e-10, "{} vs {}", up.log_likelihood, dens.ln());
    // Joseph form equals the simple form for the optimal gain, and stays symmetric.
    let k = p.fixed_columns::<3>(0) * s.try_inverse().unwrap();
    let mut ikh = Matrix6::identity();
    ikh.fixed_columns_mut::<3>(0).copy_from(&(SMatrix::<f64, 6, 3>::identity() - k));
    let simple = ikh * p;
    assert!((up.p - simple).abs().max() < 1e-18);
    assert_eq!(up.p, up.p.transpose());
}

fn central_jacobian(modes: &RobotModes, mode: usize, x: &Vector6, q: &Joints) -> Matrix6 {
    let scale = Mode::ALL[mode].healthy().mask();
    let mut jac = Matrix6::zeros();
    for c in 0..6 {
        let h = 1e-6 * x[c].abs().max(1e-2);
        let (mut xp, mut xm) = (*x, *x);
        xp[c] += h;
        xm[c] -= h;
        let fp = rcdpr_plant::f(modes.robot(), &xp.into(), q, &scale);
        let fm = rcdpr_plant::f(modes.robot(), &xm.into(), q, &scale);
        for r in 0..6 {
            jac[(r, c)] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    jac
}

#[test]
fn jacobian_matches_central_differences_for_every_mode() {
    let robot = Robot::default();
    let modes = RobotModes::new(robot.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut checked = [0; 7];
    let mut worst = 0.0f64;
    while checked.iter().any(|&c| c < 25) {
        let x = Vector6::new(
            rng.random_range(0.38..0.48),
            rng.random_range(0.38..0.48),
            rng.random_range(-1.0..1.5),
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
            rng.random_range(-1.0..1.0),
        );
        let q = Joints {
            ls: core::array::from_fn(|_| rng.random_range(0.1..0.46)),
            lc: core::array::from_fn(|_| rng.random_range(0.25..0.33)),
        };
        let eval = rcdpr_plant::eval(&robot, &x.into(), &q, &[1.0; 4]);
        // Away from the slack kink (|stretch| > 1 mm), where f is smooth.
        if eval.lp.iter().zip(q.lc.iter()).any(|(lp, lc)| (lp - lc).abs() < 1e-3) {
            continue;
        }
        for (mode, count) in checked.iter_mut().enumerate() {
            let (f, jac) = modes.f_and_jacobian(mode, &x, &q);
            let f_ref = rcdpr_plant::f(&robot, &x.into(), &q, &Mode::ALL[mode].healthy().mask());
            assert!((f - Vector6::from(f_ref)).abs().max() < 1e-12 * (1.0 + f.abs().max()));
            let fd = central_jacobian(&modes, mode, &x, &q);
            let rel = (jac - fd).norm() / jac.norm();
            worst = worst.max(rel);
            assert!(rel <= 1e-6, "mode {}: relative error {rel:e}\n{jac}\n{fd}", mode + 1);
            // The plant crate's own dual-number Jacobian to rounding (the estimator's is
            // written out).
            let pj = rcdpr_plant::jacobian_x(&robot, &x.into(), &q, &Mode::ALL[mode].healthy().mask());
            assert!((jac - Matrix6::from_fn(|r, c| pj[r][c])).abs().max() <= 1e-12 * jac.abs().max());
            // And Φ = I + F Δt, x⁻ = x + f Δt (eq. 11).
            let (xp, phi) = modes.propagate(mode, &x, 1e-3, &q);
            assert!((xp - (x + f * 1e-3)).abs().max() == 0.0);
            assert!((phi - (Matrix6::identity() + jac * 1e-3)).abs().max() == 0.0);
            *count += 1;
        }
    }
    println!("worst relative Jacobian error {worst:.1e}");
}
