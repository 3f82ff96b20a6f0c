//! FK ∘ IK (eq. 23–24 against eq. 21–22): for random poses and slider positions, winch
//! lengths that balance the pose under the forward kinematics' own (free-length) stiffness
//! model, fed back to FK from a perturbed start, return the pose within 1e-6 m. The
//! balancing tensions are built so that force *and* torque balance:
//!
//! - four cables: the null vector of the full 3×4 `Jw`, where it is positive;
//! - three cables: the orientation where the 3×3 `Jw` is singular (the cable lines are
//!   concurrent) with a positive null vector, found by a scan and bisection in `φ`;
//! - two cables: the attachment diagonal on the anchor line.
//!
//! With eq. (22)'s stiffness approximation instead of the exact inverse the FK pose is
//! offset; the offset is printed and bounded.

use nalgebra::{Matrix3, Vector3};
use rcdpr_controller::redundancy::{two_cable_line, two_cable_sliders};
use rcdpr_controller::{FkError, FkOptions, forward_kinematics, winch_setpoints_approx, winch_setpoints_exact};
use rcdpr_plant::{Cable, CableSet, Joints, Robot, cable_geometry, wrench_matrix};

const TAU_MIN: f64 = 0.5;

mod common {
    pub mod splitmix;
}
use common::splitmix::uniform;

/// Positive tensions (min = τ_min) that balance the full wrench of the cables in `s` at
/// `pose`, if the null space of their 3×m `Jw` is one positive direction.
fn balancing_tensions(robot: &Robot, pose: &[f64; 3], ls: &[f64; 4], s: CableSet) -> Option<[f64; 4]> {
    let jw = wrench_matrix(&robot.geometry, pose, ls);
    let idx: Vec<usize> = s.iter().map(|c| c.index()).collect();
    let n: Vec<f64> = match idx.len() {
        4 => {
            // Null vector of 3×4: cofactors (signed 3×3 minors).
            (0..4)
                .map(|j| {
                    let cols: Vec<usize> = (0..4).filter(|&k| k != j).collect();
                    let m = Matrix3::from_fn(|r, c| jw[(r, cols[c])]);
                    if j % 2 == 0 { m.determinant() } else { -m.determinant() }
                })
                .collect()
        }
        3 => {
            let m = Matrix3::from_fn(|r, c| jw[(r, idx[c])]);
            let svd = m.svd(true, true);
            let (k, smin) = svd
                .singular_values
                .iter()
                .enumerate()
                .fold((0, f64::INFINITY), |a, (i, v)| if *v < a.1 { (i, *v) } else { a });
            if smin > 1e-12 {
                return None;
            }
            let v = svd.v_t.unwrap().row(k).transpose();
            v.iter().copied().collect()
        }
        _ => return None,
    };
    let sgn = n[0].signum();
    if n.iter().any(|v| v * sgn <= 0.0) {
        return None;
    }
    let lo = n.iter().map(|v| v * sgn).fold(f64::INFINITY, f64::min);
    let hi = n.iter().map(|v| v * sgn).fold(0.0, f64::max);
    // Moderate tension sets only (max ≤ 4 τ_min): eq. (22)'s approximation
    // needs τ < k0.
    if hi > 4.0 * lo {
        return None;
    }
    let mut tau = [0.0; 4];
    for (k, &i) in idx.iter().enumerate() {
        tau[i] = n[k] * sgn / lo * TAU_MIN;
    }
    Some(tau)
}

/// det of the 3×3 `Jw` of three cables as a function of φ.
fn det3(robot: &Robot, x: f64, y: f64, phi: f64, ls: &[f64; 4], idx: &[usize]) -> f64 {
    let jw = wrench_matrix(&robot.geometry, &[x, y, phi], ls);
    Matrix3::from_fn(|r, c| jw[(r, idx[c])]).determinant()
}

