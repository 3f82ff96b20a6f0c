//! Path resampling (eq. 16) and the carrot follower (§5.1, Fig. 7): waypoint spacing, the
//! cross-track vector on and off the segment, speed never above `v_ref`, waypoints dropped
//! in order and only when reached (or passed near the path), projection onto the whole
//! polyline.

use rcdpr_controller::{CarrotFollower, Path, PathError, RejoinConfig};

const V_REF: f64 = 0.005;

fn close(a: [f64; 2], b: [f64; 2], tol: f64) -> bool {
    (a[0] - b[0]).abs() <= tol && (a[1] - b[1]).abs() <= tol
}

mod common {
    pub mod splitmix;
}
use common::splitmix::uniform;

#[test]
fn resampled_spacing_is_constant_within_1e_9() {
    let pts = [[0.3, 0.3], [0.5234, 0.3], [0.5234, 0.41], [0.37, 0.55], [0.33, 0.55]];
    for spacing in [0.001, 0.0037, 0.01, 0.05] {
        let path = Path::from_polyline(&pts, spacing).unwrap();
        let s = path.waypoint_arc_lengths();
        let w = path.waypoints();
        assert_eq!(s.len(), w.len());
        assert_eq!(w[0], pts[0]);
        assert_eq!(*w.last().unwrap(), *pts.last().unwrap(), "last waypoint at the polyline end");
        for k in 1..s.len() - 1 {
            assert!((s[k] - s[k - 1] - spacing).abs() <= 1e-9, "arc spacing {} at {k}", s[k] - s[k - 1]);
        }
        let last = s[s.len() - 1] - s[s.len() - 2];
        assert!(last > 1e-9 && last <= spacing + 1e-9, "last interval {last}");
        assert!((s[s.len() - 1] - path.length()).abs() < 1e-12);
        for (k, p) in w.iter().enumerate() {
            let (sk, d, _) = path.project(*p);
            assert!(d < 1e-12, "waypoint {k} off the polyline by {d}");
            // Waypoints sit at their arc length (no self-intersection in this polyline).
            assert!((sk - s[k]).abs() < 1e-9, "waypoint {k}: projected s {sk} vs {}", s[k]);
        }
    }
}

#[test]
fn on_a_straight_piece_the_euclidean_spacing_is_exact() {
    let path = Path::from_polyline(&[[0.1, 0.2], [0.7, 0.65]], 0.0123).unwrap();
    let w = path.waypoints();
    for k in 1..w.len() - 1 {
        let d = (w[k][0] - w[k - 1][0]).hypot(w[k][1] - w[k - 1][1]);
        assert!((d - 0.0123).abs() <= 1e-9, "spacing {d}");
    }
    // Length 0.75 = 60.97… spacings: waypoints at k·Δs for k = 0..=60, then the end.
    assert_eq!(w.len(), 61 + 1);
}

#[test]
fn a_remainder_below_1e_9_is_merged_into_the_end() {
    let path = Path::from_polyline(&[[0.0, 0.0], [0.1, 0.0]], 0.025).unwrap();
    assert_eq!(path.waypoints().len(), 5);
    assert_eq!(path.waypoints()[4], [0.1, 0.0]);
}

#[test]
fn bad_polylines_are_errors() {
    assert_eq!(Path::from_polyline(&[[0.0, 0.0]], 0.01), Err(PathError::TooFewPoints { distinct: 1 }));
    assert_eq!(Path::from_polyline(&[[0.0, 0.0], [0.0, 0.0]], 0.01), Err(PathError::TooFewPoints { distinct: 1 }));
    assert_eq!(Path::from_polyline(&[[0.0, 0.0], [f64::NAN, 0.0]], 0.01), Err(PathError::NonFinite { index: 1 }));
    assert!(matches!(Path::from_polyline(&[[0.0, 0.0], [1.0, 0.0]], 0.0), Err(PathError::BadSpacing { .. })));
    assert!(matches!(Path::from_polyline(&[[0.0, 0.0], [1.0, 0.0]], -1.0), Err(PathError::BadSpacing { .. })));
    // Consecutive duplicates are dropped, not an error.
    let p = Path::from_polyline(&[[0.0, 0.0], [0.0, 0.0], [0.1, 0.0]], 0.05).unwrap();
    assert_eq!(p.vertices().len(), 2);
}

