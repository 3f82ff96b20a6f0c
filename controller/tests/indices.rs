//! κ (eq. 18, the §5.2.1 null-space recipe) and λ (eq. 17): hand-computed values on
//! explicit cable directions and at a symmetric robot pose; κ = 0 where no one-signed null
//! vector exists; 0 ≤ λ, κ ≤ 1 on random poses; κ > 0 exactly where the tension QP is
//! feasible.

use rcdpr_controller::indices::{manipulability_of, wrench_quality_of};
use rcdpr_controller::{manipulability, tension_distribution, wrench_quality};
use rcdpr_plant::{Cable, CableSet, Geometry};

const S2: f64 = core::f64::consts::SQRT_2;

mod common {
    pub mod splitmix;
}
use common::splitmix::uniform;

fn set(cables: &[Cable]) -> CableSet {
    cables.iter().fold(CableSet::EMPTY, |s, c| s.with(*c))
}

#[test]
fn hand_computed_values_on_explicit_directions() {
    // Three cables 120° apart: null vector (1, 1, 1) → κ = 1; J Jᵀ = 3/2 I → λ = 1.
    let c = (3.0_f64).sqrt() / 2.0;
    let tri = [[1.0, 0.0], [-0.5, c], [-0.5, -c]];
    assert!((wrench_quality_of(&tri) - 1.0).abs() < 1e-12);
    assert!((manipulability_of(&tri) - 1.0).abs() < 1e-12);
    // (1,0), (0,1), (−1,−1)/√2: a + c/√2·(−1) = 0, b − c/√2 = 0 → n ∝ (1, 1, √2): κ = 1/√2.
    let right = [[1.0, 0.0], [0.0, 1.0], [-1.0 / S2, -1.0 / S2]];
    assert!((wrench_quality_of(&right) - 1.0 / S2).abs() < 1e-12);
    // J Jᵀ = [[3/2, 1/2], [1/2, 3/2]] → eigenvalues 2 and 1 → λ = 1/√2.
    assert!((manipulability_of(&right) - 1.0 / S2).abs() < 1e-12);
    // Four axis-aligned cables: each 3-subset has null vector (1, 0, 1)/√2 on the opposed
    // pair; z = (2, 2, 2, 2)/√2 → κ = 1; J Jᵀ = 2I → λ = 1.
    let cross = [[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]];
    assert!((wrench_quality_of(&cross) - 1.0).abs() < 1e-12);
    assert!((manipulability_of(&cross) - 1.0).abs() < 1e-12);
    // (1,0), (0,1), (−1,−1)/√2, (−1,0): subsets without column 1 → mixed signs (dropped);
    // without 2 and without 3 → (1,0,0,1)/√2 each; without 4 → (1,1,√2,0)/2.
    // z = (√2 + ½, ½, √2/2, √2) → κ = ½ / (√2 + ½).
    let four = [[1.0, 0.0], [0.0, 1.0], [-1.0 / S2, -1.0 / S2], [-1.0, 0.0]];
    assert!((wrench_quality_of(&four) - 0.5 / (S2 + 0.5)).abs() < 1e-12, "{}", wrench_quality_of(&four));
    // λ: J Jᵀ = [[5/2, 1/2], [1/2, 3/2]] → eigenvalues 2 ± √(1/2) → λ = √((2 − √½)/(2 + √½)).
    let expect = ((2.0 - 0.5_f64.sqrt()) / (2.0 + 0.5_f64.sqrt())).sqrt();
    assert!((manipulability_of(&four) - expect).abs() < 1e-12);
    // Unequal lengths matter for λ only: (1, 0), (0, 2) → λ = ½.
    assert!((manipulability_of(&[[1.0, 0.0], [0.0, 2.0]]) - 0.5).abs() < 1e-12);
    // Two cables (our definition): opposed → 1, perpendicular → 0, 135° apart → cos 45°.
    assert_eq!(wrench_quality_of(&[[1.0, 0.0], [-1.0, 0.0]]), 1.0);
    assert_eq!(wrench_quality_of(&[[1.0, 0.0], [0.0, 1.0]]), 0.0);
    assert!((wrench_quality_of(&[[1.0, 0.0], [-1.0 / S2, 1.0 / S2]]) - 1.0 / S2).abs() < 1e-12);
    assert_eq!(manipulability_of(&[[1.0, 0.0], [-1.0, 0.0]]), 0.0);
}

