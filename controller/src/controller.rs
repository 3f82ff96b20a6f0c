//! The whole fault-tolerant controller of §5 as one plain struct the closed loop drives:
//! the feedforward bank (§5.1–5.3) planned at the feedforward rate, the LQR bank (§5.4)
//! and the input mixing (§5.5) at the LQR rate. Time, state estimate and mode weights are
//! passed in; nothing here reads a clock or does I/O.
//!
//! - [`Controller::plan`] (every [`Controller::ff_period`], 2 Hz): one feedforward tick for
//!   all seven modes, then each mode's LQR takes the new operating point `(x0_n, q0_n)`
//!   and recomputes its gain if the point moved. An invalid feedforward target or a failed
//!   design keeps that mode's previous gain; the report says which.
//! - [`Controller::command`] (every [`Controller::lqr_period`], 50 Hz): each mode's
//!   `q_n = q_ref,n − K_n (x̂ − x_ref,n) − K_i,n z_n` (eq. 27 with two additions of ours),
//!   mixed `q = Σ w_n q_n` with the IMM weights and clamped to the joint limits. The
//!   reference `(x_ref,n, q_ref,n)` ramps from the mode's previous operating point to its
//!   latest over one feedforward period, with the ramp's velocity
//!   ([`crate::config::Reference::Ramp`]; `Hold` is eq. 27's `(x0_n, q0_n)`), and `z_n` is
//!   the integral of the position error where the weights ask for one
//!   ([`crate::LqrWeights::q_integral`]).
//! - **Confirmed modes** (ours): a mode that has held weight ≥ [`CONFIRM_WEIGHT`] for
//!   `two_cable_confirm_s` with the robot back within `confirm_radius_m` of the path is
//!   confirmed until its weight falls below [`RELEASE_WEIGHT`]. A confirmed mode's LQR
//!   applies the gain of the confirmed weights ([`crate::ConfirmedWeightSet`]: tighter
//!   tracking once the failure is over), and a confirmed two-cable mode plans a taut pair
//!   ([`crate::FeedforwardConfig::two_cable_confirmed_tension_n`]); every other mode keeps
//!   the gentler [`crate::ControllerConfig::weights`], which the detection of a failure
//!   and the recovery from it were tuned with.
//! - **Slider origin**: each plan's slider steps start from the feedforward part of the
//!   last command, `Σ w_n l_s0,n`, not from the command itself
//!   ([`crate::SliderOrigin::Applied`]): with two cables the LQR moves the sliders too, and
//!   taking its correction as the next plan's origin closed a loop that ran the sliders to
//!   the ends of their rails during a recovery (`TUNING.md`).
//!
//! - **Fast replanning** (ours, off by default:
//!   [`crate::FeedforwardConfig::fast_replan_radius_m`]): while the IMM puts most weight
//!   on a two-cable mode and the robot is further than the radius from where the guidance
//!   leads it (the return point after the second failure), [`Controller::command`] plans
//!   at each LQR tick, over one LQR period, before it commands, and a plan due meanwhile
//!   steps over one LQR period too; the reference ramps over the period each plan
//!   stepped. The §6.3 comparison run plans at 50 Hz throughout; this lets the design's
//!   return follow the estimate as often (`TUNING.md`).
//!
//! With `lqr = false` (§6.3) there is no feedback: `q_n = q0_n`, and the caller plans at
//! the LQR rate (`ff_period()` then equals `lqr_period()`).
//!
//! Bad inputs never panic: non-finite weights fall back to the last valid ones, a
//! non-finite estimate to feedforward-only commands for that tick (and a plan with one is
//! skipped), and a mix that cannot be formed holds the previous command; each case is
//! recorded for the diagnostics.

use rcdpr_plant::{Joints, Mode, MotionModel, N_MODES, ParamError, Robot};

use crate::config::{ControllerConfig, Reference};
use crate::feedforward::{FeedforwardBank, ModeInitError, ModeTarget};
use crate::lqr::{GainUpdate, LqrBank, LqrError};
use crate::mixing::{JointLimits, MixError, mix, normalise_weights};
use crate::path::{Guidance, Path};

/// Why a controller could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// The configuration failed validation.
    #[error("invalid controller configuration: {}", list(.0))]
    Config(Vec<ParamError>),
    /// The reference speed is not a finite number > 0.
    #[error("reference speed v_ref = {0} m/s: expected a finite number > 0")]
    ReferenceSpeed(f64),
    /// The initial pose or joints hold NaN/∞.
    #[error("initial pose or joints not finite")]
    InitialState,
    /// A mode's feedforward has no rest configuration at the initial pose.
    #[error(transparent)]
    ModeInit(#[from] ModeInitError),
}

fn list(errs: &[ParamError]) -> String {
    errs.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; ")
}

