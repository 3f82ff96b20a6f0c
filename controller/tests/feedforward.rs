//! The feedforward bank (§5.2–5.3):
//!
//! - the initial configuration is an exact rest point of the plant at the path start;
//! - a perfect kinematic loop (x̂ = mode 1's own `x0`, no dynamics) moves the target along
//!   the path at `v_ref Δt` per tick, keeps every mode valid, and completes the path;
//! - every three-cable mode gives a valid target (QP feasible, FK converged, `x0` at the
//!   target) at central-workspace points;
//! - an infeasible target keeps the previous operating point, marked invalid, no panic;
//! - a bank whose mode has no rest configuration at the start is an error (issue 17: it
//!   used to start that mode from mode 1's joints without a word);
//! - the slider state moves at most `v_s,max Δt` per tick (eq. 20);
//! - the configuration validates and rejects unknown keys.

use rcdpr_controller::{
    CarrotAnchor, Controller, ControllerConfig, ControllerError, FeedforwardBank, FeedforwardConfig, FeedforwardError,
    ModeFeedforward, Path, initial_configuration, mode_initial_configuration,
};
use rcdpr_plant::{Mode, N_MODES, Robot, f};

const V_REF: f64 = 0.005;
const DT_FF: f64 = 0.5;

fn square_path() -> Path {
    Path::from_polyline(&[[0.33, 0.33], [0.53, 0.33], [0.53, 0.53], [0.33, 0.53]], 0.01).unwrap()
}

#[test]
fn initial_configuration_is_a_rest_point_at_the_start() {
    let robot = Robot::default();
    let cfg = FeedforwardConfig::default();
    for start in [[0.33, 0.33], [0.43, 0.43], [0.5, 0.36]] {
        let (pose, q) = initial_configuration(&robot, &cfg, start).unwrap();
        let d = (pose[0] - start[0]).hypot(pose[1] - start[1]);
        assert!(d < cfg.consistency_tol_m, "rest pose {d:e} m from the start");
        let x = [pose[0], pose[1], pose[2], 0.0, 0.0, 0.0];
        let ev = rcdpr_plant::eval(&robot, &x, &q, &[1.0; 4]);
        let m = robot.mass_diag();
        let w = (m[0] * ev.xdot[3]).hypot(m[1] * ev.xdot[4]).hypot(m[2] * ev.xdot[5]);
        assert!(w < 1e-9, "plant wrench {w:e} at the initial configuration");
        assert!(ev.tau.iter().all(|&t| t > 0.0), "all cables taut: {:?}", ev.tau);
        assert!(q.ls.iter().all(|&l| (0.0..=robot.geometry.rail_span_m).contains(&l)));
    }
}

/// Issue 17: near a corner no anchor line through the start reaches both rails of an
/// opposite pair, so the two-cable modes have no rest configuration there; the bank and the
/// controller say so instead of starting those modes from mode 1's joints.
#[test]
fn a_mode_without_an_initial_configuration_is_an_error() {
    let robot = Robot::default();
    let cfg = FeedforwardConfig::default();
    let path = Path::from_polyline(&[[0.05, 0.05], [0.2, 0.05]], 0.01).unwrap();
    let pose = [0.05, 0.05, 0.5];
    let q = rcdpr_plant::Joints { ls: [0.28; 4], lc: [0.3; 4] };
    let e = FeedforwardBank::new(robot.clone(), cfg, path.clone(), V_REF, pose, q).expect_err("no two-cable line");
    assert!((2..=7).contains(&e.mode), "{e}");
    // At this corner the three-cable modes may fail too; the two-cable ones certainly do.
    for n in [6, 7] {
        let mode = Mode::new(n).expect("mode");
        let r = mode_initial_configuration(&robot, &FeedforwardConfig::default(), mode, [0.05, 0.05], 0.5, &q.ls);
        assert_eq!(r.unwrap_err(), FeedforwardError::NoTwoCableLine, "mode {n}");
    }
    let c = Controller::new(robot, ControllerConfig::default(), path, V_REF, &pose, &q);
    assert!(matches!(c, Err(ControllerError::ModeInit(ref m)) if m == &e), "{:?}", c.err());
}