#[test]
fn kappa_is_zero_without_a_one_signed_null_vector() {
    // All three pull into one half-plane: the null vector has mixed signs.
    assert_eq!(wrench_quality_of(&[[1.0, 0.0], [S2 / 2.0, S2 / 2.0], [0.0, 1.0]]), 0.0);
    // Two opposed and one perpendicular: the only null vector is (1, 0, 1): two non-zero
    // elements < n + 1 = 3.
    assert_eq!(wrench_quality_of(&[[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]]), 0.0);
    // Four cables with nothing pulling down: z has only the two horizontal cables.
    assert_eq!(wrench_quality_of(&[[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.3, 0.9539392014169456]]), 0.0);
}

#[test]
fn symmetric_robot_pose_by_hand() {
    // End-effector at the centre, φ = 0; sliders chosen so each cable is axis-aligned:
    // A's attachment (0.35, 0.39) → anchor (0.35, 0): l_sA = 0.2; B (0.51, 0.39) →
    // (0.86, 0.39): l_sB = 0.24; C (0.51, 0.47) → (0.51, 0.86): l_sC = 0.2; D (0.35, 0.47)
    // → (0, 0.47): l_sD = 0.24.
    let g = Geometry::default();
    let pose = [0.43, 0.43, 0.0];
    let ls = [0.2, 0.24, 0.2, 0.24];
    assert!((wrench_quality(&g, &pose, &ls, CableSet::ALL) - 1.0).abs() < 1e-12);
    assert!((manipulability(&g, &pose, &ls, CableSet::ALL) - 1.0).abs() < 1e-12);
    // Mode 2 (A failed): C pulls up and nothing down → κ = 0; J Jᵀ = diag(2, 1) → λ = 1/√2.
    let bcd = set(&[Cable::B, Cable::C, Cable::D]);
    assert_eq!(wrench_quality(&g, &pose, &ls, bcd), 0.0);
    assert!((manipulability(&g, &pose, &ls, bcd) - 1.0 / S2).abs() < 1e-12);
    // Two opposed cables (mode 7, A and C): κ = 1, λ = 0.
    let ac = set(&[Cable::A, Cable::C]);
    assert!((wrench_quality(&g, &pose, &ls, ac) - 1.0).abs() < 1e-12);
    assert!(manipulability(&g, &pose, &ls, ac).abs() < 1e-12);
    // Shifted 2 cm right with l_sA, l_sC following (0.22, 0.18): A and C are still
    // vertical and opposed → κ = 1 for the pair.
    let pose2 = [0.45, 0.43, 0.0];
    let ls2 = [0.22, 0.24, 0.18, 0.24];
    assert!((wrench_quality(&g, &pose2, &ls2, ac) - 1.0).abs() < 1e-12);
}

#[test]
fn indices_stay_in_unit_interval_and_kappa_matches_qp_feasibility() {
    let g = Geometry::default();
    let subsets: Vec<CableSet> = (1u8..16).map(CableSet).filter(|s| s.len() >= 2).collect();
    let mut st = 11u64;
    let (mut feasible, mut infeasible) = (0, 0);
    for _ in 0..3000 {
        let pose = [0.2 + 0.46 * uniform(&mut st), 0.2 + 0.46 * uniform(&mut st), -1.0 + 2.5 * uniform(&mut st)];
        let ls = [0.0; 4].map(|_| 0.56 * uniform(&mut st));
        for &s in &subsets {
            let l = manipulability(&g, &pose, &ls, s);
            let k = wrench_quality(&g, &pose, &ls, s);
            assert!((0.0..=1.0).contains(&l), "λ = {l}");
            assert!((0.0..=1.0).contains(&k), "κ = {k}");
            if s.len() >= 3 {
                // κ > 0 ⇔ a tension set τ ≥ τ_min balancing the force exists.
                let qp = tension_distribution(&g, &pose, &ls, s, 0.5);
                assert_eq!(k > 0.0, qp.is_ok(), "κ = {k}, QP {qp:?} at {pose:?} {ls:?} {s:?}");
                if qp.is_ok() { feasible += 1 } else { infeasible += 1 }
            }
        }
    }
    // Both branches were really exercised.
    assert!(feasible > 1000 && infeasible > 1000, "{feasible} feasible, {infeasible} infeasible");
}
