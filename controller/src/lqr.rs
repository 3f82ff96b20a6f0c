//! The bank of LQRs (§5.4, eq. 25–27): one per working mode, each linearised about that
//! mode's operating point `(x0_n, q0_n)` from the feedforward bank.
//!
//! Per mode: `A_c = ∂f/∂x`, `B_c = ∂f/∂q` of the plant crate's generic dynamics with the
//! mode's static stiffness (failed cables `k = 0`, §3.3), exact by dual numbers (eq. 25);
//! exact zero-order-hold discretisation at the LQR period; the DARE by doubling
//! ([`crate::riccati`]); the *discrete* gain `K = (R + BᵀXB)⁻¹BᵀXA`; and the command
//! `q_n = q0_n − K_n (x̂ − x0_n)` (eq. 27).
//!
//! With `q_integral > 0` in the mode's weights (ours) the design is an LQI: the state is
//! augmented by `z = ∫ (p̂ − p_ref) dt` (`z_{k+1} = z_k + T e_k`), the DARE is solved on
//! the eight states, and the command gains `− K_i z`. [`Lqr::tick`] keeps `z`, held at zero
//! while the position error exceeds the reset distance.
//!
//! Inputs (§5.4): with four or three cables only the winches of the healthy cables
//! (`l_c`); with two cables the sliders of the healthy cables too, to damp motion across
//! the cable line. The gain is stored as an 8×6 matrix over the whole joint vector
//! `[l_s, l_c]` with zero rows for joints the mode does not use, so a 50 Hz tick is one
//! small matrix–vector product per mode.
//!
//! Gains are recomputed only when the feedforward moves an operating point (2 Hz), never
//! per 50 Hz tick; a failed design keeps the previous gain and reports why. Where the
//! confirmed weights of a motion model differ from its weights
//! ([`crate::ConfirmedWeightSet`]) a second gain is designed at the same point, and each
//! tick says which of the two a mode applies.

use nalgebra::{SMatrix, SVector};
use rcdpr_plant::{Joints, Mode, MotionModel, N_CABLES, N_MODES, Robot, jacobian_q, jacobian_x};

use crate::config::{ConfirmedWeightSet, LqrWeightSet, LqrWeights};
use crate::redundancy::two_cable_line;
use crate::riccati::{RiccatiError, SdaOptions, discrete_gain, solve_dare, spectral_radius};

/// `6 × 6` state matrix.
pub type StateMatrix = SMatrix<f64, 6, 6>;
/// `6 × 8` input matrix over the whole joint vector `[l_s, l_c]`.
pub type InputMatrix = SMatrix<f64, 6, 8>;
/// `8 × 6` gain over the whole joint vector (zero rows for unused joints).
pub type GainMatrix = SMatrix<f64, 8, 6>;

/// Why an LQR could not be (re)designed. The previous gain stays in force.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LqrError {
    /// The operating point holds NaN/∞ or a non-positive winch payout.
    #[error("mode {mode}: invalid operating point ({why})")]
    InvalidOperatingPoint {
        /// Mode number 1..=7.
        mode: u8,
        /// What is wrong.
        why: &'static str,
    },
    /// The feedforward flagged its target invalid (e.g. an infeasible pose).
    #[error("mode {mode}: the feedforward target is invalid")]
    InvalidTarget {
        /// Mode number 1..=7.
        mode: u8,
    },
    /// The linearisation or its discretisation is not finite.
    #[error("mode {mode}: non-finite linearisation")]
    NonFiniteModel {
        /// Mode number 1..=7.
        mode: u8,
    },
    /// The Riccati solve or the gain failed.
    #[error("mode {mode}: {source}")]
    Riccati {
        /// Mode number 1..=7.
        mode: u8,
        /// The solver's reason.
        source: RiccatiError,
    },
    /// The designed closed loop `A − BK` is not stable (should not happen for a
    /// stabilising DARE solution; kept as a guard against ill-conditioned cases).
    #[error("mode {mode}: closed-loop spectral radius {rho} ≥ 1")]
    Unstable {
        /// Mode number 1..=7.
        mode: u8,
        /// `ρ(A − BK)`.
        rho: f64,
    },
}

/// Which joints an LQR may correct (§5.4), as indices into `[l_s, l_c]` (0..4 sliders,
/// 4..8 winches), in increasing order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LqrInputs {
    cols: [usize; 8],
    len: usize,
}