#[test]
fn perfect_kinematic_loop_moves_at_v_ref_and_completes_the_path() {
    let robot = Robot::default();
    let cfg = FeedforwardConfig::default();
    let path = square_path();
    let (pose, q) = initial_configuration(&robot, &cfg, path.start()).unwrap();
    let mut bank =
        FeedforwardBank::new(robot.clone(), cfg.clone(), path.clone(), V_REF, pose, q).expect("feedforward bank");
    assert!(bank.targets().iter().all(|t| t.valid), "all seven modes valid at the start");
    let mut x = bank.targets()[0].x0;
    let expected_ticks = (path.length() / (V_REF * DT_FF)).ceil() as usize;
    let mut ticks = 0;
    let mut worst_speed: f64 = 0.0;
    let mut worst_path: f64 = 0.0;
    let mut prev_ls = [[0.0; 4]; N_MODES];
    for (i, t) in bank.targets().iter().enumerate() {
        prev_ls[i] = bank.mode(t.mode).sliders().to_owned();
    }
    while !bank.is_completed() {
        ticks += 1;
        assert!(ticks <= expected_ticks + 5, "not completed after {ticks} ticks");
        let targets = *bank.tick(DT_FF * ticks as f64, DT_FF, &x);
        for t in &targets {
            assert!(t.valid, "mode {} invalid at tick {ticks}: {:?}", t.mode.number(), bank.mode(t.mode).last_error());
            assert!(t.residual_m < 1e-6, "mode {} residual {:e}", t.mode.number(), t.residual_m);
            // FK's pose is a rest point of the mode's plant model: wrench M ẍ ≈ 0.
            let xd = f(&robot, &t.x0, &t.q0, &t.mode.healthy().mask());
            let m = robot.mass_diag();
            let w = (m[0] * xd[3]).hypot(m[1] * xd[4]).hypot(m[2] * xd[5]);
            assert!(w < 1e-9, "mode {} not at rest: |wrench| {w:e}", t.mode.number());
            // Eq. (20): slider travel per tick at most v_s,max Δt.
            let m = bank.mode(t.mode);
            let vmax = cfg.slider_speed_mps.get(t.mode.motion_model());
            for c in t.mode.healthy().iter() {
                let i = c.index();
                let moved = (m.sliders()[i] - prev_ls[t.mode.index()][i]).abs();
                assert!(moved <= vmax * DT_FF + 1e-12, "mode {} slider {i} moved {moved}", t.mode.number());
            }
            prev_ls[t.mode.index()] = *m.sliders();
        }
        let nx = targets[0].x0;
        let step = (nx[0] - x[0]).hypot(nx[1] - x[1]);
        if !bank.is_completed() {
            // The target leads the estimate by v_ref Δt; x0 is within 1e-7 of the target.
            assert!((step - V_REF * DT_FF).abs() < 1e-6, "tick {ticks}: step {step:e} m");
            worst_speed = worst_speed.max((step - V_REF * DT_FF).abs());
        }
        // Corner cutting is bounded by the reach threshold.
        let d = path.distance([nx[0], nx[1]]);
        assert!(d < cfg.reach_threshold_m, "tick {ticks}: {d} m off the path");
        worst_path = worst_path.max(d);
        x = nx;
    }
    assert!(ticks + 3 >= expected_ticks, "completed too early: {ticks} of {expected_ticks} ticks");
    let end = path.end();
    assert!((x[0] - end[0]).hypot(x[1] - end[1]) <= cfg.reach_threshold_m);
    // Completed: the target holds the end.
    let t = *bank.tick(DT_FF * (ticks + 1) as f64, DT_FF, &x);
    assert!((t[0].x0[0] - end[0]).hypot(t[0].x0[1] - end[1]) < 1e-6);
    println!(
        "{ticks} ticks (path {:.3} m, {expected_ticks} expected); worst step error {worst_speed:e} m; worst distance to the path {:.2} mm",
        path.length(),
        worst_path * 1e3
    );
}

