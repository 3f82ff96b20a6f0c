//! Tension distribution, eq. (21), with Clarabel: at random feasible poses the force
//! balance holds to 1e-8 N, `τ ≥ τ_min − 1e-8`, the KKT conditions hold, and the solution
//! equals the closed-form solution of the equality-constrained problem with the optimal
//! active set fixed (found by enumerating every active set, independently of the solver).
//!
//! Why not "no bound active": with `J_f τ = 0` the unconstrained minimum-norm solution is
//! `τ = 0`, so for `τ_min > 0` at least one bound is always active at the optimum. The
//! meaningful closed form is the one with the active set fixed:
//! `τ_A = τ_min`, `τ_F = J_Fᵀ (J_F J_Fᵀ)⁻¹ (−J_A τ_min)`.
//!
//! Also: an infeasible pose is an error, never a panic; two cables get `τ_min` each; the
//! winch set-points of eq. (22) invert the tension law (exactly, or with the stiffness
//! approximation's known error).

use rcdpr_controller::indices::force_columns;
use rcdpr_controller::tension::kkt_with_active_set;
use rcdpr_controller::{
    TensionError, tension_distribution, winch_setpoints_approx, winch_setpoints_exact, wrench_quality,
};
use rcdpr_plant::{Cable, CableSet, Geometry, cable_geometry};

const TAU_MIN: f64 = 0.5;

mod common {
    pub mod splitmix;
}
use common::splitmix::uniform;

/// The KKT point among all active sets (unique: the QP is strictly convex).
fn brute_force(cols: &[[f64; 2]]) -> Option<Vec<f64>> {
    let m = cols.len();
    let mut found: Option<Vec<f64>> = None;
    for active in 0u8..(1 << m) {
        let Some(s) = kkt_with_active_set(cols, TAU_MIN, active) else { continue };
        let ok = (0..m).all(|j| if active & (1 << j) != 0 { s.mu[j] >= -1e-12 } else { s.tau[j] >= TAU_MIN - 1e-12 });
        if ok {
            let tau = s.tau[..m].to_vec();
            if let Some(f) = &found {
                assert!(f.iter().zip(&tau).all(|(a, b)| (a - b).abs() < 1e-9), "two KKT points {f:?} {tau:?}");
            }
            found = Some(tau);
        }
    }
    found
}

#[test]
fn random_feasible_poses_satisfy_balance_bounds_kkt_and_the_closed_form() {
    let g = Geometry::default();
    let sets = [
        CableSet::ALL,
        CableSet::ALL.complement().with(Cable::B).with(Cable::C).with(Cable::D),
        CableSet::EMPTY.with(Cable::A).with(Cable::C).with(Cable::D),
        CableSet::EMPTY.with(Cable::A).with(Cable::B).with(Cable::D),
        CableSet::EMPTY.with(Cable::A).with(Cable::B).with(Cable::C),
    ];
    let mut st = 3u64;
    let mut checked = [0usize; 5];
    let mut polished = 0;
    let mut worst = (0.0_f64, 0.0_f64);
    while checked.iter().any(|&c| c < 60) {
        let pose = [0.25 + 0.36 * uniform(&mut st), 0.25 + 0.36 * uniform(&mut st), -0.5 + 1.6 * uniform(&mut st)];
        let ls = [0.0; 4].map(|_| 0.56 * uniform(&mut st));
        for (si, &s) in sets.iter().enumerate() {
            if checked[si] >= 60 || wrench_quality(&g, &pose, &ls, s) == 0.0 {
                continue;
            }
            let sol = tension_distribution(&g, &pose, &ls, s, TAU_MIN).expect("feasible pose");
            let (cols, m) = force_columns(&g, &pose, &ls, s);
            let cables: Vec<usize> = s.iter().map(|c| c.index()).collect();
            let tau: Vec<f64> = cables.iter().map(|&i| sol.tau[i]).collect();
            let mu: Vec<f64> = cables.iter().map(|&i| sol.mu[i]).collect();
            // Force balance.
            let f = (0..m).fold([0.0, 0.0], |f, j| [f[0] + cols[j][0] * tau[j], f[1] + cols[j][1] * tau[j]]);
            let fb = f[0].hypot(f[1]);
            assert!(fb <= 1e-8, "force balance {fb:e}");
            worst.0 = worst.0.max(fb);
            // Bounds, dual feasibility, complementarity, stationarity 2τ = J_fᵀν + μ.
            for j in 0..m {
                assert!(tau[j] >= TAU_MIN - 1e-8, "τ = {}", tau[j]);
                assert!(mu[j] >= 0.0, "μ = {}", mu[j]);
                assert!((mu[j] * (tau[j] - TAU_MIN)).abs() <= 1e-8, "complementarity {}", mu[j] * (tau[j] - TAU_MIN));
                let st_res = 2.0 * tau[j] - (cols[j][0] * sol.nu[0] + cols[j][1] * sol.nu[1]) - mu[j];
                assert!(st_res.abs() <= 1e-7, "stationarity {st_res:e}");
                worst.1 = worst.1.max(st_res.abs());
            }
            // Failed cables carry nothing.
            for c in s.complement().iter() {
                assert_eq!(sol.tau[c.index()], 0.0);
            }
            // The closed form with the optimal active set, found independently.
            let bf = brute_force(&cols[..m]).expect("a feasible QP has a KKT point");
            for j in 0..m {
                assert!((bf[j] - tau[j]).abs() <= 1e-7, "closed form {bf:?} vs solver {tau:?}");
            }
            // Three cables: τ is the positive null vector scaled to min τ = τ_min.
            if m == 3 {
                let (a, b, c) = (cols[0], cols[1], cols[2]);
                let n = [b[0] * c[1] - c[0] * b[1], c[0] * a[1] - a[0] * c[1], a[0] * b[1] - b[0] * a[1]];
                let sgn = n[0].signum();
                let lo = n.iter().map(|v| v * sgn).fold(f64::INFINITY, f64::min);
                for j in 0..3 {
                    assert!((n[j] * sgn / lo * TAU_MIN - tau[j]).abs() <= 1e-7);
                }
            }
            polished += sol.polished as usize;
            checked[si] += 1;
        }
    }
    println!("worst force balance {:e} N, worst stationarity {:e}; {polished} of 300 polished", worst.0, worst.1);
}

