//! Input mixing (§5.5) and the whole controller (§5) in closed loop with the simulated
//! plant: the weighted sum and its clamps, rejected weights, the comparison mode without
//! LQR (§6.3), path following, gain caching across plans, and damping after a failure.

use rcdpr_controller::controller::{CONFIRM_WEIGHT, RELEASE_WEIGHT};
use rcdpr_controller::mixing::{JointLimits, MixError, mix, normalise_weights};
use rcdpr_controller::{Controller, ControllerConfig, ControllerError, Path, Reference, initial_configuration};
use rcdpr_plant::{Cable, CableFailure, Joints, Mode, N_MODES, Plant, PlantParams, PlantState, Robot};

fn joints(v: f64) -> Joints {
    Joints { ls: [v, v + 0.01, v + 0.02, v + 0.03], lc: [v + 0.1, v + 0.11, v + 0.12, v + 0.13] }
}

fn wide_limits() -> JointLimits {
    JointLimits { slider_min_m: -10.0, slider_max_m: 10.0, winch_min_m: -10.0, winch_max_m: 10.0 }
}

fn one_hot(n: usize) -> [f64; N_MODES] {
    core::array::from_fn(|i| if i == n { 1.0 } else { 0.0 })
}

#[test]
fn mix_is_the_normalised_weighted_sum() {
    let cmds: [Option<Joints>; N_MODES] = core::array::from_fn(|n| Some(joints(0.1 * n as f64)));
    let w = [0.5, 0.2, 0.1, 0.05, 0.05, 0.06, 0.04];
    let q = mix(&cmds, &w, &wide_limits()).expect("mix");
    // Σ w_n q_n with joints(v) affine in v: q = joints(Σ w_n 0.1 n).
    let v: f64 = w.iter().enumerate().map(|(n, wn)| wn * 0.1 * n as f64).sum();
    let want = joints(v);
    for (a, b) in q.to_array().iter().zip(want.to_array()) {
        assert!((a - b).abs() < 1e-15, "{a} vs {b}");
    }
    // Unnormalised weights (×3) give the same command.
    let q3 = mix(&cmds, &w.map(|x| 3.0 * x), &wide_limits()).expect("mix");
    for (a, b) in q3.to_array().iter().zip(q.to_array()) {
        assert!((a - b).abs() < 1e-15);
    }
    // One-hot weights select that mode exactly.
    assert_eq!(mix(&cmds, &one_hot(4), &wide_limits()), Ok(cmds[4].expect("cmd")));
}

#[test]
fn weights_are_normalised_and_bad_ones_rejected() {
    let w = normalise_weights(&[2.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]).expect("weights");
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    assert_eq!(w[0], 0.5);
    let mut bad = one_hot(0);
    bad[3] = f64::NAN;
    assert!(matches!(normalise_weights(&bad), Err(MixError::NonFiniteWeight { index: 3, .. })));
    bad[3] = f64::INFINITY;
    assert!(matches!(normalise_weights(&bad), Err(MixError::NonFiniteWeight { index: 3, .. })));
    bad[3] = -0.1;
    assert_eq!(normalise_weights(&bad), Err(MixError::NegativeWeight { index: 3, value: -0.1 }));
    assert_eq!(normalise_weights(&[0.0; N_MODES]), Err(MixError::ZeroSum));
    // A mode without a command may be skipped only if it carries no weight.
    let mut cmds: [Option<Joints>; N_MODES] = [Some(joints(0.2)); N_MODES];
    cmds[5] = None;
    assert!(mix(&cmds, &one_hot(0), &wide_limits()).is_ok());
    let mut w = one_hot(0);
    w[5] = 0.1;
    assert!(matches!(mix(&cmds, &w, &wide_limits()), Err(MixError::MissingCommand { index: 5, .. })));
    cmds[5] = Some(Joints { ls: [f64::NAN; 4], lc: [0.3; 4] });
    assert!(matches!(mix(&cmds, &w, &wide_limits()), Err(MixError::MissingCommand { index: 5, .. })));
}