#[test]
fn three_cable_modes_are_valid_in_the_central_workspace() {
    let robot = Robot::default();
    let cfg = FeedforwardConfig::default();
    let (pose0, q0) = initial_configuration(&robot, &cfg, [0.43, 0.43]).unwrap();
    let pts = [0.3, 0.43, 0.56];
    for mode in (2..=5).map(|n| Mode::new(n).unwrap()) {
        for &x in &pts {
            for &y in &pts {
                let (pose, q) = mode_initial_configuration(&robot, &cfg, mode, [x, y], pose0[2], &q0.ls)
                    .unwrap_or_else(|e| panic!("mode {} at ({x}, {y}): {e}", mode.number()));
                // One more tick from there, toward a point 2.5 mm away.
                let mut ff = ModeFeedforward::new(mode, pose, q);
                let target = [x + 0.0025, y];
                let t = *ff.step(&robot, &cfg, 0.5, target, 0.0125).unwrap_or_else(|e| {
                    panic!("mode {} at ({x}, {y}): {e}", mode.number());
                });
                assert!(t.valid && t.kappa > 0.0, "mode {} at ({x}, {y}): {t:?}", mode.number());
                let d = (t.x0[0] - target[0]).hypot(t.x0[1] - target[1]);
                assert!(d < 1e-6, "mode {} at ({x}, {y}): x0 {d:e} m from the target", mode.number());
                let failed = mode.failed().iter().next().unwrap().index();
                assert_eq!(t.tension[failed], 0.0);
                assert!(mode.healthy().iter().all(|c| t.tension[c.index()] > 0.0));
            }
        }
    }
}

#[test]
fn an_infeasible_target_keeps_the_previous_operating_point() {
    let robot = Robot::default();
    let cfg = FeedforwardConfig::default();
    let mode = Mode::new(2).unwrap(); // A (bottom) failed
    let (pose, q) = mode_initial_configuration(&robot, &cfg, mode, [0.43, 0.43], 0.6, &[0.28; 4]).unwrap();
    let mut ff = ModeFeedforward::new(mode, pose, q);
    let good = *ff.step(&robot, &cfg, 0.5, [0.43, 0.43], 0.0125).unwrap();
    assert!(good.valid);
    // Just above the bottom rail with cable A gone: B, C and D cannot pull down enough
    // within one tick of slider travel.
    let r = ff.step(&robot, &cfg, 1.0, [0.43, 0.02], 0.0);
    assert!(r.is_err(), "expected an infeasible tick, got {r:?}");
    let kept = *ff.target();
    assert!(!kept.valid);
    assert_eq!(kept.x0, good.x0);
    assert_eq!(kept.q0, good.q0);
    assert!(ff.last_error().is_some());
    // Back at a feasible target it recovers.
    assert!(ff.step(&robot, &cfg, 1.5, [0.43, 0.43], 0.0125).is_ok());
}

