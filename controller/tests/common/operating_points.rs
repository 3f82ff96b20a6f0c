//! Operating points of the robot for the LQR tests and the DARE reference dump: an exact
//! equilibrium `(x0, q0)` in each motion model, found from chosen joints by settling the
//! mode's own dynamics (RK4, damping does the work) and polishing with Newton on the
//! three accelerations. Independent of the feedforward code on purpose, so the Riccati
//! reference does not move when the path planner changes.

#![allow(dead_code)]

use rcdpr_controller::{LqrInputs, LqrWeights};
use rcdpr_plant::{Joints, Mode, Robot, cable_geometry, eval, f, jacobian_x};

/// The state at rest of `mode`'s model with joints `q`, starting the settle at `guess`.
pub fn rest_state(robot: &Robot, mode: Mode, q: &Joints, guess: [f64; 3]) -> [f64; 6] {
    let s = mode.healthy().mask();
    let mut x = [guess[0], guess[1], guess[2], 0.0, 0.0, 0.0];
    let dt = 1e-3;
    for _ in 0..40_000 {
        let k1 = f(robot, &x, q, &s);
        let x1: [f64; 6] = core::array::from_fn(|i| x[i] + 0.5 * dt * k1[i]);
        let k2 = f(robot, &x1, q, &s);
        let x2: [f64; 6] = core::array::from_fn(|i| x[i] + 0.5 * dt * k2[i]);
        let k3 = f(robot, &x2, q, &s);
        let x3: [f64; 6] = core::array::from_fn(|i| x[i] + dt * k3[i]);
        let k4 = f(robot, &x3, q, &s);
        x = core::array::from_fn(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    // Newton on a(p) = 0 at zero velocity.
    let mut x = [x[0], x[1], x[2], 0.0, 0.0, 0.0];
    for _ in 0..20 {
        let a = f(robot, &x, q, &s);
        let j = jacobian_x(robot, &x, q, &s);
        let jm = nalgebra::Matrix3::from_fn(|r, c| j[3 + r][c]);
        let rhs = nalgebra::Vector3::new(-a[3], -a[4], -a[5]);
        let Some(d) = jm.lu().solve(&rhs) else { break };
        for i in 0..3 {
            x[i] += d[i];
        }
        if d.norm() < 1e-15 {
            break;
        }
    }
    x
}

/// The joints we linearise about in each mode: healthy winches paid out 0.34 m (≈ 85 % of
/// the prismatic length at the centre, so every cable is taut; 0.30 m with two cables); sliders mid-rail, except
/// that with one cable failed the two neighbouring sliders move towards the failed side,
/// so that their cables take over its pull.
pub fn joints(mode: Mode) -> Joints {
    let mut ls = [0.28; 4];
    if let [i] = mode.failed().iter().map(|c| c.index()).collect::<Vec<_>>()[..] {
        // Rails run counter-clockwise: the next rail starts, the previous one ends, at the
        // corners beside rail i.
        ls[(i + 1) % 4] = 0.10;
        ls[(i + 3) % 4] = 0.46;
    }
    // Two opposite cables span the frame (0.86 m) less the end-effector diagonal (0.18 m):
    // 0.30 m each leaves them stretched.
    let lc = if mode.healthy().len() == 2 { 0.30 } else { 0.34 };
    Joints { ls, lc: [lc; 4] }
}

/// An exact equilibrium `(x0, q0)` of `mode`, with every healthy cable taut (asserted).
pub fn operating_point(robot: &Robot, mode: Mode) -> ([f64; 6], Joints) {
    let q = joints(mode);
    let x = rest_state(robot, mode, &q, [0.43, 0.43, 0.3]);
    let e = eval(robot, &x, &q, &mode.healthy().mask());
    for c in mode.healthy().iter() {
        assert!(e.tau[c.index()] > 0.05, "mode {}: cable {:?} tension {}", mode.number(), c, e.tau[c.index()]);
    }
    let cg = cable_geometry(&robot.geometry, &[x[0], x[1], x[2]], &q.ls);
    assert!(cg.lp.iter().all(|l| l.is_finite()));
    (x, q)
}

/// The modes whose linearised robot the DARE reference covers: one per motion model, and
/// the other two-cable mode.
pub const REFERENCE_MODES: [u8; 4] = [1, 2, 6, 7];

/// A linear system for the reference, as row-major nested vectors.
pub struct System {
    pub name: String,
    pub a: Vec<Vec<f64>>,
    pub b: Vec<Vec<f64>>,
    pub q: Vec<Vec<f64>>,
    pub r: Vec<Vec<f64>>,
}

fn rows<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    (0..R).map(|r| (0..C).map(|c| m[(r, c)]).collect()).collect()
}

fn diag(d: &[f64]) -> Vec<Vec<f64>> {
    (0..d.len()).map(|r| (0..d.len()).map(|c| if r == c { d[r] } else { 0.0 }).collect()).collect()
}

/// The discretised robot of `mode` at its operating point with the given weights: the
/// exact (A, B, Q, R) the LQR design solves.
pub fn robot_system(robot: &Robot, mode: Mode, w: &LqrWeights, period: f64) -> System {
    let (x0, q0) = operating_point(robot, mode);
    let (ac, bc) = rcdpr_controller::lqr::linearise(robot, mode, &x0, &q0);
    let (a, b_full) = rcdpr_controller::lqr::zoh(&ac, &bc, period);
    let cols = LqrInputs::of(mode);
    let b: Vec<Vec<f64>> = (0..6).map(|r| cols.columns().iter().map(|&c| b_full[(r, c)]).collect()).collect();
    System {
        name: format!("robot_mode{}", mode.number()),
        a: rows(&a),
        b,
        q: rows(&rcdpr_controller::lqr::state_weight(robot, mode, &q0, w)),
        r: diag(&vec![w.r; cols.columns().len()]),
    }
}

/// Small textbook systems that exercise the solver away from the robot.
pub fn textbook_systems() -> Vec<System> {
    let t: f64 = 0.1;
    vec![
        // Double integrator, exact ZOH at 10 Hz.
        System {
            name: "double_integrator".into(),
            a: vec![vec![1.0, t], vec![0.0, 1.0]],
            b: vec![vec![0.5 * t * t], vec![t]],
            q: diag(&[1.0, 0.1]),
            r: diag(&[0.01]),
        },
        // Open-loop unstable, two inputs, coupled.
        System {
            name: "unstable_3x2".into(),
            a: vec![vec![1.1, 0.2, 0.0], vec![0.0, 0.95, 0.3], vec![0.1, 0.0, 1.05]],
            b: vec![vec![1.0, 0.0], vec![0.0, 0.5], vec![0.2, 1.0]],
            q: diag(&[1.0, 2.0, 0.5]),
            r: vec![vec![1.0, 0.1], vec![0.1, 2.0]],
        },
        // Lightly damped two-mass chain driven at one end, one input, rank-1 Q
        // (position of the far mass only; detectable through the coupling).
        System {
            name: "mass_chain_rank1_q".into(),
            a: vec![
                vec![0.995, 0.099, 0.005, 0.0002],
                vec![-0.099, 0.985, 0.098, 0.005],
                vec![0.005, 0.0002, 0.995, 0.099],
                vec![0.098, 0.005, -0.198, 0.985],
            ],
            b: vec![vec![0.005], vec![0.1], vec![0.0], vec![0.0]],
            q: vec![
                vec![0.0, 0.0, 0.0, 0.0],
                vec![0.0, 0.0, 0.0, 0.0],
                vec![0.0, 0.0, 1.0, 0.0],
                vec![0.0, 0.0, 0.0, 0.0],
            ],
            r: diag(&[0.1]),
        },
        // Badly scaled 5-state system with a marginally stable integrator.
        System {
            name: "scaled_5x2".into(),
            a: vec![
                vec![1.0, 0.02, 0.0, 0.0, 0.0],
                vec![0.0, 0.9, 0.05, 0.0, 0.0],
                vec![0.0, -0.3, 0.8, 0.001, 0.0],
                vec![0.0, 0.0, 0.0, 0.99, 10.0],
                vec![0.0, 0.0, 0.0, -0.001, 0.99],
            ],
            b: vec![vec![0.0, 0.0], vec![0.01, 0.0], vec![1.0, 0.0], vec![0.0, 5.0], vec![0.0, 0.01]],
            q: diag(&[100.0, 1.0, 0.01, 1e-3, 1e3]),
            r: diag(&[1e-2, 1e2]),
        },
    ]
}
