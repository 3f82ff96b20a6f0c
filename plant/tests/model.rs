//! Properties of the robot model: the wrench matrix against the cable potential, exact
//! derivatives against central differences, and the plant's physical promises (rest,
//! slack, failure ramp, slider limits, energy, determinism, integrator order).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rcdpr_plant::*;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random pose in the central workspace and random slider positions.
fn random_config(r: &mut ChaCha8Rng) -> ([f64; 3], [f64; 4]) {
    let pose = [r.random_range(0.3..0.56), r.random_range(0.3..0.56), r.random_range(-0.8..0.8)];
    let ls = core::array::from_fn(|_| r.random_range(0.05..0.51));
    (pose, ls)
}

fn rel_err(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(a.abs()).max(1e-3)
}

#[test]
fn wrench_columns_are_the_negative_gradient_of_the_cable_potential() {
    let robot = Robot::default();
    let mut r = rng(1);
    for _ in 0..200 {
        let (pose, ls) = random_config(&mut r);
        let jw = wrench_matrix(&robot.geometry, &pose, &ls);
        let lp0 = cable_geometry(&robot.geometry, &pose, &ls).lp;
        // Payouts that leave every cable taut, random tensions.
        let lc: [f64; 4] = core::array::from_fn(|i| lp0[i] * r.random_range(0.85..0.97));
        let q = Joints { ls, lc };
        let h = 1e-6;
        for i in 0..4 {
            // Per cable: column i = -∇ lp_i (the potential per unit tension).
            for d in 0..3 {
                let (mut pp, mut pm) = (pose, pose);
                pp[d] += h;
                pm[d] -= h;
                let lpp = cable_geometry(&robot.geometry, &pp, &ls).lp[i];
                let lpm = cable_geometry(&robot.geometry, &pm, &ls).lp[i];
                let g = -(lpp - lpm) / (2.0 * h);
                assert!(rel_err(jw[(d, i)], g) <= 1e-6, "cable {i} row {d}: {} vs {g}", jw[(d, i)]);
            }
        }
        // Whole wrench: Jw τ = -∇U with U the cable potential at fixed stiffness.
        let k = stiffness(robot.body.k0_n, &lc, &[1.0; 4]);
        let tau = tensions(&lp0, &lc, &k);
        let w = jw * nalgebra::Vector4::from(tau);
        for d in 0..3 {
            let (mut pp, mut pm) = (pose, pose);
            pp[d] += h;
            pm[d] -= h;
            let g = -(cable_energy(&robot, &pp, &q, &[1.0; 4]) - cable_energy(&robot, &pm, &q, &[1.0; 4])) / (2.0 * h);
            assert!(rel_err(w[d], g) <= 1e-6, "wrench row {d}: {} vs {g}", w[d]);
        }
    }
}

#[test]
fn dual_number_jacobians_match_central_differences() {
    let robot = Robot::default();
    let mut r = rng(2);
    for case in 0..100 {
        let (pose, ls) = random_config(&mut r);
        let lp = cable_geometry(&robot.geometry, &pose, &ls).lp;
        let lc: [f64; 4] = core::array::from_fn(|i| lp[i] * r.random_range(0.85..0.97));
        let x = [
            pose[0],
            pose[1],
            pose[2],
            r.random_range(-0.05..0.05),
            r.random_range(-0.05..0.05),
            r.random_range(-0.3..0.3),
        ];
        let q = Joints { ls, lc };
        let scale = Mode::from_index(case % 7).unwrap().healthy().mask();
        let fx = jacobian_x(&robot, &x, &q, &scale);
        let fq = jacobian_q(&robot, &x, &q, &scale);
        let h = 1e-6;
        for j in 0..6 {
            let (mut xp, mut xm) = (x, x);
            xp[j] += h;
            xm[j] -= h;
            let (a, b) = (f(&robot, &xp, &q, &scale), f(&robot, &xm, &q, &scale));
            for i in 0..6 {
                let g = (a[i] - b[i]) / (2.0 * h);
                assert!(rel_err(fx[i][j], g) <= 1e-6, "∂f{i}/∂x{j}: {} vs {g}", fx[i][j]);
            }
        }
        for j in 0..8 {
            let (mut qp, mut qm) = (q.to_array(), q.to_array());
            qp[j] += h;
            qm[j] -= h;
            let a = f(&robot, &x, &Joints::from_array(&qp), &scale);
            let b = f(&robot, &x, &Joints::from_array(&qm), &scale);
            for i in 0..6 {
                let g = (a[i] - b[i]) / (2.0 * h);
                assert!(rel_err(fq[i][j], g) <= 1e-6, "∂f{i}/∂q{j}: {} vs {g}", fq[i][j]);
            }
        }
    }
}