#[test]
fn two_cable_targets_lie_on_the_anchor_line() {
    let robot = Robot::default();
    let cfg = FeedforwardConfig::default();
    for n in [6u8, 7] {
        let mode = Mode::new(n).unwrap();
        let (pose, q) = mode_initial_configuration(&robot, &cfg, mode, [0.4, 0.45], 0.5, &[0.28; 4]).unwrap();
        assert!((pose[0] - 0.4).abs() < 1e-9 && (pose[1] - 0.45).abs() < 1e-9, "{pose:?}");
        let mut ff = ModeFeedforward::new(mode, pose, q);
        // March 2.5 mm per tick in x, then in y: the sliders follow (≤ 25 mm per tick).
        let mut p = [0.4, 0.45];
        for k in 0..40 {
            if k < 20 {
                p[0] += 0.0025
            } else {
                p[1] += 0.0025
            }
            let t = *ff.step(&robot, &cfg, 0.5 * k as f64, p, 0.025).unwrap();
            let d = (t.x0[0] - p[0]).hypot(t.x0[1] - p[1]);
            assert!(d < 1e-6, "mode {n} tick {k}: {d:e} m from the target");
            assert!((t.kappa - 1.0).abs() < 1e-9 && t.lambda < 1e-6);
            for c in mode.healthy().iter() {
                assert!((t.tension[c.index()] - t.tension[mode.healthy().iter().next().unwrap().index()]).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn config_defaults_validate_and_unknown_keys_are_rejected() {
    let cfg = FeedforwardConfig::default();
    let mut errs = Vec::new();
    cfg.validate("controller.feedforward", &mut errs);
    assert!(errs.is_empty(), "{errs:?}");
    let bad = FeedforwardConfig { tension_min_n: -1.0, reach_threshold_m: 0.0, ..FeedforwardConfig::default() };
    bad.validate("controller.feedforward", &mut errs);
    let keys: Vec<&str> = errs.iter().map(|e| e.key.as_str()).collect();
    assert_eq!(keys, ["controller.feedforward.tension_min_n", "controller.feedforward.reach_threshold_m"]);
    let parsed: FeedforwardConfig = serde_json::from_str(
        r#"{"tension_min_n": 0.6, "winch_model": "exact", "slider_search": {"min_step_m": 0.0002}}"#,
    )
    .unwrap();
    assert_eq!(parsed.tension_min_n, 0.6);
    assert_eq!(parsed.slider_search.min_step_m, 0.0002);
    assert_eq!(parsed.slider_search.initial_step_m, FeedforwardConfig::default().slider_search.initial_step_m);
    assert!(serde_json::from_str::<FeedforwardConfig>(r#"{"tension_min": 0.6}"#).is_err());
}

/// A lagging kinematic loop: the estimate covers only half of the way to mode 1's `x0`
/// per period. Anchored at the estimate (§5.1) the robot then moves at half `v_ref`;
/// anchored at the previous target the targets advance at `v_ref` and the lag stays
/// bounded.
#[test]
fn carrot_anchor_and_tracking_lag() {
    let robot = Robot::default();
    let path = Path::from_polyline(&[[0.33, 0.43], [0.53, 0.43]], 0.01).unwrap();
    let mut speeds = Vec::new();
    for anchor in [CarrotAnchor::Estimate, CarrotAnchor::PreviousTarget] {
        let cfg = FeedforwardConfig { carrot_anchor: anchor, ..FeedforwardConfig::default() };
        let (pose, q) = initial_configuration(&robot, &cfg, path.start()).unwrap();
        let mut bank =
            FeedforwardBank::new(robot.clone(), cfg.clone(), path.clone(), V_REF, pose, q).expect("feedforward bank");
        let mut x = bank.targets()[0].x0;
        let n = 40;
        for k in 1..=n {
            let x0 = bank.tick(DT_FF * k as f64, DT_FF, &x)[0].x0;
            assert!(bank.targets().iter().all(|t| t.valid));
            for i in 0..3 {
                x[i] += 0.5 * (x0[i] - x[i]);
            }
            let lag = (x0[0] - x[0]).hypot(x0[1] - x[1]);
            assert!(lag <= cfg.max_lead_m, "lag {lag}");
        }
        let speed = (x[0] - path.start()[0]) / (DT_FF * n as f64);
        speeds.push(speed);
    }
    println!(
        "along-path speed with a 50 % lag: estimate anchor {:.2} mm/s, previous-target anchor {:.2} mm/s",
        speeds[0] * 1e3,
        speeds[1] * 1e3
    );
    assert!((speeds[0] / V_REF - 0.5).abs() < 0.05, "estimate anchor: {}", speeds[0]);
    assert!((speeds[1] / V_REF - 1.0).abs() < 0.05, "previous-target anchor: {}", speeds[1]);
}

/// Away from the path a two-cable target steps from the previous target while that is
/// nearer the path than the estimate: after the second failure the end-effector swings
/// across its cable line, and stepping from the estimate the target followed the swing
/// back down.
#[test]
fn a_two_cable_target_keeps_closing_in_while_the_robot_swings_below_the_path() {
    let robot = Robot::default();
    let cfg = FeedforwardConfig::default();
    let path = Path::from_polyline(&[[0.40, 0.34], [0.60, 0.34]], 0.01).unwrap();
    let (pose, q) = initial_configuration(&robot, &cfg, path.start()).unwrap();
    let mut bank = FeedforwardBank::new(robot, cfg, path.clone(), V_REF, pose, q).expect("feedforward bank");
    let m6 = Mode::new(6).unwrap();
    let mut last = path.distance([bank.targets()[m6.index()].x0[0], bank.targets()[m6.index()].x0[1]]);
    for k in 1..=8 {
        // 15 cm below the path, swinging ±4 cm.
        let y = 0.19 + if k % 2 == 0 { 0.04 } else { -0.04 };
        let x = [pose[0], y, pose[2], 0.0, 0.0, 0.0];
        let t = bank.tick(DT_FF * k as f64, DT_FF, &x)[m6.index()];
        assert!(t.valid, "tick {k}: {:?}", bank.mode(m6).last_error());
        let d = path.distance([t.x0[0], t.x0[1]]);
        assert!(d <= last + 1e-9, "tick {k}: the target fell back from {last} to {d} m off the path");
        last = d;
    }
}