impl LqrInputs {
    /// The inputs of `mode`: winches of the healthy cables; with two cables their sliders
    /// too.
    pub fn of(mode: Mode) -> Self {
        let healthy = mode.healthy();
        let mut cols = [0; 8];
        let mut len = 0;
        if mode.motion_model() == MotionModel::TwoCables {
            for i in (0..N_CABLES).filter(|&i| healthy.contains_index(i)) {
                cols[len] = i;
                len += 1;
            }
        }
        for i in (0..N_CABLES).filter(|&i| healthy.contains_index(i)) {
            cols[len] = N_CABLES + i;
            len += 1;
        }
        Self { cols, len }
    }

    /// The joint indices.
    pub fn columns(&self) -> &[usize] {
        &self.cols[..self.len]
    }
}

/// The continuous linearisation of eq. (25) at `(x0, q0)` with the mode's static
/// stiffness: `(A_c, B_c) = (∂f/∂x, ∂f/∂q)`, exact (dual numbers).
pub fn linearise(robot: &Robot, mode: Mode, x0: &[f64; 6], q0: &Joints) -> (StateMatrix, InputMatrix) {
    let scale = mode.healthy().mask();
    let jx = jacobian_x(robot, x0, q0, &scale);
    let jq = jacobian_q(robot, x0, q0, &scale);
    (StateMatrix::from_fn(|r, c| jx[r][c]), InputMatrix::from_fn(|r, c| jq[r][c]))
}

/// Exact zero-order-hold discretisation over `period`:
/// `exp([[A_c, B_c], [0, 0]] T) = [[A_d, B_d], [0, I]]`, i.e. `A_d = e^{A_c T}`,
/// `B_d = ∫₀ᵀ e^{A_c s} ds B_c` (scaling-and-squaring Padé exponential of nalgebra).
pub fn zoh(a_c: &StateMatrix, b_c: &InputMatrix, period: f64) -> (StateMatrix, InputMatrix) {
    let mut aug = SMatrix::<f64, 14, 14>::zeros();
    aug.fixed_view_mut::<6, 6>(0, 0).copy_from(&(a_c * period));
    aug.fixed_view_mut::<6, 8>(0, 6).copy_from(&(b_c * period));
    let e = aug.exp();
    (e.fixed_view::<6, 6>(0, 0).into_owned(), e.fixed_view::<6, 8>(0, 6).into_owned())
}

/// A designed LQR for one mode at one operating point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LqrDesign {
    /// Discrete `A_d`.
    pub a: StateMatrix,
    /// Discrete `B_d` over all eight joints (the design uses only [`LqrInputs`]).
    pub b: InputMatrix,
    /// The DARE solution `X` (with integral action: its block over `δx`).
    pub x: StateMatrix,
    /// The gain over all eight joints, zero rows for unused ones: `δq = −K δx − K_i z`.
    pub k: GainMatrix,
    /// The gain on the position-error integral `z` (zero without integral action).
    pub k_i: IntegralGain,
    /// Doublings the Riccati solve took.
    pub iterations: usize,
    /// `ρ(A_d − B_d K)` (< 1), of the augmented loop with integral action.
    pub spectral_radius: f64,
}

/// `8 × 2` gain on the position-error integral `z` (zero without integral action).
pub type IntegralGain = SMatrix<f64, 8, 2>;

/// The solved design: `X` over `δx`, the gains on `δx` and on `z`, the doublings taken
/// and the closed-loop spectral radius.
struct Solved {
    x: StateMatrix,
    k: GainMatrix,
    k_i: IntegralGain,
    iterations: usize,
    rho: f64,
}