#[test]
fn projection_onto_the_whole_polyline() {
    let path = Path::from_polyline(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], 0.1).unwrap();
    let (s, d, n) = path.project([0.4, 0.3]);
    assert!((s - 0.4).abs() < 1e-12 && (d - 0.3).abs() < 1e-12 && close(n, [0.4, 0.0], 1e-12));
    let (s, d, n) = path.project([1.2, 0.7]);
    assert!((s - 1.7).abs() < 1e-12 && (d - 0.2).abs() < 1e-12 && close(n, [1.0, 0.7], 1e-12));
    // Before the start: the start point.
    let (s, d, n) = path.project([-0.3, -0.4]);
    assert!(s == 0.0 && (d - 0.5).abs() < 1e-12 && n == [0.0, 0.0]);
    // Outside the corner: the corner.
    let (s, d, n) = path.project([1.3, -0.4]);
    assert!((s - 1.0).abs() < 1e-12 && (d - 0.5).abs() < 1e-12 && close(n, [1.0, 0.0], 1e-12));
    assert!((path.distance([0.5, 0.5]) - 0.5).abs() < 1e-12);
    assert!(close(path.point_at(1.25), [1.0, 0.25], 1e-12));
}

#[test]
fn cross_track_vector_on_and_off_the_segment() {
    // One segment W1 = (0.2, 0.3) → W2 = (0.6, 0.3) (spacing = its length).
    let path = Path::from_polyline(&[[0.2, 0.3], [0.6, 0.3]], 0.4).unwrap();
    let f = CarrotFollower::new(&path, 0.003, 0.01);
    // Projection inside the segment: e is the normal from the robot to the segment.
    let g = f.guidance([0.35, 0.32], V_REF, 1.0);
    assert!(close(g.e, [0.0, -0.02], 1e-15), "{:?}", g.e);
    assert!((g.along_m - 0.15).abs() < 1e-15);
    assert!(close(g.v_d, [V_REF, -0.02], 1e-15));
    let n = V_REF.hypot(0.02);
    assert!(close(g.v, [V_REF * V_REF / n, -V_REF * 0.02 / n], 1e-15));
    assert!(g.far, "2 cm off is beyond the 1 cm far threshold");
    // Before the segment: the projection is capped at 0, e points at W1.
    let g = f.guidance([0.15, 0.27], V_REF, 1.0);
    assert_eq!(g.along_m, 0.0);
    assert!(close(g.e, [0.05, 0.03], 1e-15), "{:?}", g.e);
    // Beyond the segment: capped at l_W, e points at W2 (e = o_W + l_W p̂).
    let g = f.guidance([0.65, 0.29], V_REF, 1.0);
    assert!((g.along_m - 0.4).abs() < 1e-15);
    assert!(close(g.e, [-0.05, 0.01], 1e-15), "{:?}", g.e);
    // On the segment: e = 0 and v = v_ref p̂.
    let g = f.guidance([0.4, 0.3], V_REF, 1.0);
    assert!(close(g.e, [0.0, 0.0], 1e-15) && close(g.v, [V_REF, 0.0], 1e-15) && !g.far);
    // A general direction: e ⟂ segment for interior projections.
    let path = Path::from_polyline(&[[0.1, 0.1], [0.5, 0.4]], 0.5).unwrap();
    let f = CarrotFollower::new(&path, 0.003, 0.01);
    let g = f.guidance([0.3, 0.35], V_REF, 1.0);
    assert!((g.e[0] * g.direction[0] + g.e[1] * g.direction[1]).abs() < 1e-15);
    let nearest = [0.3 + g.e[0], 0.35 + g.e[1]];
    assert!(path.distance(nearest) < 1e-15);
}

