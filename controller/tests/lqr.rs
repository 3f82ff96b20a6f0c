//! The LQR bank (§5.4): exact ZOH discretisation, input selection per motion model, the
//! discrete gain, closed-loop stability of the linearised robot in every mode, damping of
//! the nonlinear plant, gain caching and failure handling.

mod common {
    pub mod operating_points;
}

use common::operating_points::operating_point;
use nalgebra::{SMatrix, SVector};
use rcdpr_controller::lqr::{self, GainUpdate, InputMatrix, LqrBank, LqrError, LqrInputs, StateMatrix};
use rcdpr_controller::riccati::{discrete_gain, spectral_radius};
use rcdpr_controller::{ControllerConfig, LqrWeights};
use rcdpr_plant::{CableFailure, Joints, Mode, Plant, PlantParams, PlantState, Robot, f};

const T: f64 = 0.02;

fn weights(mode: Mode) -> LqrWeights {
    ControllerConfig::default().weights.get(mode.motion_model()).clone()
}

/// Three decoupled damped masses `ṗ = v, v̇ = −c v + b u` with `c = 0, 2, 7` have the
/// closed-form ZOH `A_d = [[1, (1 − e^{−cT})/c], [0, e^{−cT}]]`,
/// `B_d = b [(cT − 1 + e^{−cT})/c², (1 − e^{−cT})/c]` (`[T²/2, T]` for `c = 0`).
#[test]
fn zoh_matches_the_closed_form_of_damped_masses() {
    let (c, b) = ([0.0, 2.0, 7.0], [1.0, 3.0, 0.5]);
    let mut a_c = StateMatrix::zeros();
    let mut b_c = InputMatrix::zeros();
    for i in 0..3 {
        a_c[(i, 3 + i)] = 1.0;
        a_c[(3 + i, 3 + i)] = -c[i];
        b_c[(3 + i, 2 * i + 1)] = b[i];
    }
    let (a_d, b_d) = lqr::zoh(&a_c, &b_c, T);
    let mut a_x = StateMatrix::zeros();
    let mut b_x = InputMatrix::zeros();
    for i in 0..3 {
        let (ci, e) = (c[i], (-c[i] * T).exp());
        let (phi, gam) = if ci == 0.0 { (T, 0.5 * T * T) } else { ((1.0 - e) / ci, (ci * T - 1.0 + e) / (ci * ci)) };
        a_x[(i, i)] = 1.0;
        a_x[(i, 3 + i)] = phi;
        a_x[(3 + i, 3 + i)] = e;
        b_x[(i, 2 * i + 1)] = b[i] * gam;
        b_x[(3 + i, 2 * i + 1)] = b[i] * phi;
    }
    assert!((a_d - a_x).amax() < 1e-14, "A_d error {}", (a_d - a_x).amax());
    assert!((b_d - b_x).amax() < 1e-14, "B_d error {}", (b_d - b_x).amax());
}