/// The state weight `Q` of eq. (26) for `mode` at joints `q0`.
///
/// With four or three cables `Q = diag(q_diag)`. With two cables the position and
/// velocity entries are read in the frame of the cable line (ours): `q_diag[0]`, `[3]`
/// along the line from one healthy anchor to the other, `q_diag[1]`, `[4]` across it —
/// the block is `q_across I + (q_along − q_across) u uᵀ`. Along the line the winches move
/// the end-effector within their 10 ms lag; across it only the sliders do, slowly and at
/// most at their speed limit, so the two directions want different weights whatever way
/// the line lies (modes 6 and 7 have it about horizontal and vertical). Equal entries give
/// exactly `diag(q_diag)` in either case.
pub fn state_weight(robot: &Robot, mode: Mode, q0: &Joints, w: &LqrWeights) -> StateMatrix {
    let mut q = StateMatrix::from_diagonal(&SVector::<f64, 6>::from(w.q_diag));
    if mode.motion_model() != MotionModel::TwoCables {
        return q;
    }
    let Some(line) = two_cable_line(&robot.geometry, &q0.ls, mode.healthy(), 0.0) else { return q };
    let u = line.direction;
    if !(u[0].is_finite() && u[1].is_finite()) {
        return q;
    }
    for (along, across) in [(0, 1), (3, 4)] {
        let (qa, qc) = (w.q_diag[along], w.q_diag[across]);
        for r in 0..2 {
            for c in 0..2 {
                let eye = if r == c { qc } else { 0.0 };
                q[(along + r, along + c)] = eye + (qa - qc) * u[r] * u[c];
            }
        }
    }
    q
}

fn design_m<const M: usize>(
    a: &StateMatrix,
    b_full: &InputMatrix,
    cols: &[usize],
    q: &StateMatrix,
    w: &LqrWeights,
    period: f64,
) -> Result<Solved, RiccatiError> {
    let b = SMatrix::<f64, 6, M>::from_fn(|r, c| b_full[(r, cols[c])]);
    let r = SMatrix::<f64, M, M>::identity() * w.r;
    // The gains over the mode's inputs, spread over all eight joints (zero rows elsewhere).
    let scatter = |k: &SMatrix<f64, M, 6>, k_i: &SMatrix<f64, M, 2>| {
        let mut k_full = GainMatrix::zeros();
        let mut ki_full = IntegralGain::zeros();
        for (c, &j) in cols.iter().enumerate() {
            k_full.row_mut(j).copy_from(&k.row(c));
            ki_full.row_mut(j).copy_from(&k_i.row(c));
        }
        (k_full, ki_full)
    };
    if w.q_integral == 0.0 {
        let sol = solve_dare(a, &b, q, &r, &SdaOptions::default())?;
        let k = discrete_gain(a, &b, &r, &sol.x)?;
        let (k_full, ki_full) = scatter(&k, &SMatrix::zeros());
        let rho = spectral_radius(&(a - b * k));
        return Ok(Solved { x: sol.x, k: k_full, k_i: ki_full, iterations: sol.iterations, rho });
    }
    // LQI: z_{k+1} = z_k + T (p_k − p_ref), p = the first two states.
    let mut a8 = SMatrix::<f64, 8, 8>::identity();
    a8.fixed_view_mut::<6, 6>(0, 0).copy_from(a);
    a8[(6, 0)] = period;
    a8[(7, 1)] = period;
    let mut b8 = SMatrix::<f64, 8, M>::zeros();
    b8.fixed_view_mut::<6, M>(0, 0).copy_from(&b);
    let mut q8 = SMatrix::<f64, 8, 8>::zeros();
    q8.fixed_view_mut::<6, 6>(0, 0).copy_from(q);
    q8[(6, 6)] = w.q_integral;
    q8[(7, 7)] = w.q_integral;
    let sol = solve_dare(&a8, &b8, &q8, &r, &SdaOptions::default())?;
    let k8 = discrete_gain(&a8, &b8, &r, &sol.x)?;
    let k: SMatrix<f64, M, 6> = k8.fixed_view::<M, 6>(0, 0).into_owned();
    let k_i: SMatrix<f64, M, 2> = k8.fixed_view::<M, 2>(0, 6).into_owned();
    let (k_full, ki_full) = scatter(&k, &k_i);
    let rho = spectral_radius(&(a8 - b8 * k8));
    Ok(Solved {
        x: sol.x.fixed_view::<6, 6>(0, 0).into_owned(),
        k: k_full,
        k_i: ki_full,
        iterations: sol.iterations,
        rho,
    })
}

/// Check an operating point before linearising about it.
pub fn check_operating_point(mode: Mode, x0: &[f64; 6], q0: &Joints) -> Result<(), LqrError> {
    let bad = |why| Err(LqrError::InvalidOperatingPoint { mode: mode.number(), why });
    if !x0.iter().all(|v| v.is_finite()) {
        return bad("x0 not finite");
    }
    if !q0.to_array().iter().all(|v| v.is_finite()) {
        return bad("q0 not finite");
    }
    if mode.healthy().iter().any(|c| q0.lc[c.index()] <= 0.0) {
        return bad("non-positive winch payout");
    }
    Ok(())
}