#[test]
fn speed_is_never_above_v_ref_and_eq_19_scales_with_sqrt_kappa() {
    let path = Path::from_polyline(&[[0.3, 0.3], [0.55, 0.3], [0.55, 0.55]], 0.01).unwrap();
    let mut f = CarrotFollower::new(&path, 0.003, 0.01);
    let mut st = 7u64;
    for k in 0..2000 {
        let p = [0.2 + 0.5 * uniform(&mut st), 0.2 + 0.5 * uniform(&mut st)];
        if k % 100 == 0 {
            f.update(0.0, p);
        }
        for gain in [1.0, 0.3, 5.0] {
            let g = f.guidance(p, V_REF, gain);
            let s = g.v[0].hypot(g.v[1]);
            assert!(s <= V_REF * (1.0 + 1e-12), "speed {s}");
            if !g.completed {
                assert!((s - V_REF).abs() < 1e-12, "constant speed: {s}");
            }
            let kappa = uniform(&mut st);
            let v = g.velocity(0.01, kappa);
            let sv = v[0].hypot(v[1]);
            if g.far {
                assert!((sv - 0.01 * kappa.sqrt()).abs() < 1e-12, "eq. 19 speed {sv}");
            } else {
                assert_eq!(v, g.v);
            }
        }
    }
}

#[test]
fn waypoints_are_dropped_in_order_and_only_when_reached() {
    let path = Path::from_polyline(&[[0.3, 0.3], [0.5, 0.3], [0.5, 0.5]], 0.01).unwrap();
    let n = path.waypoints().len();
    let mut f = CarrotFollower::new(&path, 0.003, 0.01);
    // Far from W2: nothing dropped, however close to later waypoints.
    assert_eq!(f.update(0.0, [0.35, 0.3]), 0);
    assert_eq!(f.update(0.0, [0.5, 0.5]), 0);
    assert_eq!(f.first_remaining(), 0);
    // Integrate the carrot kinematically: waypoints go one by one, in order.
    let (dt, mut p, mut last_first, mut drops) = (0.5, [0.3, 0.3], 0, Vec::new());
    for _ in 0..1000 {
        let d = f.update(0.0, p);
        if d > 0 {
            assert_eq!(d, 1, "one waypoint per reach at this speed");
            assert_eq!(f.first_remaining(), last_first + 1);
            let w = path.waypoints()[f.first_remaining()];
            assert!((p[0] - w[0]).hypot(p[1] - w[1]) <= 0.003 + 1e-12, "dropped only when reached");
            last_first = f.first_remaining();
            drops.push(last_first);
        }
        if f.is_completed() {
            break;
        }
        let g = f.guidance(p, V_REF, 1.0);
        p = [p[0] + g.v[0] * dt, p[1] + g.v[1] * dt];
    }
    assert!(f.is_completed());
    assert_eq!(drops, (1..n).collect::<Vec<_>>());
    let g = f.guidance(p, V_REF, 1.0);
    assert!(g.completed && g.v == [0.0, 0.0]);
}

#[test]
fn after_a_detour_the_robot_returns_to_the_break_point() {
    let path = Path::from_polyline(&[[0.3, 0.3], [0.5, 0.3]], 0.01).unwrap();
    let mut f = CarrotFollower::new(&path, 0.003, 0.01);
    let mut p = [0.3, 0.3];
    for _ in 0..40 {
        f.update(0.0, p);
        let g = f.guidance(p, V_REF, 1.0);
        p = [p[0] + g.v[0] * 0.5, p[1] + g.v[1] * 0.5];
    }
    let first_at_break = f.first_remaining();
    // A "snap": the robot is thrown 4 cm off the path and 5 cm ahead.
    p = [p[0] + 0.05, p[1] + 0.04];
    assert_eq!(f.update(0.0, p), 0, "no waypoint is dropped while away");
    let g = f.guidance(p, V_REF, 1.0);
    assert_eq!(g.segment, first_at_break, "still tracking the segment of the break point");
    assert!(g.v[0] < 0.0, "it heads back toward the break point");
}