/// What one [`Controller::plan`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlanReport {
    /// Sim time of the plan, s.
    pub t: f64,
    /// The estimate was not finite: nothing was planned.
    pub estimate_rejected: bool,
    /// Per mode: the gain was recomputed at a moved operating point.
    pub recomputed: [bool; N_MODES],
    /// Per mode: why its LQR kept the previous gain (invalid target, failed design).
    pub errors: [Option<LqrError>; N_MODES],
}

/// What the last [`Controller::command`] used and produced, for the recorder.
#[derive(Clone, Debug, PartialEq)]
pub struct CommandReport {
    /// Sim time of the command, s.
    pub t: f64,
    /// Normalised weights the mix used.
    pub weights: [f64; N_MODES],
    /// Each mode's command `q_n` before mixing.
    pub mode_commands: [Joints; N_MODES],
    /// The mixed, clamped command sent to the plant.
    pub command: Joints,
    /// Feedback was applied (`lqr` on and a finite estimate).
    pub feedback: bool,
    /// Why the weights were replaced by the last valid ones, or the mix held the previous
    /// command.
    pub mix_error: Option<MixError>,
}

/// The fault-tolerant controller (§5).
#[derive(Clone, Debug)]
pub struct Controller {
    cfg: ControllerConfig,
    limits: JointLimits,
    ff: FeedforwardBank,
    lqr: LqrBank,
    plan: PlanReport,
    last: CommandReport,
    /// Each mode's operating point before the last plan, and the time of that plan: the
    /// start of the reference ramp ([`crate::config::Reference::Ramp`]).
    ramp_from: [([f64; 6], Joints); N_MODES],
    planned_at: f64,
    /// The period the last plan stepped over and its ramp spans: the feedforward period,
    /// or the LQR period while replanning fast (`fast_replan_radius_m`).
    ramp_period: f64,
    /// Per mode: since when its weight has been ≥ [`CONFIRM_WEIGHT`] without a break, s.
    held_since: [Option<f64>; N_MODES],
    /// Per mode: confirmed at the last plan, and holding the weight since.
    confirmed: [bool; N_MODES],
    /// The sliders of the last command's feedforward part, `Σ w_n l_s0,n` (clamped): where
    /// the feedforward's slider steps start ([`crate::SliderOrigin::Applied`]).
    ff_sliders: [f64; 4],
}

/// A mode's hold on the weight starts when its weight reaches this (see
/// [`RELEASE_WEIGHT`]).
pub const CONFIRM_WEIGHT: f64 = 0.99;

/// A mode's hold on the weight ends when its weight falls below this. Between the two the
/// hold goes on: under Table-1 noise a confirmed two-cable mode's weight dips just below
/// [`CONFIRM_WEIGHT`] for a few milliseconds now and then, and releasing it there drops the
/// taut pair and throws the end-effector off the path (`TUNING.md`). After a failure the
/// weight of the mode it ends falls from 1 to 0 within tens of milliseconds, so the release
/// comes as promptly.
pub const RELEASE_WEIGHT: f64 = 0.5;

impl Controller {
    /// A controller following `path` at `v_ref` (m/s), starting at rest at `initial_pose`
    /// with `initial` joints (normally both from [`crate::initial_configuration`]). Builds
    /// the feedforward bank (which plans once at `t = 0`) and designs every mode's LQR at
    /// its first operating point. A mode whose feedforward has no rest configuration at
    /// `initial_pose` is an error ([`ControllerError::ModeInit`]).
    pub fn new(
        robot: Robot,
        cfg: ControllerConfig,
        path: Path,
        v_ref: f64,
        initial_pose: &[f64; 3],
        initial: &Joints,
    ) -> Result<Self, ControllerError> {
        let mut errs = Vec::new();
        cfg.validate("controller", &mut errs);
        if !errs.is_empty() {
            return Err(ControllerError::Config(errs));
        }
        if !(v_ref.is_finite() && v_ref > 0.0) {
            return Err(ControllerError::ReferenceSpeed(v_ref));
        }
        if !(initial_pose.iter().chain(initial.ls.iter()).chain(initial.lc.iter()).all(|v| v.is_finite())) {
            return Err(ControllerError::InitialState);
        }
        let limits = JointLimits::new(&cfg.limits, &robot.geometry);
        let lqr = LqrBank::new(robot.clone(), cfg.weights.clone(), cfg.confirmed_weights.clone(), cfg.lqr_period_s);
        let ff = FeedforwardBank::new(robot, cfg.feedforward.clone(), path, v_ref, *initial_pose, *initial)?;
        let mut mode1 = [0.0; N_MODES];
        mode1[0] = 1.0;
        let last = CommandReport {
            t: 0.0,
            weights: mode1,
            mode_commands: [*initial; N_MODES],
            command: limits.clamp(initial),
            feedback: false,
            mix_error: None,
        };
        let ramp_from = ff.targets().map(|t| (t.x0, t.q0));
        let ff_sliders = last.command.ls;
        let mut c = Self {
            cfg,
            limits,
            ff,
            lqr,
            plan: PlanReport::default(),
            last,
            ramp_from,
            planned_at: 0.0,
            ramp_period: 0.0,
            held_since: [None; N_MODES],
            confirmed: [false; N_MODES],
            ff_sliders,
        };
        c.ramp_period = c.ff_period();
        c.refresh_lqr(0.0);
        Ok(c)
    }