/// On the linearised robot the ZOH equals a fine RK4 integration of `ẋ = A x + B u` over
/// one period with `u` held (columns of `[A_d B_d]` from unit initial states / inputs).
#[test]
fn zoh_of_the_robot_matches_integration() {
    let robot = Robot::default();
    let mode = Mode::new(1).expect("mode");
    let (x0, q0) = operating_point(&robot, mode);
    let (a_c, b_c) = lqr::linearise(&robot, mode, &x0, &q0);
    let (a_d, b_d) = lqr::zoh(&a_c, &b_c, T);
    let flow = |x: SVector<f64, 6>, u: SVector<f64, 8>| -> SVector<f64, 6> {
        let rhs = |x: &SVector<f64, 6>| a_c * x + b_c * u;
        let n = 2000;
        let h = T / n as f64;
        let mut x = x;
        for _ in 0..n {
            let k1 = rhs(&x);
            let k2 = rhs(&(x + 0.5 * h * k1));
            let k3 = rhs(&(x + 0.5 * h * k2));
            let k4 = rhs(&(x + h * k3));
            x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        x
    };
    for j in 0..6 {
        let col = flow(SVector::<f64, 6>::from_fn(|i, _| (i == j) as u8 as f64), SVector::zeros());
        assert!((col - a_d.column(j)).amax() < 1e-12, "A_d column {j}");
    }
    for j in 0..8 {
        let col = flow(SVector::zeros(), SVector::<f64, 8>::from_fn(|i, _| (i == j) as u8 as f64));
        assert!((col - b_d.column(j)).amax() < 1e-11 * (1.0 + b_d.column(j).amax()), "B_d column {j}");
    }
}

#[test]
fn inputs_are_winches_and_with_two_cables_sliders_too() {
    let cols = |n: u8| LqrInputs::of(Mode::new(n).expect("mode")).columns().to_vec();
    assert_eq!(cols(1), vec![4, 5, 6, 7]);
    assert_eq!(cols(2), vec![5, 6, 7]);
    assert_eq!(cols(3), vec![4, 6, 7]);
    assert_eq!(cols(4), vec![4, 5, 7]);
    assert_eq!(cols(5), vec![4, 5, 6]);
    assert_eq!(cols(6), vec![1, 3, 5, 7]); // A, C failed: sliders and winches of B, D
    assert_eq!(cols(7), vec![0, 2, 4, 6]); // B, D failed: sliders and winches of A, C
}

/// In every mode: the operating point is a rest point, the gain is the discrete one
/// `(R + BᵀXB)⁻¹BᵀXA` of the selected inputs (zero rows elsewhere), and the linearised
/// closed loop is stable and better damped than the open loop.
#[test]
fn discrete_gain_stabilises_the_linearised_robot_in_every_mode() {
    let robot = Robot::default();
    for mode in Mode::ALL {
        let (x0, q0) = operating_point(&robot, mode);
        let xdot = f(&robot, &x0, &q0, &mode.healthy().mask());
        assert!(xdot.iter().all(|v| v.abs() < 1e-12), "mode {}: not at rest {xdot:?}", mode.number());
        // The plain design (eq. 26), whose gain follows from the 6-state DARE checked here;
        // the integral action is tested below.
        let w = LqrWeights { q_integral: 0.0, ..weights(mode) };
        let d = lqr::design(&robot, mode, &x0, &q0, &w, T).expect("design");
        let cols = LqrInputs::of(mode);
        let cols = cols.columns();
        for j in 0..8 {
            if !cols.contains(&j) {
                assert!(d.k.row(j).iter().all(|&v| v == 0.0), "mode {}: joint {j} must not be used", mode.number());
            }
        }
        let check = |k_sel: &dyn Fn(usize, usize) -> f64| {
            for (c, &j) in cols.iter().enumerate() {
                for s in 0..6 {
                    let (got, want) = (d.k[(j, s)], k_sel(c, s));
                    assert!((got - want).abs() <= 1e-12 * (1.0 + want.abs()), "mode {} K[{j},{s}]", mode.number());
                }
            }
        };
        let q = StateMatrix::from_diagonal(&SVector::from(w.q_diag));
        match cols.len() {
            3 => {
                let b = SMatrix::<f64, 6, 3>::from_fn(|r, c| d.b[(r, cols[c])]);
                let r = SMatrix::<f64, 3, 3>::identity() * w.r;
                let k = discrete_gain(&d.a, &b, &r, &d.x).expect("gain");
                check(&|c, s| k[(c, s)]);
                assert!(rcdpr_controller::dare_residual(&d.a, &b, &q, &r, &d.x) < 1e-9);
            }
            4 => {
                let b = SMatrix::<f64, 6, 4>::from_fn(|r, c| d.b[(r, cols[c])]);
                let r = SMatrix::<f64, 4, 4>::identity() * w.r;
                let k = discrete_gain(&d.a, &b, &r, &d.x).expect("gain");
                check(&|c, s| k[(c, s)]);
                assert!(rcdpr_controller::dare_residual(&d.a, &b, &q, &r, &d.x) < 1e-9);
            }
            n => panic!("{n} inputs"),
        }
        let rho_ol = spectral_radius(&d.a);
        let rho_cl = spectral_radius(&(d.a - d.b * d.k));
        assert!((rho_cl - d.spectral_radius).abs() < 1e-12);
        println!("mode {}: rho open {rho_ol:.4}, closed {rho_cl:.4}, {} doublings", mode.number(), d.iterations);
        assert!(rho_cl < 1.0 && rho_cl < rho_ol, "mode {}: rho {rho_cl} vs open {rho_ol}", mode.number());
        // Every closed-loop pole is at least as damped as ζ = 0.3 (ours: "well damped").
        let ev = nalgebra::DMatrix::from_column_slice(6, 6, (d.a - d.b * d.k).as_slice()).complex_eigenvalues();
        for z in ev.iter() {
            let s = z.ln() / T;
            let zeta = -s.re / s.norm();
            assert!(zeta > 0.3, "mode {}: pole {s} has ζ = {zeta}", mode.number());
        }
    }
}

/// Peak speed `|(ẋ, ẏ)|` over `[t0, t1]` of the nonlinear plant (noise off) started at the
/// operating point of `mode` with a velocity kick, the command held at `q0` (open loop)
/// or `q0 − K (x − x0)` refreshed at 50 Hz from the true state.
fn kicked_run(robot: &Robot, mode: Mode, closed: bool, t0: f64, t1: f64) -> (f64, f64) {
    let (x0, q0) = operating_point(robot, mode);
    let d = lqr::design(robot, mode, &x0, &q0, &weights(mode), T).expect("design");
    let failures = mode.failed().iter().map(|cable| CableFailure { cable, at_s: -1.0, ramp_s: 0.0 }).collect();
    let params = PlantParams { noise_scale: 0.0, failures, ..Default::default() };
    let mut init = PlantState::at_rest([x0[0], x0[1], x0[2]], q0);
    init.x[3] = 0.02;
    init.x[4] = -0.015;
    init.x[5] = 0.05;
    let mut plant = Plant::new(robot.clone(), params, init, 0);
    let (dt, mut t, mut cmd) = (1e-3, 0.0, q0);
    let (mut peak, mut max_dq) = (0.0_f64, 0.0_f64);
    for i in 0..(t1 / dt).round() as usize {
        if closed && i % 20 == 0 {
            let x = plant.state().x;
            let dq = d.k * SVector::<f64, 6>::from_fn(|j, _| x[j] - x0[j]);
            let q = q0.to_array();
            cmd = Joints::from_array(&core::array::from_fn(|j| q[j] - dq[j]));
            max_dq = max_dq.max(dq.amax());
        }
        plant.step(t, dt, &cmd);
        t += dt;
        let x = plant.state().x;
        if t >= t0 {
            peak = peak.max(x[3].hypot(x[4]));
        }
    }
    (peak, max_dq)
}

#[test]
fn lqr_damps_the_nonlinear_plant_faster_than_the_open_loop() {
    let robot = Robot::default();
    for n in [1, 2, 6] {
        let mode = Mode::new(n).expect("mode");
        let v0 = 0.02_f64.hypot(0.015);
        let (open, _) = kicked_run(&robot, mode, false, 1.5, 2.5);
        let (closed, max_dq) = kicked_run(&robot, mode, true, 1.5, 2.5);
        let (r_open, r_closed) = (open / v0, closed / v0);
        println!(
            "mode {n}: peak speed over [1.5, 2.5] s / kick: open {r_open:.2e}, LQR {r_closed:.2e}; max |δq| {max_dq:.4} m"
        );
        assert!(r_closed < 0.2 * r_open, "mode {n}: LQR {r_closed} vs open loop {r_open}");
        assert!(max_dq < 0.01, "mode {n}: corrections of {max_dq} m are not small");
    }
}

#[test]
fn gains_are_cached_until_the_operating_point_moves() {
    let robot = Robot::default();
    let cfg = ControllerConfig::default();
    let mut bank = LqrBank::new(robot.clone(), cfg.weights.clone(), cfg.confirmed_weights.clone(), T);
    let mode = Mode::new(2).expect("mode");
    let (x0, q0) = operating_point(&robot, mode);
    assert!(bank.commands(&x0)[mode.index()].is_none());
    assert_eq!(bank.set_operating_point(mode, &x0, &q0), Ok(GainUpdate::Recomputed));
    let k = *bank.lqr(mode).gain();
    assert_eq!(bank.set_operating_point(mode, &x0, &q0), Ok(GainUpdate::Unchanged));
    // The failed cable A's joints do not enter mode 2's model: taken over, no new design.
    let mut q_a = q0;
    q_a.ls[0] += 0.01;
    q_a.lc[0] += 0.01;
    assert_eq!(bank.set_operating_point(mode, &x0, &q_a), Ok(GainUpdate::Unchanged));
    assert_eq!(bank.lqr(mode).operating_point().expect("set").1, &q_a);
    assert_eq!(bank.lqr(mode).designs(), 1);
    assert_eq!(bank.lqr(mode).gain(), &k);
    // Eq. (27) at the operating point and off it.
    assert_eq!(bank.commands(&x0)[mode.index()], Some(q_a));
    let mut x = x0;
    x[3] = 0.01;
    let q = bank.commands(&x)[mode.index()].expect("command");
    for j in 0..8 {
        let want = q_a.to_array()[j] - k[(j, 3)] * 0.01;
        assert!((q.to_array()[j] - want).abs() < 1e-15);
    }
    // A healthy cable's joint moves: recomputed.
    let mut q_b = q_a;
    q_b.lc[1] += 1e-4;
    assert_eq!(bank.set_operating_point(mode, &x0, &q_b), Ok(GainUpdate::Recomputed));
    assert_eq!(bank.lqr(mode).designs(), 2);
    assert_ne!(bank.lqr(mode).gain(), &k);
    // Other modes untouched.
    assert!(Mode::ALL.iter().filter(|m| **m != mode).all(|m| bank.lqr(*m).designs() == 0));
}

#[test]
fn a_failed_design_or_invalid_target_keeps_the_previous_gain() {
    let robot = Robot::default();
    let mode = Mode::new(1).expect("mode");
    let mut bank = bank_of(&robot);
    let (x0, q0) = operating_point(&robot, mode);
    bank.set_operating_point(mode, &x0, &q0).expect("first design");
    let k = *bank.lqr(mode).gain();
    // Non-finite operating point: rejected before anything changes.
    let mut bad = q0;
    bad.lc[2] = f64::NAN;
    let e = bank.set_operating_point(mode, &x0, &bad).expect_err("NaN");
    assert!(matches!(e, LqrError::InvalidOperatingPoint { mode: 1, .. }), "{e}");
    assert_eq!(bank.lqr(mode).operating_point().expect("kept").1, &q0);
    // All cables slack (payouts longer than the cables): B = 0 and the free end-effector's
    // position is marginally stable and unreachable, so there is no stabilising solution.
    let slack = Joints { ls: q0.ls, lc: [1.0; 4] };
    let e = bank.set_operating_point(mode, &x0, &slack).expect_err("slack");
    assert!(matches!(e, LqrError::Riccati { mode: 1, .. } | LqrError::Unstable { mode: 1, .. }), "{e}");
    assert_eq!(bank.lqr(mode).gain(), &k, "previous gain kept");
    assert_eq!(bank.lqr(mode).last_error(), Some(&e));
    assert_eq!(bank.lqr(mode).designs(), 1);
    // Invalid feedforward target: reported, nothing changes.
    let e = bank.reject_target(mode);
    assert_eq!(e, LqrError::InvalidTarget { mode: 1 });
    assert_eq!(bank.lqr(mode).gain(), &k);
    // Back to a good point: a fresh design, the error clears.
    assert_eq!(bank.set_operating_point(mode, &x0, &q0), Ok(GainUpdate::Recomputed));
    assert!(bank.lqr(mode).last_error().is_none());
    assert!((bank.lqr(mode).gain() - k).amax() < 1e-15);
}

/// Integral action (LQI, `q_integral > 0`): on the discretised linear model of every
/// three- and four-cable mode, a constant disturbance force leaves a position offset under
/// the plain LQR and none with the integral of the position error fed back; the
/// augmented closed loop is stable.
#[test]
fn integral_action_cancels_a_constant_disturbance_on_the_linear_model() {
    let robot = Robot::default();
    for n in [1, 2, 3] {
        let mode = Mode::new(n).expect("mode");
        let (x0, q0) = operating_point(&robot, mode);
        let plain = LqrWeights { q_integral: 0.0, ..weights(mode) };
        let lqi = LqrWeights { q_integral: 1e6, ..weights(mode) };
        let offset = |w: &LqrWeights| {
            let d = lqr::design(&robot, mode, &x0, &q0, w, T).expect("design");
            assert!(d.spectral_radius < 1.0, "mode {n}: augmented loop not stable");
            if w.q_integral == 0.0 {
                assert!(d.k_i.iter().all(|&v| v == 0.0));
            } else {
                assert!(d.k_i.amax() > 0.0, "mode {n}: no integral gain");
            }
            // 0.05 N along x and y on the end-effector, held by the ZOH per period.
            let mut dist = SVector::<f64, 6>::zeros();
            dist[3] = 0.05 / robot.body.mass_kg * T;
            dist[4] = -0.05 / robot.body.mass_kg * T;
            let (mut x, mut z) = (SVector::<f64, 6>::zeros(), SVector::<f64, 2>::zeros());
            for _ in 0..5000 {
                let u = -(d.k * x) - d.k_i * z;
                z += SVector::<f64, 2>::new(x[0], x[1]) * T;
                x = d.a * x + d.b * u + dist;
            }
            x[0].hypot(x[1])
        };
        let (p, i) = (offset(&plain), offset(&lqi));
        println!("mode {n}: steady offset under 0.05 N: LQR {:.3} mm, LQI {:.2e} mm", p * 1e3, i * 1e3);
        assert!(p > 1e-4, "mode {n}: the plain LQR should leave an offset, got {p}");
        assert!(i < 1e-9, "mode {n}: the LQI left {i} m");
    }
}

/// The integral is held at zero while the position error exceeds the reset distance, and
/// accumulates `period · error` below it.
#[test]
fn the_integral_resets_beyond_the_reset_distance() {
    let robot = Robot::default();
    let mode = Mode::new(1).expect("mode");
    let (x0, q0) = operating_point(&robot, mode);
    let mut bank = bank_of(&robot);
    bank.set_operating_point(mode, &x0, &q0).expect("design");
    let refs = [(x0, q0); 7];
    let mut x = x0;
    x[0] += 0.002;
    bank.tick(&x, &refs, &[false; 7], 0.005);
    bank.tick(&x, &refs, &[false; 7], 0.005);
    let z = bank.lqr(mode).integral();
    assert!((z[0] - 2.0 * T * 0.002).abs() < 1e-15 && z[1].abs() < 1e-15, "{z:?}");
    x[0] = x0[0] + 0.006;
    bank.tick(&x, &refs, &[false; 7], 0.005);
    assert_eq!(bank.lqr(mode).integral(), [0.0, 0.0]);
}

fn bank_of(robot: &Robot) -> LqrBank {
    let cfg = ControllerConfig::default();
    LqrBank::new(robot.clone(), cfg.weights, cfg.confirmed_weights, T)
}

/// Where the confirmed weights of a motion model differ from its weights, each operating
/// point gets both gains; a tick applies the confirmed one only for the modes it marks
/// confirmed, and the integral runs with either.
#[test]
fn a_confirmed_mode_applies_the_gain_of_the_confirmed_weights() {
    let robot = Robot::default();
    let cfg = ControllerConfig::default();
    for n in [1, 2, 6] {
        let mode = Mode::new(n).expect("mode");
        let model = mode.motion_model();
        assert_ne!(cfg.weights.get(model), cfg.confirmed_weights.0.get(model), "mode {n}: defaults differ");
        let (x0, q0) = operating_point(&robot, mode);
        let mut bank = bank_of(&robot);
        bank.set_operating_point(mode, &x0, &q0).expect("design");
        let lqr = bank.lqr(mode);
        let plain = lqr::design(&robot, mode, &x0, &q0, cfg.weights.get(model), T).expect("design");
        let tight = lqr::design(&robot, mode, &x0, &q0, cfg.confirmed_weights.0.get(model), T).expect("design");
        assert_eq!(lqr.gain(), &plain.k);
        assert_eq!(lqr.confirmed_gain(), Some(&tight.k));
        // The same error, commanded unconfirmed and confirmed.
        let mut x = x0;
        x[0] += 1e-3;
        x[4] += 2e-3;
        let refs = [(x0, q0); 7];
        let mut flags = [false; 7];
        let q_plain = bank.tick(&x, &refs, &flags, 0.005)[mode.index()].expect("command");
        flags[mode.index()] = true;
        let z = bank.lqr(mode).integral();
        let q_tight = bank.tick(&x, &refs, &flags, 0.005)[mode.index()].expect("command");
        let dx = SVector::<f64, 6>::from_fn(|i, _| x[i] - x0[i]);
        let want = |k: &lqr::GainMatrix, ki: &lqr::IntegralGain, z: [f64; 2]| {
            let dq = k * dx + ki * SVector::<f64, 2>::from(z);
            let q = q0.to_array();
            core::array::from_fn::<f64, 8, _>(|j| q[j] - dq[j])
        };
        let close = |a: [f64; 8], b: [f64; 8]| a.iter().zip(&b).all(|(p, q)| (p - q).abs() < 1e-12);
        assert!(close(q_plain.to_array(), want(&plain.k, &plain.k_i, [0.0; 2])), "mode {n}: unconfirmed");
        assert!(close(q_tight.to_array(), want(&tight.k, &tight.k_i, z)), "mode {n}: confirmed");
        assert!(z[0] > 0.0, "mode {n}: the integral ran on the unconfirmed tick");
    }
}

/// With two cables `Q`'s position and velocity entries are read along the cable line
/// (`q_diag[0]`, `[3]`) and across it (`[1]`, `[4]`): mode 6's B–D line lies about
/// horizontal, mode 7's A–C line about vertical, so the same weights land on different
/// world axes. Equal entries give exactly the diagonal, and so does any weight of a
/// three- or four-cable mode.
#[test]
fn two_cable_state_weight_is_read_along_and_across_the_cable_line() {
    let robot = Robot::default();
    let w = LqrWeights { q_diag: [1e6, 1e4, 1.0, 300.0, 30.0, 5.0], r: 1.0, q_integral: 0.0 };
    for (n, ends) in [(6u8, [1usize, 3]), (7, [0, 2])] {
        let mode = Mode::new(n).unwrap();
        let (_, q0) = operating_point(&robot, mode);
        let q = lqr::state_weight(&robot, mode, &q0, &w);
        let (p, e) = (robot.geometry.anchor(ends[0], q0.ls[ends[0]]), robot.geometry.anchor(ends[1], q0.ls[ends[1]]));
        let len = (e[0] - p[0]).hypot(e[1] - p[1]);
        let u = SVector::<f64, 2>::new((e[0] - p[0]) / len, (e[1] - p[1]) / len);
        let nrm = SVector::<f64, 2>::new(-u[1], u[0]);
        for (k, along, across) in [(0, 1e6, 1e4), (3, 300.0, 30.0)] {
            let b: SMatrix<f64, 2, 2> = q.fixed_view::<2, 2>(k, k).into_owned();
            assert!(((u.transpose() * b * u)[0] - along).abs() < 1e-6 * along, "mode {n}: along weight");
            assert!(((nrm.transpose() * b * nrm)[0] - across).abs() < 1e-6 * along, "mode {n}: across weight");
            assert!((u.transpose() * b * nrm)[0].abs() < 1e-6 * along, "mode {n}: cross term");
            assert_eq!(b, b.transpose(), "mode {n}: symmetric");
        }
        // The world axes: B–D about horizontal puts the along weight on x, A–C on y.
        let (wx, wy) = (q[(0, 0)], q[(1, 1)]);
        if n == 6 {
            assert!(wx > 0.9e6 && wy < 0.2e6, "mode 6: {wx}, {wy}")
        } else {
            assert!(wy > 0.9e6 && wx < 0.2e6, "mode 7: {wx}, {wy}")
        }
        assert_eq!((q[(2, 2)], q[(5, 5)]), (1.0, 5.0), "mode {n}: rotation entries as given");
        let iso = LqrWeights { q_diag: [10.0, 10.0, 1.0, 300.0, 300.0, 5.0], ..w.clone() };
        let diag = StateMatrix::from_diagonal(&SVector::<f64, 6>::from(iso.q_diag));
        assert_eq!(lqr::state_weight(&robot, mode, &q0, &iso), diag, "mode {n}: isotropic weights unchanged");
    }
    for n in 1..=5u8 {
        let mode = Mode::new(n).unwrap();
        let (_, q0) = operating_point(&robot, mode);
        let diag = StateMatrix::from_diagonal(&SVector::<f64, 6>::from(w.q_diag));
        assert_eq!(lqr::state_weight(&robot, mode, &q0, &w), diag, "mode {n}");
    }
}