/// An orientation in [−0.6, 1.6] rad (the end-effector the right way up; docs/MODEL.md: the
/// four tensions turn it counter-clockwise) where three cables' lines are concurrent and the null
/// vector is positive, if one exists.
fn concurrent_orientation(robot: &Robot, x: f64, y: f64, ls: &[f64; 4], s: CableSet) -> Option<f64> {
    let idx: Vec<usize> = s.iter().map(|c| c.index()).collect();
    let n = 440;
    let (lo, hi) = (-0.6, 1.6);
    for k in 0..n {
        let (mut a, mut b) = (lo + (hi - lo) * k as f64 / n as f64, lo + (hi - lo) * (k + 1) as f64 / n as f64);
        let (mut fa, fb) = (det3(robot, x, y, a, ls, &idx), det3(robot, x, y, b, ls, &idx));
        if fa * fb > 0.0 {
            continue;
        }
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            let fm = det3(robot, x, y, m, ls, &idx);
            if fa * fm <= 0.0 {
                b = m;
            } else {
                (a, fa) = (m, fm);
            }
            if b - a < 1e-15 {
                break;
            }
        }
        let phi = 0.5 * (a + b);
        if balancing_tensions(robot, &[x, y, phi], ls, s).is_some() {
            return Some(phi);
        }
    }
    None
}

struct Case {
    pose: [f64; 3],
    ls: [f64; 4],
    tau: [f64; 4],
    cables: CableSet,
}

fn random_cases(robot: &Robot, s: CableSet, count: usize, seed: u64) -> Vec<Case> {
    let mut st = seed;
    let mut out = Vec::new();
    let mut tries = 0;
    while out.len() < count {
        tries += 1;
        assert!(tries < 200_000, "could not build {count} cases for {s:?}");
        let (x, y) = (0.25 + 0.36 * uniform(&mut st), 0.25 + 0.36 * uniform(&mut st));
        let ls = [0.0; 4].map(|_| 0.56 * uniform(&mut st));
        let pose = match s.len() {
            4 => [x, y, -0.6 + 1.8 * uniform(&mut st)],
            3 => match concurrent_orientation(robot, x, y, &ls, s) {
                Some(phi) => [x, y, phi],
                None => continue,
            },
            _ => {
                let Some(ls2) = two_cable_sliders(&robot.geometry, [x, y], &ls, s) else { continue };
                let line = two_cable_line(&robot.geometry, &ls2, s, 0.5).unwrap();
                // The centre must be on the line: check the sliders really put it there.
                let d = line.direction;
                let r = [x - line.origin[0], y - line.origin[1]];
                if (r[0] * d[1] - r[1] * d[0]).abs() > 1e-12 {
                    continue;
                }
                let tau = s.mask().map(|m| m * TAU_MIN);
                out.push(Case { pose: [x, y, line.phi], ls: ls2, tau, cables: s });
                continue;
            }
        };
        if let Some(tau) = balancing_tensions(robot, &pose, &ls, s) {
            // Keep poses whose cables are comfortably longer than the end-effector.
            if cable_geometry(&robot.geometry, &pose, &ls).lp.iter().all(|&l| l > 0.05) {
                out.push(Case { pose, ls, tau, cables: s });
            }
        }
    }
    out
}

fn sets() -> Vec<CableSet> {
    let all = CableSet::ALL;
    let mut v = vec![all];
    for c in Cable::ALL {
        v.push(CableSet(all.0 & !(1 << c.index())));
    }
    v.push(CableSet::EMPTY.with(Cable::B).with(Cable::D));
    v.push(CableSet::EMPTY.with(Cable::A).with(Cable::C));
    v
}

#[test]
fn fk_of_exact_ik_returns_the_pose() {
    let robot = Robot::default();
    let k0 = robot.body.k0_n;
    let opts = FkOptions::default();
    let mut worst: f64 = 0.0;
    let mut st = 99u64;
    for (si, s) in sets().into_iter().enumerate() {
        for case in random_cases(&robot, s, 25, 1000 + si as u64) {
            let lp = cable_geometry(&robot.geometry, &case.pose, &case.ls).lp;
            let lc = winch_setpoints_exact(&lp, &case.tau, k0);
            let q = Joints { ls: case.ls, lc };
            // Start from a perturbed estimate: ±5 mm, ±0.05 rad.
            let start = [
                case.pose[0] + 0.01 * (uniform(&mut st) - 0.5),
                case.pose[1] + 0.01 * (uniform(&mut st) - 0.5),
                case.pose[2] + 0.1 * (uniform(&mut st) - 0.5),
            ];
            let fk = forward_kinematics(&robot, &q, case.cables, &start, &opts)
                .unwrap_or_else(|e| panic!("{s:?} at {:?}: {e}", case.pose));
            let err = (fk.pose[0] - case.pose[0]).hypot(fk.pose[1] - case.pose[1]);
            assert!(err < 1e-6, "{s:?}: FK∘IK error {err:e} m at {:?}", case.pose);
            assert!((fk.pose[2] - case.pose[2]).abs() < 1e-5, "orientation {} vs {}", fk.pose[2], case.pose[2]);
            for c in case.cables.iter() {
                assert!((fk.tau[c.index()] - case.tau[c.index()]).abs() < 1e-6, "tension");
            }
            worst = worst.max(err);
        }
    }
    println!("FK∘IK (exact free-length inverse): worst position error {worst:e} m");
}