    /// The period at which [`Controller::plan`] must be called, s: the feedforward period
    /// with the LQR on, the LQR period without it (§6.3).
    pub fn ff_period(&self) -> f64 {
        if self.cfg.lqr { self.cfg.ff_period_s } else { self.cfg.lqr_period_s }
    }

    /// The period at which [`Controller::command`] must be called, s.
    pub fn lqr_period(&self) -> f64 {
        self.cfg.lqr_period_s
    }

    /// One feedforward tick at time `t` with the state estimate `x_hat`, then the LQR
    /// operating points and (where they moved) gains. Call every [`Controller::ff_period`].
    pub fn plan(&mut self, t: f64, x_hat: &[f64; 6]) -> &PlanReport {
        if !x_hat.iter().all(|v| v.is_finite()) {
            self.plan = PlanReport { t, estimate_rejected: true, ..PlanReport::default() };
            return &self.plan;
        }
        let dt = if self.replans_fast() { self.cfg.lqr_period_s } else { self.ff_period() };
        self.plan_over(t, dt, x_hat)
    }

    /// Whether the feedforward replans at every LQR tick now: the LQR is on and the last
    /// plan's guidance left the robot further than `fast_replan_radius_m` from where it
    /// leads (the return point after a failure).
    fn replans_fast(&self) -> bool {
        let r = self.cfg.feedforward.fast_replan_radius_m;
        let two_cables: f64 = Mode::ALL
            .iter()
            .filter(|m| m.motion_model() == MotionModel::TwoCables)
            .map(|m| self.last.weights[m.index()])
            .sum();
        self.cfg.lqr && r > 0.0 && two_cables > 0.5 && self.ff.last_guidance().is_some_and(|g| g.e[0].hypot(g.e[1]) > r)
    }

    fn plan_over(&mut self, t: f64, dt: f64, x_hat: &[f64; 6]) -> &PlanReport {
        self.ramp_from = self.ff.targets().map(|t| (t.x0, t.q0));
        self.planned_at = t;
        self.ramp_period = dt;
        self.confirmed = self.confirmed_at(t);
        self.ff.set_confirmed(&self.confirmed, dt);
        self.ff.set_applied_sliders(&self.ff_sliders);
        self.ff.tick(t, dt, x_hat);
        self.refresh_lqr(t);
        &self.plan
    }

    /// Per mode: confirmed at `t`, i.e. it has held weight ≥ [`CONFIRM_WEIGHT`] for
    /// `two_cable_confirm_s` and at the last plan the robot was within `confirm_radius_m`
    /// of the path (of the return point while far; for most of a recovery the pair stays
    /// soft: a taut pair for the whole return moves the rejoin point further along the
    /// path, `TUNING.md`).
    fn confirmed_at(&self, t: f64) -> [bool; N_MODES] {
        let ff = &self.cfg.feedforward;
        let (confirm, radius) = (ff.two_cable_confirm_s, ff.confirm_radius_m);
        let near = self.ff.last_guidance().is_some_and(|g| g.e[0].hypot(g.e[1]) < radius);
        self.held_since.map(|s| near && s.is_some_and(|s| t - s >= confirm))
    }

    fn refresh_lqr(&mut self, t: f64) {
        let mut report = PlanReport { t, ..PlanReport::default() };
        if self.cfg.lqr {
            for mode in Mode::ALL {
                let n = mode.index();
                let target = *self.ff.target(mode);
                let res = if target.valid {
                    self.lqr.set_operating_point(mode, &target.x0, &target.q0)
                } else {
                    Err(self.lqr.reject_target(mode))
                };
                match res {
                    Ok(u) => report.recomputed[n] = u == GainUpdate::Recomputed,
                    Err(e) => report.errors[n] = Some(e),
                }
            }
        }
        self.plan = report;
    }