#[test]
fn mix_clamps_to_the_joint_limits() {
    let cfg = ControllerConfig::default();
    let robot = Robot::default();
    let limits = JointLimits::new(&cfg.limits, &robot.geometry);
    assert_eq!((limits.slider_min_m, limits.slider_max_m), (0.0, robot.geometry.rail_span_m));
    assert_eq!((limits.winch_min_m, limits.winch_max_m), (cfg.limits.winch_min_m, cfg.limits.winch_max_m));
    let q = Joints { ls: [-0.1, 0.3, 0.7, 0.56], lc: [0.01, 0.4, 2.0, 1.5] };
    let c = mix(&[Some(q); N_MODES], &one_hot(0), &limits).expect("mix");
    assert_eq!(c, Joints { ls: [0.0, 0.3, 0.56, 0.56], lc: [0.05, 0.4, 1.5, 1.5] });
}

#[test]
fn config_defaults_validate_and_bad_values_are_named() {
    let mut errs = Vec::new();
    ControllerConfig::default().validate("controller", &mut errs);
    assert!(errs.is_empty(), "{errs:?}");
    let mut cfg = ControllerConfig::default();
    cfg.weights.two_cables.r = 0.0;
    cfg.weights.four_cables.q_diag[3] = -1.0;
    cfg.limits.winch_max_m = 0.01;
    cfg.ff_period_s = 0.01;
    cfg.validate("controller", &mut errs);
    let keys: Vec<_> = errs.iter().map(|e| e.key.as_str()).collect();
    for k in [
        "controller.weights.two_cables.r",
        "controller.weights.four_cables.q_diag[3]",
        "controller.limits.winch_max_m",
        "controller.ff_period_s",
    ] {
        assert!(keys.contains(&k), "{k} not reported in {keys:?}");
    }
    let parsed: ControllerConfig =
        serde_json::from_str(r#"{"lqr": false, "weights": {"two_cables": {"r": 5.0}}}"#).expect("partial config");
    assert!(!parsed.lqr);
    assert_eq!(parsed.weights.two_cables.r, 5.0);
    assert_eq!(parsed.weights.two_cables.q_diag, ControllerConfig::default().weights.two_cables.q_diag);
    // A partial table keeps its own motion model's defaults (the integral action here).
    let parsed: ControllerConfig =
        serde_json::from_str(r#"{"weights": {"four_cables": {"r": 5.0}}}"#).expect("partial weights");
    let d = ControllerConfig::default().weights;
    assert_eq!(parsed.weights.four_cables.r, 5.0);
    assert_eq!(parsed.weights.four_cables.q_integral, d.four_cables.q_integral);
    assert!(d.four_cables.q_integral > 0.0);
    assert_eq!(parsed.weights.two_cables, d.two_cables);
    assert!(serde_json::from_str::<ControllerConfig>(r#"{"weights": {"four_cables": {"rr": 1}}}"#).is_err());
    // The confirmed weights: a partial table keeps the confirmed defaults, which differ
    // from the weights; bad values are named under their own key; they round-trip.
    let parsed: ControllerConfig =
        serde_json::from_str(r#"{"confirmed_weights": {"three_cables": {"q_integral": 7.0}}}"#).expect("partial");
    let c = ControllerConfig::default().confirmed_weights.0;
    assert_eq!(parsed.confirmed_weights.0.three_cables.q_integral, 7.0);
    assert_eq!(parsed.confirmed_weights.0.three_cables.r, c.three_cables.r);
    assert_ne!(c.three_cables, d.three_cables);
    assert_eq!(parsed.confirmed_weights.0.four_cables, c.four_cables);
    let back: ControllerConfig = serde_json::from_str(&serde_json::to_string(&parsed).unwrap()).unwrap();
    assert_eq!(back, parsed);
    let mut bad = ControllerConfig::default();
    bad.confirmed_weights.0.four_cables.r = -1.0;
    let mut errs = Vec::new();
    bad.validate("controller", &mut errs);
    assert_eq!(errs.len(), 1);
    assert_eq!(errs[0].key, "controller.confirmed_weights.four_cables.r");
    assert!(serde_json::from_str::<ControllerConfig>(r#"{"lqr_gain": 1}"#).is_err(), "unknown key accepted");
}

/// A straight 4 cm path through the centre and the controller at rest at its start.
fn setup(lqr: bool) -> (Controller, Plant, [f64; 3]) {
    setup_with(ControllerConfig { lqr, ..ControllerConfig::default() })
}

fn setup_with(cfg: ControllerConfig) -> (Controller, Plant, [f64; 3]) {
    let robot = Robot::default();
    let path = Path::from_polyline(&[[0.43, 0.43], [0.47, 0.43]], 0.01).expect("path");
    let (pose, q) = initial_configuration(&robot, &cfg.feedforward, path.start()).expect("initial configuration");
    let ctl = Controller::new(robot.clone(), cfg, path, 0.005, &pose, &q).expect("controller");
    let params = PlantParams { noise_scale: 0.0, ..Default::default() };
    let plant = Plant::new(robot, params, PlantState::at_rest(pose, q), 0);
    (ctl, plant, pose)
}

#[test]
fn new_rejects_bad_inputs() {
    let robot = Robot::default();
    let path = Path::from_polyline(&[[0.43, 0.43], [0.47, 0.43]], 0.01).expect("path");
    let q = Joints { ls: [0.28; 4], lc: [0.34; 4] };
    let pose = [0.43, 0.43, 0.7];
    let bad = ControllerConfig { lqr_period_s: -1.0, ..ControllerConfig::default() };
    let e = Controller::new(robot.clone(), bad, path.clone(), 0.005, &pose, &q).expect_err("bad config");
    assert!(matches!(&e, ControllerError::Config(errs) if errs[0].key == "controller.lqr_period_s"), "{e}");
    let e = Controller::new(robot.clone(), ControllerConfig::default(), path.clone(), 0.0, &pose, &q).expect_err("v");
    assert_eq!(e, ControllerError::ReferenceSpeed(0.0));
    let nan_pose = [f64::NAN, 0.43, 0.0];
    let e = Controller::new(robot, ControllerConfig::default(), path, 0.005, &nan_pose, &q).expect_err("nan");
    assert_eq!(e, ControllerError::InitialState);
}

#[test]
fn at_the_operating_point_the_command_is_the_feedforward() {
    let (ctl, _, _) = setup(true);
    assert_eq!(ctl.ff_period(), 0.5);
    assert_eq!(ctl.lqr_period(), 0.02);
    for mode in Mode::ALL {
        // A fresh controller per mode: each command also integrates every other mode's
        // position error (x0_1 − x0_n), which would offset the next mode's command.
        let (mut ctl, _, _) = setup(true);
        let t = ctl.targets()[mode.index()];
        assert!(t.valid, "mode {} target invalid", mode.number());
        assert!(ctl.lqr_bank().lqr(mode).design().is_some(), "mode {} has no gain", mode.number());
        // x̂ = x0_n, all weight on mode n: q = clamp(q0_n).
        let q = ctl.command(0.0, &t.x0, &one_hot(mode.index()));
        assert_eq!(q, ctl.limits().clamp(&t.q0), "mode {}", mode.number());
    }
    // Off the operating point the LQR corrects: q = q0 − K (x̂ − x0) (the integral starts
    // at zero and enters from the next tick).
    let (mut ctl, _, _) = setup(true);
    let t1 = ctl.targets()[0];
    let mut x = t1.x0;
    x[3] += 0.01;
    let q = ctl.command(0.02, &x, &one_hot(0));
    let k = ctl.lqr_bank().lqr(Mode::new(1).expect("mode")).gain();
    for j in 0..8 {
        let want = t1.q0.to_array()[j] - k[(j, 3)] * 0.01;
        assert!((q.to_array()[j] - want).abs() < 1e-15);
    }
    assert!(ctl.last_command().feedback);
    // Bad weights: the last valid ones are used and the error recorded.
    let before = ctl.last_command().weights;
    // The command itself is the previous one; what is checked is the report.
    ctl.command(0.04, &x, &[f64::NAN; N_MODES]);
    assert!(matches!(ctl.last_command().mix_error, Some(MixError::NonFiniteWeight { index: 0, .. })));
    assert_eq!(ctl.last_command().weights, before);
    // A non-finite estimate: feedforward only for that tick, and no plan.
    let q = ctl.command(0.06, &[f64::NAN; 6], &one_hot(0));
    assert!(!ctl.last_command().feedback);
    assert_eq!(q, ctl.limits().clamp(&t1.q0));
    assert!(ctl.plan(0.5, &[f64::NAN; 6]).estimate_rejected);
}

/// Between two plans each mode's LQR acts about a ramp from its previous operating point
/// to the new one ([`Reference::Ramp`]): at the plan the previous point with the ramp's
/// velocity, one feedforward period later the new point at rest. `Hold` is eq. 27's
/// latest point throughout.
#[test]
fn the_reference_ramps_between_feedforward_targets() {
    let (mut ctl, mut plant, _) = setup(true);
    let before = ctl.targets().map(|t| (t.x0, t.q0));
    // Advance the plant and plan again at 0.5 s, so the targets move along the path.
    let mut t = 0.0;
    while t < 0.5 - 1e-9 {
        let x = plant.state().x;
        let q = ctl.command(t, &x, &one_hot(0));
        for _ in 0..20 {
            plant.step(t, 1e-3, &q);
            t += 1e-3;
        }
    }
    ctl.plan(0.5, &plant.state().x);
    let after = ctl.targets().map(|t| (t.x0, t.q0));
    let n = 0;
    let moved = after[n].0[0] - before[n].0[0];
    assert!(moved.abs() > 1e-3, "the mode-1 target did not move: {moved}");
    let at = |s: f64| ctl.references(0.5 + s * 0.5)[n];
    let (x_start, q_start) = at(0.0);
    let (x_mid, q_mid) = at(0.5);
    let (x_end, q_end) = at(1.0);
    for i in 0..3 {
        assert!((x_start[i] - before[n].0[i]).abs() < 1e-15);
        assert!((x_mid[i] - 0.5 * (before[n].0[i] + after[n].0[i])).abs() < 1e-15);
        assert_eq!(x_end[i], after[n].0[i]);
        let v = (after[n].0[i] - before[n].0[i]) / 0.5;
        assert!((x_start[i + 3] - v).abs() < 1e-12 && (x_mid[i + 3] - v).abs() < 1e-12);
        assert_eq!(x_end[i + 3], 0.0);
    }
    assert_eq!(q_start, before[n].1);
    assert_eq!(q_end, after[n].1);
    let (qb, qa, qm) = (before[n].1.to_array(), after[n].1.to_array(), q_mid.to_array());
    assert!((0..8).all(|j| (qm[j] - 0.5 * (qb[j] + qa[j])).abs() < 1e-15));
    // Hold: the latest operating point at rest, whenever.
    let (hold, _, _) = setup_with(ControllerConfig { reference: Reference::Hold, ..ControllerConfig::default() });
    let r = hold.references(0.25)[n];
    assert_eq!(r.0, hold.targets()[n].x0);
    assert_eq!(r.1, hold.targets()[n].q0);
}

#[test]
fn without_lqr_the_command_is_feedforward_alone_at_the_lqr_rate() {
    let (mut ctl, _, _) = setup(false);
    assert_eq!(ctl.ff_period(), ctl.lqr_period());
    assert!(Mode::ALL.iter().all(|m| ctl.lqr_bank().lqr(*m).designs() == 0), "no LQR designed");
    let t = *ctl.targets();
    let mut x = t[0].x0;
    x[3] += 0.05;
    x[0] += 0.01;
    let w = [0.7, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0];
    let q = ctl.command(0.0, &x, &w);
    let want = mix(&t.map(|t| Some(t.q0)), &w, ctl.limits()).expect("mix");
    assert_eq!(q, want);
    assert!(!ctl.last_command().feedback);
}

/// Closed loop with the true state as estimate and mode 1 certain: the robot follows the
/// path to its end, and each plan recomputes a gain at most once per mode.
#[test]
fn closed_loop_follows_the_path_and_recomputes_gains_only_when_planning() {
    let (mut ctl, mut plant, _) = setup(true);
    let (dt, mut t) = (1e-3, 0.0);
    let mut cmd = ctl.command(0.0, &plant.state().x, &one_hot(0));
    let mut plans = 0;
    let mut worst_cross_track: f64 = 0.0;
    let mode1 = Mode::new(1).expect("mode");
    for i in 1..=12_000 {
        plant.step(t, dt, &cmd);
        t = i as f64 * dt;
        let x = plant.state().x;
        if i % 500 == 0 {
            let before = ctl.lqr_bank().lqr(mode1).designs();
            let report = ctl.plan(t, &x).clone();
            plans += 1;
            let after = ctl.lqr_bank().lqr(mode1).designs();
            assert_eq!(after - before, report.recomputed[0] as u64);
            assert!(report.errors.iter().all(|e| e.is_none()), "{:?}", report.errors);
        } else if i % 20 != 0 {
            // Between LQR ticks nothing is designed.
            continue;
        }
        if i % 20 == 0 {
            let designs = ctl.lqr_bank().lqr(mode1).designs();
            cmd = ctl.command(t, &x, &one_hot(0));
            assert_eq!(ctl.lqr_bank().lqr(mode1).designs(), designs, "command must not redesign");
        }
        worst_cross_track = worst_cross_track.max((x[1] - 0.43).abs());
    }
    let x = plant.state().x;
    println!(
        "after {t} s: p = ({:.4}, {:.4}), completed {}, worst |y − 0.43| {worst_cross_track:.2e} m, {} designs in {plans} plans",
        x[0],
        x[1],
        ctl.is_completed(),
        ctl.lqr_bank().lqr(mode1).designs()
    );
    assert!(ctl.is_completed(), "path not completed");
    assert!((x[0] - 0.47).abs() < 2e-3 && (x[1] - 0.43).abs() < 2e-3, "end at {x:?}");
    assert!(worst_cross_track < 2e-3, "cross-track error {worst_cross_track}");
    assert!(ctl.lqr_bank().lqr(mode1).designs() <= plans + 1);
}

/// §6.3: cable A fails at 1 s; an ideal detector moves the weights to mode 2 at 1.2 s. The
/// LQR-stabilised loop rings down faster than the feedforward alone at 50 Hz.
#[test]
fn after_a_failure_the_lqr_damps_what_feedforward_alone_does_not() {
    let run = |lqr: bool| -> f64 {
        let (mut ctl, plant, pose) = setup(lqr);
        let mut params = plant.params().clone();
        params.failures = vec![CableFailure { cable: Cable::A, at_s: 1.0, ramp_s: 0.1 }];
        let q = plant.state().joints;
        let mut plant = Plant::new(Robot::default(), params, PlantState::at_rest(pose, q), 0);
        let (dt, mut t) = (1e-3, 0.0);
        let mut cmd = q;
        let plan_every = (ctl.ff_period() / dt).round() as usize;
        let mut sq = 0.0;
        for i in 1..=6_000 {
            plant.step(t, dt, &cmd);
            t = i as f64 * dt;
            let x = plant.state().x;
            if i % plan_every == 0 {
                ctl.plan(t, &x);
            }
            if i % 20 == 0 {
                let w = if t < 1.2 { one_hot(0) } else { one_hot(1) };
                cmd = ctl.command(t, &x, &w);
            }
            if t > 2.0 {
                sq += (x[3] * x[3] + x[4] * x[4]) * dt;
            }
        }
        (sq / 4.0_f64).sqrt()
    };
    let (with, without) = (run(true), run(false));
    println!("RMS speed over [2, 6] s after the failure: LQR {with:.2e} m/s, feedforward alone {without:.2e} m/s");
    assert!(with < 0.5 * without, "LQR {with} vs feedforward alone {without}");
}

/// A two-cable mode's pair tension stays at `two_cable_tension_n` until the controller has
/// seen that mode hold weight ≥ 0.99 for `two_cable_confirm_s`, then rises by
/// `two_cable_tension_rate_n_per_s` per second of planning up to
/// `two_cable_confirmed_tension_n`, and drops back at once when the weight goes.
#[test]
fn a_confirmed_two_cable_mode_plans_a_taut_pair() {
    // A slow rise (1 N/s; the default rises within one tick), so the steps show.
    let mut cfg = ControllerConfig::default();
    cfg.feedforward.two_cable_tension_rate_n_per_s = 1.0;
    let ff = cfg.feedforward.clone();
    let (mut ctl, plant, _) = setup_with(cfg);
    let (base, top, rate) =
        (ff.two_cable_tension_n, ff.two_cable_confirmed_tension_n, ff.two_cable_tension_rate_n_per_s);
    assert!(top > base + 1.0 && ff.two_cable_confirm_s == 1.0);
    let (m6, m7) = (Mode::new(6).expect("mode"), Mode::new(7).expect("mode"));
    let x = plant.state().x;
    let mut seen = Vec::new();
    for k in 0..250 {
        let t = 0.02 * k as f64;
        if k > 0 && k % 25 == 0 {
            ctl.plan(t, &x);
            seen.push((t, ctl.feedforward().pair_tension(m6)));
            assert_eq!(ctl.feedforward().pair_tension(m7), base, "mode 7 never held the weight");
        }
        ctl.command(t, &x, &one_hot(m6.index()));
    }
    for &(t, tau) in &seen {
        // Held since t = 0; confirmed from the plan at 1 s on, each plan adds rate × 0.5 s.
        let want = if t < 1.0 - 1e-9 { base } else { (base + rate * (t - 0.5)).min(top) };
        assert!((tau - want).abs() < 1e-12, "t = {t}: pair tension {tau}, want {want}");
    }
    assert_eq!(seen.last().expect("plans").1, top);
    // The target's tensions follow (the plant model's, from eq. 22's set-points).
    let tension = ctl.targets()[m6.index()].tension;
    assert!(tension[1] > top * 0.9 && tension[3] > top * 0.9, "{tension:?}");
    // Confirmed (mode 6's LQR then applies the gain of the confirmed weights, tested in
    // tests/lqr.rs). A dip of the weight above RELEASE_WEIGHT keeps it confirmed.
    const { assert!(RELEASE_WEIGHT < 0.95 && CONFIRM_WEIGHT > 0.95) };
    assert_eq!(ctl.confirmed_modes(), one_hot(m6.index()).map(|w| w == 1.0));
    let mut dip = [0.05 / 6.0; N_MODES];
    dip[m6.index()] = 0.95;
    ctl.command(5.0, &x, &dip);
    assert!(ctl.confirmed_modes()[m6.index()], "a dip to 0.95 released the mode");
    ctl.plan(5.5, &x);
    assert_eq!(ctl.feedforward().pair_tension(m6), top);
    // Below RELEASE_WEIGHT: released at once, and back to the base tension at the next plan.
    let mut gone = [0.6 / 6.0; N_MODES];
    gone[m6.index()] = 0.4;
    ctl.command(5.52, &x, &gone);
    assert_eq!(ctl.confirmed_modes(), [false; N_MODES]);
    ctl.plan(6.0, &x);
    assert_eq!(ctl.feedforward().pair_tension(m6), base);
}

/// A mode is confirmed only once the robot is within `confirm_radius_m` of the path: held
/// weight alone is not enough while the robot is still returning from further away.
#[test]
fn a_mode_is_confirmed_only_near_the_path() {
    let m6 = Mode::new(6).expect("mode");
    let confirmed_after_2_s = |radius: f64| {
        let mut cfg = ControllerConfig::default();
        cfg.feedforward.confirm_radius_m = radius;
        let (mut ctl, plant, _) = setup_with(cfg);
        // 3 cm off the path (beyond the far threshold, within the default radius).
        let mut x = plant.state().x;
        x[1] += 0.03;
        for k in 1..=100 {
            let t = 0.02 * k as f64;
            if k % 25 == 0 {
                ctl.plan(t, &x);
            }
            ctl.command(t, &x, &one_hot(m6.index()));
        }
        let g = ctl.guidance().expect("guidance");
        assert!(g.far, "3 cm off counts as far");
        let d = g.e[0].hypot(g.e[1]);
        assert!((0.025..0.035).contains(&d), "distance {d}");
        ctl.confirmed_modes()[m6.index()]
    };
    assert_eq!(ControllerConfig::default().feedforward.confirm_radius_m, 0.05);
    assert!(confirmed_after_2_s(0.05), "within 5 cm: confirmed");
    assert!(!confirmed_after_2_s(0.02), "3 cm off with a 2 cm radius: not confirmed");
}

/// Fast replanning: with a radius set, a two-cable mode dominant and the robot further than
/// the radius from where the guidance leads it, every command plans first (over one LQR
/// period); otherwise plans come only when the caller plans.
#[test]
fn fast_replanning_plans_at_each_lqr_tick_only_when_two_cables_are_far() {
    let m6 = Mode::new(6).expect("mode");
    let last_plan_after = |radius: f64, off_m: f64, mode: usize| {
        let mut cfg = ControllerConfig::default();
        cfg.feedforward.fast_replan_radius_m = radius;
        let (mut ctl, plant, _) = setup_with(cfg);
        let mut x = plant.state().x;
        x[1] += off_m;
        // Weights first, so the plan sees which motion model dominates.
        ctl.command(0.48, &x, &one_hot(mode));
        ctl.plan(0.5, &x);
        ctl.command(0.5, &x, &one_hot(mode));
        ctl.command(0.52, &x, &one_hot(mode));
        ctl.command(0.54, &x, &one_hot(mode));
        ctl.last_plan().t
    };
    assert_eq!(ControllerConfig::default().feedforward.fast_replan_radius_m, 0.0, "off by default");
    assert_eq!(last_plan_after(0.01, 0.03, m6.index()), 0.54, "two cables, 3 cm off, 1 cm radius");
    assert_eq!(last_plan_after(0.0, 0.03, m6.index()), 0.5, "radius 0: the caller's plans only");
    assert_eq!(last_plan_after(0.05, 0.03, m6.index()), 0.5, "within the radius");
    assert_eq!(last_plan_after(0.01, 0.03, 0), 0.5, "four cables");
}

/// The next plan's slider steps start from the feedforward part of the command: with two
/// cables the LQR corrects the sliders too, and that correction must not become the next
/// plan's origin (it ran the sliders to the rail ends during a recovery).
#[test]
fn the_slider_origin_is_the_feedforward_part_of_the_command() {
    let (mut ctl, plant, _) = setup(true);
    let m6 = Mode::new(6).expect("mode");
    let mut x = plant.state().x;
    ctl.plan(0.5, &x);
    // 1 cm off in y and moving: mode 6's LQR moves its sliders.
    x[1] += 0.01;
    x[4] += 0.02;
    let q = ctl.command(0.52, &x, &one_hot(m6.index()));
    let ff = ctl.targets()[m6.index()].q0.ls;
    let ff = ctl.limits().clamp(&Joints { ls: ff, lc: q.lc }).ls;
    assert_eq!(ctl.feedforward_sliders(), &ff);
    let moved = (0..4).map(|i| (q.ls[i] - ff[i]).abs()).fold(0.0, f64::max);
    assert!(moved > 1e-4, "the LQR corrected the sliders by {moved} m only");
}

/// A confirmed pair so taut that eq. (22) would pay its winches out to a few centimetres
/// (4.5 N of k0 = 5 N: `l_c = l_p (1 − τ/k0)` ≈ 0.1 `l_p`) is planned at a lower tension,
/// so no payout falls below `two_cable_min_payout_m`; without that floor it would.
#[test]
fn a_taut_pair_keeps_its_winches_off_their_limit() {
    let m6 = Mode::new(6).expect("mode");
    let payouts = |floor: f64| {
        let mut cfg = ControllerConfig::default();
        cfg.feedforward.two_cable_confirmed_tension_n = 4.5;
        cfg.feedforward.two_cable_tension_rate_n_per_s = 100.0;
        cfg.feedforward.two_cable_min_payout_m = floor;
        let (mut ctl, plant, _) = setup_with(cfg);
        let x = plant.state().x;
        for k in 0..=150 {
            let t = 0.02 * k as f64;
            if k > 0 && k % 25 == 0 {
                ctl.plan(t, &x);
            }
            ctl.command(t, &x, &one_hot(m6.index()));
        }
        assert_eq!(ctl.feedforward().pair_tension(m6), 4.5, "confirmed and risen");
        let q0 = ctl.targets()[m6.index()].q0;
        [q0.lc[1], q0.lc[3]]
    };
    let floored = payouts(0.06);
    assert!(floored.iter().all(|&l| l >= 0.06 - 1e-9), "payouts {floored:?}");
    assert!(floored.iter().any(|&l| l < 0.061), "the floor binds: {floored:?}");
    let free = payouts(0.001);
    assert!(free.iter().all(|&l| l < 0.05), "without the floor: {free:?}");
}