/// A pose, sliders and payouts in exact equilibrium under the plant's own stiffness model:
/// the positive null vector of the full 3×4 `Jw`, scaled so the least tension is 0.5 N.
fn balanced_configuration() -> ([f64; 3], Joints, [f64; 4]) {
    let robot = Robot::default();
    let mut r = rng(3);
    loop {
        let (pose, ls) = random_config(&mut r);
        let jw = wrench_matrix(&robot.geometry, &pose, &ls);
        // Null vector of the 3×4 matrix: the cofactor expansion gives it in closed form.
        let n: [f64; 4] = core::array::from_fn(|i| {
            let cols: Vec<usize> = (0..4).filter(|&c| c != i).collect();
            let m = nalgebra::Matrix3::from_fn(|rr, cc| jw[(rr, cols[cc])]);
            if i % 2 == 0 { m.determinant() } else { -m.determinant() }
        });
        let sign = n[0].signum();
        if n.iter().all(|v| v * sign > 0.0) {
            let n = n.map(|v| v * sign);
            let min = n.iter().cloned().fold(f64::INFINITY, f64::min);
            let tau = n.map(|v| 0.5 * v / min);
            if tau.iter().any(|t| *t > 3.0) {
                continue;
            }
            let lp = cable_geometry(&robot.geometry, &pose, &ls).lp;
            let k0 = robot.body.k0_n;
            // τ = (k0/lc)(lp − lc)  ⇒  lc = k0 lp / (τ + k0).
            let lc = core::array::from_fn(|i| k0 * lp[i] / (tau[i] + k0));
            return (pose, Joints { ls, lc }, tau);
        }
    }
}

fn quiet(failures: Vec<CableFailure>) -> PlantParams {
    PlantParams { noise_scale: 0.0, failures, ..Default::default() }
}

#[test]
fn balanced_pose_stays_at_rest_for_ten_seconds() {
    let (pose, joints, tau) = balanced_configuration();
    let mut plant = Plant::new(Robot::default(), quiet(vec![]), PlantState::at_rest(pose, joints), 0);
    let t0 = plant.truth(0.0);
    for (a, b) in t0.tension.iter().zip(tau) {
        assert!((a - b).abs() < 1e-9, "tension {a} vs {b}");
    }
    let dt = 1e-3;
    let mut max_drift: f64 = 0.0;
    for k in 0..10_000 {
        let (_, truth) = plant.step(k as f64 * dt, dt, &joints);
        let x = truth.state.x;
        max_drift = max_drift.max(((x[0] - pose[0]).powi(2) + (x[1] - pose[1]).powi(2)).sqrt());
    }
    assert!(max_drift <= 1e-6, "drift {max_drift} m over 10 s");
}

#[test]
fn slack_cable_has_exactly_zero_tension() {
    let (pose, mut joints, _) = balanced_configuration();
    let lp = cable_geometry(&Robot::default().geometry, &pose, &joints.ls).lp;
    joints.lc[2] = lp[2] + 0.01;
    let plant = Plant::new(Robot::default(), quiet(vec![]), PlantState::at_rest(pose, joints), 0);
    let truth = plant.truth(0.0);
    assert_eq!(truth.tension[2], 0.0);
    assert!(truth.tension[0] > 0.0);
}

#[test]
fn failing_cable_stiffness_reaches_zero_after_exactly_the_ramp() {
    let (pose, joints, _) = balanced_configuration();
    let fail = CableFailure { cable: Cable::B, at_s: 0.5, ramp_s: 0.1 };
    let mut plant = Plant::new(Robot::default(), quiet(vec![fail]), PlantState::at_rest(pose, joints), 0);
    let dt = 1e-3;
    let k_healthy = plant.truth(0.0).stiffness[1];
    for k in 0..1000 {
        let t = k as f64 * dt;
        let (_, truth) = plant.step(t, dt, &joints);
        let t1 = truth.t;
        let kb = truth.stiffness[1];
        if t1 <= 0.5 {
            assert!(kb > 0.0);
        } else if t1 < 0.6 - 1e-9 {
            assert!(kb > 0.0 && kb < k_healthy * 1.5, "t={t1}: {kb}");
        } else {
            assert_eq!(kb, 0.0, "t={t1}");
            assert_eq!(truth.tension[1], 0.0);
        }
    }
    // Halfway through the ramp the factor is one half.
    assert!((CableFailure { cable: Cable::B, at_s: 0.5, ramp_s: 0.1 }.factor(0.55) - 0.5).abs() < 1e-12);
}