/// Regression (paper scenario, mode 6): a robot that passed W₂ 5 mm to the side between two
/// 2 Hz updates stopped there for good, `e` pointing back at W₂ cancelling `v_ref p̂`. A
/// waypoint passed along its segment within the far threshold now counts as reached; one
/// passed further away does not.
#[test]
fn a_waypoint_passed_near_the_path_counts_as_reached() {
    let path = Path::from_polyline(&[[0.3, 0.3], [0.5, 0.3]], 0.01).unwrap();
    let mut f = CarrotFollower::new(&path, 0.003, 0.01);
    // Beyond W₂ = (0.31, 0.3) along the segment, 5 mm to the side: passed.
    assert_eq!(f.update(0.0, [0.313, 0.304]), 1);
    assert_eq!(f.first_remaining(), 1);
    // The guidance then moves on along the path instead of stalling.
    let g = f.guidance([0.313, 0.304], V_REF, 1.0);
    assert!(g.v[0] > 0.0);
    // Beyond the next waypoint but 2 cm off the path: a detour, not dropped.
    let mut f = CarrotFollower::new(&path, 0.003, 0.01);
    assert_eq!(f.update(0.0, [0.315, 0.32]), 0);
}

/// Far from the path, the carrot points at where the robot left it (the segment point
/// nearest it at the last update that found it near), not at the segment point nearest it
/// now: a robot that fell far below a sloping segment would otherwise head for `W₂`.
#[test]
fn far_from_the_path_the_carrot_returns_to_where_the_robot_left_it() {
    // Descending to the right, like the paper path where cable C snaps.
    let path = Path::from_polyline(&[[0.48, 0.35], [0.52, 0.32]], 0.01).unwrap();
    let mut f = CarrotFollower::new(&path, 0.003, 0.01);
    assert_eq!(f.return_point(), None);
    let on = path.point_at(0.004);
    f.update(0.0, on);
    let left = f.return_point().expect("near: a return point");
    assert!((left[0] - on[0]).hypot(left[1] - on[1]) < 1e-12);
    // 15 cm below: the segment point nearest it is W₂ (the projection is capped), 5 mm
    // further along than where it left; the carrot points back at where it left.
    let fallen = [on[0] + 0.008, on[1] - 0.15];
    assert_eq!(f.update(0.0, fallen), 0);
    assert_eq!(f.return_point(), Some(left), "kept while far");
    let g = f.guidance(fallen, V_REF, 1.0);
    assert!(g.far);
    assert!((g.e[0] - (left[0] - fallen[0])).abs() < 1e-12 && (g.e[1] - (left[1] - fallen[1])).abs() < 1e-12);
    assert!((g.to[0] - left[0]).hypot(g.to[1] - left[1]) > 0.005, "W₂ {:?} is not where it left", g.to);
    // Near again: the usual e, and the return point follows the robot.
    let back = path.point_at(0.007);
    let back = [back[0] + 0.001, back[1] + 0.001];
    f.update(0.0, back);
    let g = f.guidance(back, V_REF, 1.0);
    assert!(!g.far && g.e[0].hypot(g.e[1]) < 0.0015);
    assert_ne!(f.return_point(), Some(left));
}

