//! Issue 3: the IMM matches an independent implementation. `filterpy`'s `IMMEstimator` on
//! a linear three-mode benchmark (6 states, `H = [I3 0]`, asymmetric Markov matrix, mode
//! switches at steps 170 and 340) — combined state, covariance and mode probabilities
//! agree to 1e-9 at every one of the 500 steps. Reference data: `reference/imm_reference.json`,
//! written by `reference/gen_imm_reference.py` (which installs filterpy in its own venv).
//! filterpy has no probability floor, so the Rust IMM runs with `prob_floor = 0`; its
//! Markov matrix `M[i, j] = P(i → j)` is Bar-Shalom's `a_ij`, passed unchanged.

use nalgebra::{SMatrix, SVector};
use rcdpr_estimator::ekf::{Matrix3, Matrix6, Vector6};
use rcdpr_estimator::{EstimatorError, Imm, ImmParams, ModeBank};
use serde::Deserialize;

type Matrix6x3 = SMatrix<f64, 6, 3>;

#[derive(Deserialize)]
struct Step {
    x: Vec<f64>,
    p: Vec<Vec<f64>>,
    mu: Vec<f64>,
}

#[derive(Deserialize)]
struct Reference {
    dt: f64,
    f: Vec<Vec<Vec<f64>>>,
    b: Vec<Vec<Vec<f64>>>,
    q: Vec<Vec<f64>>,
    r: Vec<Vec<f64>>,
    markov: Vec<Vec<f64>>,
    mu0: Vec<f64>,
    x0: Vec<f64>,
    p0: Vec<Vec<f64>>,
    truth_mode: Vec<usize>,
    u: Vec<Vec<f64>>,
    z: Vec<Vec<f64>>,
    steps: Vec<Step>,
}

fn mat<const R: usize, const C: usize>(rows: &[Vec<f64>]) -> SMatrix<f64, R, C> {
    assert_eq!(rows.len(), R);
    SMatrix::from_fn(|r, c| rows[r][c])
}

/// Discrete linear modes `x⁺ = F_j x + B_j u`.
struct LinearModes {
    f: [Matrix6; 3],
    b: [Matrix6x3; 3],
}

impl ModeBank<3> for LinearModes {
    type Input = SVector<f64, 3>;
    fn check_input(&self, _: &Self::Input) -> Result<(), EstimatorError> {
        Ok(())
    }
    fn propagate(&self, mode: usize, x: &Vector6, _dt: f64, u: &Self::Input) -> (Vector6, Matrix6) {
        (self.f[mode] * x + self.b[mode] * u, self.f[mode])
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs().max(1.0)
}

#[test]
fn imm_matches_filterpy_imm_estimator_over_500_steps() {
    let text = include_str!("reference/imm_reference.json");
    let rf: Reference = serde_json::from_str(text).expect("reference JSON");
    assert_eq!(rf.steps.len(), 500);
    let bank = LinearModes {
        f: core::array::from_fn(|j| mat::<6, 6>(&rf.f[j])),
        b: core::array::from_fn(|j| mat::<6, 3>(&rf.b[j])),
    };
    let markov: [[f64; 3]; 3] = core::array::from_fn(|i| core::array::from_fn(|j| rf.markov[i][j]));
    // filterpy's Q is the per-step covariance; ours is an intensity times dt (= 1 here).
    assert_eq!(rf.dt, 1.0);
    let params = ImmParams { markov, q: mat::<6, 6>(&rf.q), r: mat::<3, 3>(&rf.r) as Matrix3, prob_floor: 0.0 };
    let mu0 = [rf.mu0[0], rf.mu0[1], rf.mu0[2]];
    let mut imm = Imm::new(bank, params, Vector6::from_column_slice(&rf.x0), mat::<6, 6>(&rf.p0), mu0).expect("imm");
    let mut worst = [0.0f64; 3];
    let mut mode_hits = 0;
    for (k, st) in rf.steps.iter().enumerate() {
        let u = SVector::<f64, 3>::from_column_slice(&rf.u[k]);
        imm.step(rf.dt, &[rf.z[k][0], rf.z[k][1], rf.z[k][2]], &u).expect("step");
        for i in 0..6 {
            assert!(close(imm.x()[i], st.x[i]), "step {k}: x[{i}] {} vs filterpy {}", imm.x()[i], st.x[i]);
            worst[0] = worst[0].max((imm.x()[i] - st.x[i]).abs());
            for j in 0..6 {
                assert!(
                    close(imm.p()[(i, j)], st.p[i][j]),
                    "step {k}: P[{i}][{j}] {} vs {}",
                    imm.p()[(i, j)],
                    st.p[i][j]
                );
                worst[1] = worst[1].max((imm.p()[(i, j)] - st.p[i][j]).abs());
            }
        }
        for j in 0..3 {
            assert!(
                (imm.weights()[j] - st.mu[j]).abs() <= 1e-9,
                "step {k}: mu[{j}] {} vs {}",
                imm.weights()[j],
                st.mu[j]
            );
            worst[2] = worst[2].max((imm.weights()[j] - st.mu[j]).abs());
        }
        if imm.most_probable() == rf.truth_mode[k] {
            mode_hits += 1;
        }
    }
    println!(
        "worst |Δx| {:.1e}, |ΔP| {:.1e}, |Δμ| {:.1e}; true mode most probable {mode_hits}/500",
        worst[0], worst[1], worst[2]
    );
    // The benchmark is informative: the probabilities really move with the true mode.
    assert!(mode_hits > 300, "benchmark does not discriminate its modes ({mode_hits}/500)");
}