#[test]
fn slider_speed_never_exceeds_its_limit() {
    let (pose, joints, _) = balanced_configuration();
    let params = quiet(vec![]);
    let vmax = params.slider.max_speed_mps;
    let mut plant = Plant::new(Robot::default(), params, PlantState::at_rest(pose, joints), 0);
    let dt = 1e-3;
    let mut cmd = joints;
    let mut prev = joints.ls;
    let mut reached = false;
    for k in 0..4000 {
        // Large steps back and forth (and beyond the rail ends).
        let target = if (k / 1000) % 2 == 0 { 10.0 } else { -10.0 };
        cmd.ls = [target; 4];
        let (_, truth) = plant.step(k as f64 * dt, dt, &cmd);
        for i in 0..4 {
            let v = truth.state.slider_vel[i];
            assert!(v.abs() <= vmax + 1e-15, "velocity {v}");
            let dl = (truth.state.joints.ls[i] - prev[i]) / dt;
            assert!(dl.abs() <= vmax * (1.0 + 1e-9), "position rate {dl}");
            assert!((0.0..=0.56).contains(&truth.state.joints.ls[i]));
            reached |= (v.abs() - vmax).abs() < 1e-12;
        }
        prev = truth.state.joints.ls;
    }
    assert!(reached, "the limit was never reached: the test would prove nothing");
}

#[test]
fn mechanical_energy_decreases_monotonically_without_input_or_noise() {
    let (pose, joints, _) = balanced_configuration();
    let robot = Robot::default();
    let mut s = PlantState::at_rest(pose, joints);
    s.x[3] = 0.03;
    s.x[4] = -0.02;
    s.x[5] = 0.4;
    let mut plant = Plant::new(robot.clone(), quiet(vec![]), s, 0);
    let dt = 1e-3;
    let mut e_prev = mechanical_energy(&robot, &s.x, &joints, &[1.0; 4]);
    let e0 = e_prev;
    let e_rest = mechanical_energy(&robot, &[pose[0], pose[1], pose[2], 0.0, 0.0, 0.0], &joints, &[1.0; 4]);
    for k in 0..10_000 {
        let (_, truth) = plant.step(k as f64 * dt, dt, &joints);
        let e = mechanical_energy(&robot, &truth.state.x, &truth.state.joints, &[1.0; 4]);
        assert!(e <= e_prev + 1e-14 * e0, "step {k}: energy rose {e_prev} -> {e}");
        e_prev = e;
    }
    // The excess over the rest energy is what damping removes.
    assert!(e_prev - e_rest < 0.5 * (e0 - e_rest), "energy should dissipate: {e0} -> {e_prev} (rest {e_rest})");
}

fn noisy_run(seed: u64) -> Vec<[f64; 6]> {
    let (pose, joints, _) = balanced_configuration();
    let params = PlantParams { noise_scale: 1.0, ..Default::default() };
    let mut plant = Plant::new(Robot::default(), params, PlantState::at_rest(pose, joints), seed);
    (0..500)
        .map(|k| {
            let (m, t) = plant.step(k as f64 * 1e-3, 1e-3, &joints);
            [t.state.x[0], t.state.x[1], t.state.x[3], m.pose[0], m.pose[1], m.joints.lc[0]]
        })
        .collect()
}

#[test]
fn same_seed_same_trajectory_different_seed_different_noise() {
    let a = noisy_run(7);
    let b = noisy_run(7);
    let c = noisy_run(8);
    assert_eq!(a, b);
    assert!(a.iter().zip(&c).all(|(x, y)| x != y));
}

#[test]
fn rk4_converges_at_fourth_order_as_dt_halves() {
    let (pose, joints, _) = balanced_configuration();
    let robot = Robot::default();
    let mut s = PlantState::at_rest(pose, joints);
    s.x[3] = 0.05;
    s.x[5] = 0.5;
    let run = |dt: f64| {
        let mut plant = Plant::new(robot.clone(), quiet(vec![]), s, 0);
        let n = (1.0 / dt).round() as usize;
        for k in 0..n {
            plant.step(k as f64 * dt, dt, &joints);
        }
        plant.state().x
    };
    let reference = run(1e-3 / 32.0);
    let err = |dt: f64| {
        let x = run(dt);
        (0..6).map(|i| (x[i] - reference[i]).powi(2)).sum::<f64>().sqrt()
    };
    let (e1, e2, e3) = (err(4e-3), err(2e-3), err(1e-3));
    let (r1, r2) = (e1 / e2, e2 / e3);
    assert!(r1 > 12.0 && r1 < 20.0, "ratio {r1} ({e1} / {e2})");
    assert!(r2 > 12.0 && r2 < 20.0, "ratio {r2} ({e2} / {e3})");
}