/// Design the LQR of `mode` at `(x0, q0)`: linearise (eq. 25), discretise at `period`,
/// solve the DARE for the mode's inputs and weights, and form the discrete gain (eq. 27).
pub fn design(
    robot: &Robot,
    mode: Mode,
    x0: &[f64; 6],
    q0: &Joints,
    weights: &LqrWeights,
    period: f64,
) -> Result<LqrDesign, LqrError> {
    let (a, b) = discretise(robot, mode, x0, q0, period)?;
    design_discrete(mode, a, b, &state_weight(robot, mode, q0, weights), weights, period)
}

/// The mode's model at `(x0, q0)`, linearised (eq. 25) and discretised at `period`.
fn discretise(
    robot: &Robot,
    mode: Mode,
    x0: &[f64; 6],
    q0: &Joints,
    period: f64,
) -> Result<(StateMatrix, InputMatrix), LqrError> {
    check_operating_point(mode, x0, q0)?;
    let (a_c, b_c) = linearise(robot, mode, x0, q0);
    let (a, b) = zoh(&a_c, &b_c, period);
    if !(a.iter().chain(b.iter()).all(|v| v.is_finite())) {
        return Err(LqrError::NonFiniteModel { mode: mode.number() });
    }
    Ok((a, b))
}

/// The DARE and gain of `weights` on the discrete model `(a, b)` of `mode`.
fn design_discrete(
    mode: Mode,
    a: StateMatrix,
    b: InputMatrix,
    q: &StateMatrix,
    weights: &LqrWeights,
    period: f64,
) -> Result<LqrDesign, LqrError> {
    let n = mode.number();
    let inputs = LqrInputs::of(mode);
    let cols = inputs.columns();
    // `LqrInputs::of`: four cables → four winches, three → three winches, two → two
    // sliders and two winches; so a working mode has three or four inputs, never another
    // number (the match over `usize` still needs its catch-all).
    let res = match cols.len() {
        3 => design_m::<3>(&a, &b, cols, q, weights, period),
        4 => design_m::<4>(&a, &b, cols, q, weights, period),
        n => unreachable!("a working mode has 3 or 4 LQR inputs, not {n}"),
    };
    let Solved { x, k, k_i, iterations, rho } = res.map_err(|source| LqrError::Riccati { mode: n, source })?;
    // NaN-safe: a non-finite radius is rejected too.
    if rho.is_nan() || rho >= 1.0 {
        return Err(LqrError::Unstable { mode: n, rho });
    }
    Ok(LqrDesign { a, b, x, k, k_i, iterations, spectral_radius: rho })
}

/// What one operating-point update did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GainUpdate {
    /// The operating point did not move: the cached gain stands.
    Unchanged,
    /// The gain was recomputed at the new operating point.
    Recomputed,
}

/// The LQR of one mode: its operating point and cached gain.
#[derive(Clone, Debug, PartialEq)]
pub struct Lqr {
    mode: Mode,
    x0: [f64; 6],
    q0: Joints,
    k: GainMatrix,
    k_i: IntegralGain,
    /// The gains of the confirmed weights, where they differ from the weights.
    confirmed: Option<(GainMatrix, IntegralGain)>,
    /// `z = ∫ (p̂ − p_ref) dt`, m·s (stays zero without integral action).
    z: [f64; 2],
    design: Option<LqrDesign>,
    has_target: bool,
    designs: u64,
    last_error: Option<LqrError>,
}

impl Lqr {
    /// An LQR for `mode` with no operating point yet (commands nothing until it has one).
    pub fn new(mode: Mode) -> Self {
        Self {
            mode,
            x0: [0.0; 6],
            q0: Joints { ls: [0.0; 4], lc: [0.0; 4] },
            k: GainMatrix::zeros(),
            k_i: IntegralGain::zeros(),
            confirmed: None,
            z: [0.0; 2],
            design: None,
            has_target: false,
            designs: 0,
            last_error: None,
        }
    }