    /// The joint command at time `t` from the state estimate `x_hat` and the IMM mode
    /// weights: `q = clamp(Σ_n w_n (q0_n − K_n (x̂ − x0_n)))` (eq. 27, §5.5). Call every
    /// [`Controller::lqr_period`].
    pub fn command(&mut self, t: f64, x_hat: &[f64; 6], weights: &[f64; N_MODES]) -> Joints {
        let mut mix_error = None;
        let w = match normalise_weights(weights) {
            Ok(w) => w,
            Err(e) => {
                mix_error = Some(e);
                self.last.weights
            }
        };
        for ((since, confirmed), &wn) in self.held_since.iter_mut().zip(&mut self.confirmed).zip(&w) {
            *since = if wn >= CONFIRM_WEIGHT {
                since.or(Some(t))
            } else if wn >= RELEASE_WEIGHT {
                *since
            } else {
                None
            };
            *confirmed &= since.is_some();
        }
        let feedback = self.cfg.lqr && x_hat.iter().all(|v| v.is_finite());
        if feedback && self.replans_fast() && t - self.planned_at >= 0.5 * self.cfg.lqr_period_s {
            self.plan_over(t, self.cfg.lqr_period_s, x_hat);
        }
        let targets = self.ff.targets();
        let lqr_cmds = if feedback {
            let refs = self.references(t);
            self.lqr.tick(x_hat, &refs, &self.confirmed, self.cfg.integral_reset_m)
        } else {
            [None; N_MODES]
        };
        // A mode whose LQR has no operating point yet (its targets were all invalid) runs
        // on its feedforward alone.
        let mode_commands: [Joints; N_MODES] = core::array::from_fn(|n| lqr_cmds[n].unwrap_or(targets[n].q0));
        if let Ok(q) = mix(&targets.map(|t| Some(t.q0)), &w, &self.limits) {
            self.ff_sliders = q.ls;
        }
        let command = match mix(&mode_commands.map(Some), &w, &self.limits) {
            Ok(q) => q,
            Err(e) => {
                mix_error = Some(e);
                self.last.command
            }
        };
        self.last = CommandReport { t, weights: w, mode_commands, command, feedback, mix_error };
        command
    }

    /// Each mode's reference at time `t` on the ramp from its previous operating point to
    /// its current one over one feedforward period: pose and joints interpolated, the
    /// velocity that of the ramp (zero once it has ended).
    pub fn references(&self, t: f64) -> [([f64; 6], Joints); N_MODES] {
        let targets = self.ff.targets();
        if self.cfg.reference == Reference::Hold {
            return core::array::from_fn(|n| (targets[n].x0, targets[n].q0));
        }
        let period = self.ramp_period;
        let s = ((t - self.planned_at) / period).clamp(0.0, 1.0);
        core::array::from_fn(|n| {
            let (x_a, q_a) = &self.ramp_from[n];
            let (x_b, q_b) = (&targets[n].x0, &targets[n].q0);
            let mut x = [0.0; 6];
            for i in 0..3 {
                x[i] = x_a[i] + s * (x_b[i] - x_a[i]);
                x[i + 3] = if s < 1.0 { (x_b[i] - x_a[i]) / period } else { 0.0 };
            }
            let (a, b) = (q_a.to_array(), q_b.to_array());
            (x, Joints::from_array(&core::array::from_fn(|i| a[i] + s * (b[i] - a[i]))))
        })
    }

    /// Per mode: whether it is confirmed (see the module docs): its LQR applies the gain of
    /// the confirmed weights, and a two-cable mode plans a taut pair.
    pub fn confirmed_modes(&self) -> [bool; N_MODES] {
        self.confirmed
    }

    /// The feedforward part of the last command's sliders, `Σ w_n l_s0,n` (clamped): where
    /// the next plan's slider steps start (see the module docs).
    pub fn feedforward_sliders(&self) -> &[f64; 4] {
        &self.ff_sliders
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }
    /// The joint limits the command is clamped to.
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }
    /// Every mode's latest feedforward target: `x0_n`, `q0_n`, κ, λ, the carrot target
    /// `p*`, validity.
    pub fn targets(&self) -> &[ModeTarget; N_MODES] {
        self.ff.targets()
    }
    /// The carrot guidance of the last plan (desired velocity, tracked segment).
    pub fn guidance(&self) -> Option<&Guidance> {
        self.ff.last_guidance()
    }
    /// Whether the path is completed.
    pub fn is_completed(&self) -> bool {
        self.ff.is_completed()
    }
    /// The feedforward bank (per-mode slider state and errors, the follower, the path).
    pub fn feedforward(&self) -> &FeedforwardBank {
        &self.ff
    }
    /// The LQR bank (per-mode operating point, gain, design, last error).
    pub fn lqr_bank(&self) -> &LqrBank {
        &self.lqr
    }
    /// What the last plan did.
    pub fn last_plan(&self) -> &PlanReport {
        &self.plan
    }
    /// What the last command used and produced.
    pub fn last_command(&self) -> &CommandReport {
        &self.last
    }
}