#[test]
fn eq_22_approximation_offset_is_bounded() {
    let robot = Robot::default();
    let k0 = robot.body.k0_n;
    let opts = FkOptions::default();
    for (si, s) in sets().into_iter().enumerate() {
        let mut worst: f64 = 0.0;
        let mut worst_tension: f64 = 0.0;
        for case in random_cases(&robot, s, 25, 2000 + si as u64) {
            let lp = cable_geometry(&robot.geometry, &case.pose, &case.ls).lp;
            let lc = winch_setpoints_approx(&lp, &case.tau, k0);
            let q = Joints { ls: case.ls, lc };
            let fk = forward_kinematics(&robot, &q, case.cables, &case.pose, &opts).expect("FK converges");
            worst = worst.max((fk.pose[0] - case.pose[0]).hypot(fk.pose[1] - case.pose[1]));
            for c in case.cables.iter() {
                worst_tension = worst_tension.max(fk.tau[c.index()] / case.tau[c.index()] - 1.0);
            }
        }
        println!(
            "{s:?}: eq. (22) approximation offset up to {:.3} mm, tension up to {:+.1} %",
            worst * 1e3,
            worst_tension * 100.0
        );
        // Measured over these cases (tensions up to 4 τ_min, commanded up to +67 % by the
        // approximation): up to 11.5 mm with four cables, 9.5 mm with three, exactly 0 for
        // two equal tensions (they err equally). Bounded with margin; the feedforward
        // removes this offset with its IK–FK consistency correction.
        let bound = match s.len() {
            2 => 1e-9,
            _ => 0.015,
        };
        assert!(worst < bound, "{s:?}: offset {worst} m above {bound} m");
    }
}

#[test]
fn slack_and_bad_inputs_are_errors() {
    let robot = Robot::default();
    let pose = [0.43, 0.43, 0.3];
    let ls = [0.28; 4];
    let lp = cable_geometry(&robot.geometry, &pose, &ls).lp;
    // Every cable longer than its distance: all slack, no equilibrium with tension.
    let q = Joints { ls, lc: lp.map(|l| l + 0.01) };
    match forward_kinematics(&robot, &q, CableSet::ALL, &pose, &FkOptions::default()) {
        Err(FkError::Slack { .. }) => {}
        other => panic!("expected a slack error, got {other:?}"),
    }
    let q = Joints { ls, lc: [0.3, 0.0, 0.3, 0.3] };
    assert_eq!(forward_kinematics(&robot, &q, CableSet::ALL, &pose, &FkOptions::default()), Err(FkError::BadInput));
}

#[test]
fn fk_gradient_is_zero_and_hessian_positive_at_the_solution() {
    // The converged pose is a rest point of the plant's own dynamics: zero acceleration.
    let robot = Robot::default();
    for case in random_cases(&robot, CableSet::ALL, 5, 7) {
        let lp = cable_geometry(&robot.geometry, &case.pose, &case.ls).lp;
        let q = Joints { ls: case.ls, lc: winch_setpoints_exact(&lp, &case.tau, robot.body.k0_n) };
        let fk = forward_kinematics(
            &robot,
            &q,
            CableSet::ALL,
            &[case.pose[0] + 0.003, case.pose[1], case.pose[2]],
            &FkOptions::default(),
        )
        .unwrap();
        let x = [fk.pose[0], fk.pose[1], fk.pose[2], 0.0, 0.0, 0.0];
        let xdot = rcdpr_plant::f(&robot, &x, &q, &[1.0; 4]);
        let acc = Vector3::new(xdot[3], xdot[4], xdot[5]);
        assert!(acc.norm() < 1e-8, "acceleration {acc:?}");
        // A minimum, not a saddle: the stiffness −M ∂a/∂x_e (the Hessian of U) is positive
        // definite.
        let j = rcdpr_plant::jacobian_x(&robot, &x, &q, &[1.0; 4]);
        let m = robot.mass_diag();
        let k = Matrix3::from_fn(|r, c| -m[r] * j[3 + r][c]);
        let sym = 0.5 * (k + k.transpose());
        assert!(sym.symmetric_eigenvalues().iter().all(|&e| e > 0.0), "stiffness {sym}");
    }
}