#[test]
fn an_infeasible_pose_is_an_error_not_a_panic() {
    let g = Geometry::default();
    // Axis-aligned cables at the centre, A failed: C pulls up and nothing down.
    let pose = [0.43, 0.43, 0.0];
    let ls = [0.2, 0.24, 0.2, 0.24];
    let bcd = CableSet::EMPTY.with(Cable::B).with(Cable::C).with(Cable::D);
    // Tilt B and D upward a little (anchors above the attachments): strictly infeasible.
    let ls_up = [0.2, 0.3, 0.2, 0.18];
    for l in [ls, ls_up] {
        match tension_distribution(&g, &pose, &l, bcd, TAU_MIN) {
            Err(TensionError::NotSolved { status }) => assert!(status.contains("Infeasible"), "{status}"),
            other => panic!("expected an infeasibility error, got {other:?}"),
        }
    }
    assert!(matches!(
        tension_distribution(&g, &pose, &ls, CableSet::EMPTY.with(Cable::A), TAU_MIN),
        Err(TensionError::CableCount(1))
    ));
}

#[test]
fn two_cables_get_tau_min_each() {
    let g = Geometry::default();
    let ac = CableSet::EMPTY.with(Cable::A).with(Cable::C);
    let sol = tension_distribution(&g, &[0.43, 0.43, 0.0], &[0.2, 0.24, 0.2, 0.24], ac, TAU_MIN).unwrap();
    assert_eq!(sol.tau, [TAU_MIN, 0.0, TAU_MIN, 0.0]);
}

#[test]
fn winch_setpoints_invert_the_tension_law() {
    let g = Geometry::default();
    let k0 = 5.0;
    let lp = cable_geometry(&g, &[0.41, 0.47, 0.3], &[0.1, 0.2, 0.3, 0.4]).lp;
    let tau = [0.5, 0.7, 1.3, 2.0];
    let exact = winch_setpoints_exact(&lp, &tau, k0);
    let approx = winch_setpoints_approx(&lp, &tau, k0);
    for i in 0..4 {
        // The plant's free-length law τ = (k0 / l_c)(l_p − l_c).
        let t_exact = k0 / exact[i] * (lp[i] - exact[i]);
        assert!((t_exact - tau[i]).abs() < 1e-12, "{t_exact} vs {}", tau[i]);
        // The approximation's tension is τ / (1 − τ/k0): 11 % high at τ_min.
        let t_approx = k0 / approx[i] * (lp[i] - approx[i]);
        assert!((t_approx - tau[i] / (1.0 - tau[i] / k0)).abs() < 1e-12);
        // And it solves τ = (k0 / l_p)(l_p − l_c), the controller's model.
        assert!((k0 / lp[i] * (lp[i] - approx[i]) - tau[i]).abs() < 1e-12);
    }
}