    /// Move the operating point to `(x0, q0)`. The gain is recomputed only if the point
    /// moved: `x0` or a joint of a healthy cable changed (a failed cable's joints do not
    /// enter the mode's model, so they are taken over without a new design). On a failed
    /// design the new operating point is still taken (it is the feedforward's best
    /// knowledge) and the previous gain kept; the error is returned and remembered. With
    /// `confirmed` weights different from `weights` their gain is designed too (and kept
    /// likewise when its design fails).
    pub fn set_operating_point(
        &mut self,
        robot: &Robot,
        weights: &LqrWeights,
        confirmed: &LqrWeights,
        period: f64,
        x0: &[f64; 6],
        q0: &Joints,
    ) -> Result<GainUpdate, LqrError> {
        if let Err(e) = check_operating_point(self.mode, x0, q0) {
            self.last_error = Some(e.clone());
            return Err(e);
        }
        let healthy = self.mode.healthy();
        let same_joints = healthy.iter().all(|c| {
            let i = c.index();
            q0.ls[i] == self.q0.ls[i] && q0.lc[i] == self.q0.lc[i]
        });
        let moved = !(self.has_target && *x0 == self.x0 && same_joints);
        self.x0 = *x0;
        self.q0 = *q0;
        self.has_target = true;
        if !moved && self.design.is_some() {
            return Ok(GainUpdate::Unchanged);
        }
        // One linearisation for both designs.
        let (a, b) = match discretise(robot, self.mode, x0, q0, period) {
            Ok(ab) => ab,
            Err(e) => {
                self.last_error = Some(e.clone());
                return Err(e);
            }
        };
        let res =
            design_discrete(self.mode, a, b, &state_weight(robot, self.mode, q0, weights), weights, period).map(|d| {
                self.k = d.k;
                self.k_i = d.k_i;
                self.design = Some(d);
            });
        let res_confirmed = if confirmed == weights {
            self.confirmed = None;
            Ok(())
        } else {
            let q = state_weight(robot, self.mode, q0, confirmed);
            design_discrete(self.mode, a, b, &q, confirmed, period).map(|d| self.confirmed = Some((d.k, d.k_i)))
        };
        match res.and(res_confirmed) {
            Ok(()) => {
                self.designs += 1;
                self.last_error = None;
                Ok(GainUpdate::Recomputed)
            }
            Err(e) => {
                self.last_error = Some(e.clone());
                Err(e)
            }
        }
    }

    /// Record that the feedforward target of this mode was invalid (keeps everything).
    pub fn reject_target(&mut self) -> LqrError {
        let e = LqrError::InvalidTarget { mode: self.mode.number() };
        self.last_error = Some(e.clone());
        e
    }

    /// `q_n = q0_n − K_n (x̂ − x0_n)` (eq. 27). Before any operating point is set this is
    /// `None`.
    pub fn command(&self, x_hat: &[f64; 6]) -> Option<Joints> {
        self.command_about(x_hat, &self.x0, &self.q0, false)
    }

    /// `q_ref − K_n (x̂ − x_ref) − K_i,n z`: the gains of the current operating point
    /// applied about a reference `(x_ref, q_ref)` near it (the controller's ramp between
    /// feedforward targets), with the integral `z` as it stands; the confirmed weights'
    /// gains if `confirmed` and they differ. `None` before any operating point is set.
    pub fn command_about(&self, x_hat: &[f64; 6], x_ref: &[f64; 6], q_ref: &Joints, confirmed: bool) -> Option<Joints> {
        if !self.has_target {
            return None;
        }
        let (k, k_i) = self.gains(confirmed);
        let dx = SVector::<f64, 6>::from_fn(|i, _| x_hat[i] - x_ref[i]);
        let dq = k * dx + k_i * SVector::<f64, 2>::from(self.z);
        let q0 = q_ref.to_array();
        Some(Joints::from_array(&core::array::from_fn(|i| q0[i] - dq[i])))
    }

    /// One LQR tick about `(x_ref, q_ref)`: the command with the integral as it stands
    /// (see [`Lqr::command_about`]), then `z ← z + period (p̂ − p_ref)`. While the position
    /// error exceeds `reset_m` (a recovery, or a mode far from where the robot is) the
    /// integral is held at zero, so it never winds up.
    pub fn tick(
        &mut self,
        x_hat: &[f64; 6],
        x_ref: &[f64; 6],
        q_ref: &Joints,
        confirmed: bool,
        period: f64,
        reset_m: f64,
    ) -> Option<Joints> {
        let q = self.command_about(x_hat, x_ref, q_ref, confirmed);
        let e = [x_hat[0] - x_ref[0], x_hat[1] - x_ref[1]];
        if *self.gains(confirmed).1 != IntegralGain::zeros() && e[0].hypot(e[1]) <= reset_m {
            self.z = [self.z[0] + period * e[0], self.z[1] + period * e[1]];
        } else {
            self.z = [0.0; 2];
        }
        q
    }