/// The rejoin hold: after a far excursion the carrot heads for the return point itself
/// (no `v_ref p̂`, eq. (19)'s speed even near the path, the step ending there), holds there
/// until the robot has been within the radius of the path for `settle_s`, and then moves
/// on; a robot that never settles is released `max_hold_s` after it came back near.
#[test]
fn rejoin_hold_returns_to_the_break_point_and_waits_until_settled() {
    let path = Path::from_polyline(&[[0.3, 0.3], [0.5, 0.3]], 0.01).unwrap();
    let cfg = RejoinConfig { hold: true, radius_m: 0.002, settle_s: 1.0, max_hold_s: 3.0 };
    let mut f = CarrotFollower::new(&path, 0.003, 0.007).with_rejoin(cfg);
    let on = path.point_at(0.004);
    f.update(0.0, on);
    assert!(!f.is_rejoining());
    let left = f.return_point().unwrap();
    // Thrown 3 cm off and 2 cm ahead: away; the carrot points straight at the break point.
    let fallen = [on[0] + 0.02, on[1] - 0.03];
    f.update(0.5, fallen);
    assert!(f.is_rejoining());
    let g = f.guidance(fallen, V_REF, 1.0);
    assert!(g.far && g.rejoining && g.goal == left);
    let back_dir = [(left[0] - fallen[0]) / 0.02f64.hypot(0.03), (left[1] - fallen[1]) / 0.02f64.hypot(0.03)];
    let v = g.velocity(0.08, 0.25);
    assert!(close(v, [0.04 * back_dir[0], 0.04 * back_dir[1]], 1e-12), "{v:?}");
    // Back within the far threshold, 5 mm past the break point and 3 mm off: held, heading
    // back to the break point at eq. (19)'s speed rather than on along the path.
    let near = [left[0] + 0.005, left[1] + 0.003];
    f.update(1.0, near);
    let g = f.guidance(near, V_REF, 1.0);
    assert!(!g.far && g.rejoining && g.goal == left);
    assert!(g.v[0] < 0.0, "back toward the break point: {:?}", g.v);
    let v = g.velocity(0.08, 1.0);
    assert!((v[0].hypot(v[1]) - 0.08).abs() < 1e-12);
    // At the break point the carrot stands still...
    f.update(1.5, left);
    assert_eq!(f.guidance(left, V_REF, 1.0).v, [0.0, 0.0]);
    assert_eq!(f.return_point(), Some(left), "the return point is kept while holding");
    // ...until the robot has been within the radius for settle_s: 1.0, 1.5, 2.0 s.
    f.update(2.0, left);
    assert!(f.is_rejoining());
    let off = [left[0], left[1] + 0.003];
    f.update(2.5, off);
    assert!(f.is_rejoining(), "3 mm off: not settled, the count starts again");
    for t in [3.0, 3.5] {
        f.update(t, left);
        assert!(f.is_rejoining(), "within since 3.0 s, at {t} s");
    }
    f.update(4.0, left);
    assert!(!f.is_rejoining(), "within for 1 s: released");
    let g = f.guidance(left, V_REF, 1.0);
    assert!(!g.rejoining && close(g.v, [V_REF, 0.0], 1e-15));
    // A robot that never settles is released max_hold_s after it came back near.
    f.update(4.5, fallen);
    for k in 0..6 {
        f.update(5.0 + 0.5 * k as f64, off);
        assert!(f.is_rejoining(), "at {} s", 5.0 + 0.5 * k as f64);
    }
    f.update(8.0, off);
    assert!(!f.is_rejoining(), "released 3 s after it came back");
    // Without the hold (§5.1's follower) the same excursion moves on at once.
    let mut f = CarrotFollower::new(&path, 0.003, 0.007).with_rejoin(RejoinConfig { hold: false, ..cfg });
    f.update(0.0, on);
    f.update(0.5, fallen);
    f.update(1.0, near);
    let g = f.guidance(near, V_REF, 1.0);
    assert!(!f.is_rejoining() && !g.rejoining && g.v[0] > 0.0);
}

#[test]
fn rejoin_config_validates_and_parses_partially() {
    let mut errs = Vec::new();
    RejoinConfig::default().validate("controller.feedforward.rejoin", &mut errs);
    assert!(errs.is_empty(), "{errs:?}");
    let bad = RejoinConfig { radius_m: 0.0, settle_s: -1.0, ..RejoinConfig::default() };
    bad.validate("controller.feedforward.rejoin", &mut errs);
    let keys: Vec<&str> = errs.iter().map(|e| e.key.as_str()).collect();
    assert_eq!(keys, ["controller.feedforward.rejoin.radius_m", "controller.feedforward.rejoin.settle_s"]);
    let parsed: RejoinConfig = serde_json::from_str(r#"{"hold": false}"#).unwrap();
    assert_eq!(parsed, RejoinConfig { hold: false, ..RejoinConfig::default() });
    assert!(serde_json::from_str::<RejoinConfig>(r#"{"radius": 0.002}"#).is_err());
}