    /// The gains `(K, K_i)` applied: the confirmed weights' where asked for and designed.
    fn gains(&self, confirmed: bool) -> (&GainMatrix, &IntegralGain) {
        match &self.confirmed {
            Some((k, k_i)) if confirmed => (k, k_i),
            _ => (&self.k, &self.k_i),
        }
    }

    /// The position-error integral `z`, m·s.
    pub fn integral(&self) -> [f64; 2] {
        self.z
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }
    /// The current operating point `(x0_n, q0_n)`, if any.
    pub fn operating_point(&self) -> Option<(&[f64; 6], &Joints)> {
        self.has_target.then_some((&self.x0, &self.q0))
    }
    /// The gain of the weights (zero until the first successful design).
    pub fn gain(&self) -> &GainMatrix {
        &self.k
    }
    /// The gain of the confirmed weights, where they differ from the weights.
    pub fn confirmed_gain(&self) -> Option<&GainMatrix> {
        self.confirmed.as_ref().map(|(k, _)| k)
    }
    /// The last successful design (matrices, `X`, spectral radius).
    pub fn design(&self) -> Option<&LqrDesign> {
        self.design.as_ref()
    }
    /// How many times the gain has been computed.
    pub fn designs(&self) -> u64 {
        self.designs
    }
    /// The error of the last update, if it failed.
    pub fn last_error(&self) -> Option<&LqrError> {
        self.last_error.as_ref()
    }
}

/// One LQR per working mode (§5.4).
#[derive(Clone, Debug, PartialEq)]
pub struct LqrBank {
    robot: Robot,
    weights: LqrWeightSet,
    confirmed: LqrWeightSet,
    period: f64,
    lqrs: [Lqr; N_MODES],
}

impl LqrBank {
    /// A bank for `robot` with weights per motion model, the weights once a mode is
    /// confirmed, and the LQR `period` (s).
    pub fn new(robot: Robot, weights: LqrWeightSet, confirmed: ConfirmedWeightSet, period: f64) -> Self {
        Self { robot, weights, confirmed: confirmed.0, period, lqrs: Mode::ALL.map(Lqr::new) }
    }

    /// Move mode `mode`'s operating point (see [`Lqr::set_operating_point`]).
    pub fn set_operating_point(&mut self, mode: Mode, x0: &[f64; 6], q0: &Joints) -> Result<GainUpdate, LqrError> {
        let model = mode.motion_model();
        let (w, c) = (self.weights.get(model), self.confirmed.get(model));
        self.lqrs[mode.index()].set_operating_point(&self.robot, w, c, self.period, x0, q0)
    }

    /// Record an invalid feedforward target for `mode`; its LQR keeps operating point and
    /// gain.
    pub fn reject_target(&mut self, mode: Mode) -> LqrError {
        self.lqrs[mode.index()].reject_target()
    }

    /// Every mode's command `q_n` (eq. 27); `None` for a mode without an operating point.
    pub fn commands(&self, x_hat: &[f64; 6]) -> [Option<Joints>; N_MODES] {
        core::array::from_fn(|n| self.lqrs[n].command(x_hat))
    }

    /// One tick of every mode's LQR about its own reference, with the confirmed weights'
    /// gains for the modes `confirmed` marks (see [`Lqr::tick`]).
    pub fn tick(
        &mut self,
        x_hat: &[f64; 6],
        refs: &[([f64; 6], Joints); N_MODES],
        confirmed: &[bool; N_MODES],
        reset_m: f64,
    ) -> [Option<Joints>; N_MODES] {
        let period = self.period;
        core::array::from_fn(|n| self.lqrs[n].tick(x_hat, &refs[n].0, &refs[n].1, confirmed[n], period, reset_m))
    }

    /// One mode's LQR.
    pub fn lqr(&self, mode: Mode) -> &Lqr {
        &self.lqrs[mode.index()]
    }

    /// The LQR period, s.
    pub fn period(&self) -> f64 {
        self.period
    }
}
