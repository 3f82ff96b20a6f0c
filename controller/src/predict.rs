//! Delay compensation (issues 19 and 27): the controller's estimate is stamped with the time
//! it is valid for, so the controller knows how old it is when it arrives. With
//! [`DelayCompensation::Predict`] the controller predicts the state over that age before it
//! plans and commands: each mode's motion model (its cable set) integrated from the estimate
//! under the joints the actuators realised from the commands already sent, mixed by the IMM's
//! weights.
//!
//! The realised joints are known without measuring them: the sliders and winches follow
//! their commands by dynamics that do not depend on the end-effector (eqs. 1–2), so a
//! noise-free shadow of the actuators, driven by the commands the controller sent (each
//! applied from the plant tick after it), tracks them exactly as long as the actuator
//! parameters are the plant's. The end-effector part of the prediction is the plant's own
//! model (`rcdpr_plant`, noise off), per mode with the failed cables' stiffness zero.
//!
//! **Command latency** (`[controller.delay] command_latency_ms`, [`DelayConfig`]). A delayed
//! command channel makes the command of tick `k` act from `k + L`. The controller cannot
//! see `L` (the estimate carries no joints, the command no echo), so it is told: the shadow
//! applies each command `L` late, the estimate is predicted to `k + L`, the time the new
//! command takes effect, and the controller plans and commands for that time (its reference
//! ramp and carrot at `t + L`). With `L` = 0 this is the estimate-channel prediction above.
//!
//! At zero age (an estimate of tick `k` used at `k`, no command latency) the prediction is
//! the identity, so the design's run is byte for byte the paper's.
//!
//! **What prediction cannot recover** (`TUNING.md`, "Delay compensation"): over an age `d`
//! the process noise moves the velocity by `√(q d)` (4.5 mm/s at 20 ms with Table 1's
//! `q` = 1e-3 m²/s³) and the estimate's own velocity error (≈ 8 mm/s) runs on into the
//! position; the predicted position error is ≈ 24 % larger than the filter's at 20 ms.
//! Every such sample the loop acts on one age late: the four- and three-cable tracking pays
//! ≈ 11 % of cross-track and speed error at 20 ms, ≈ 25 % at 50 ms, with any LQR weights
//! tried, and a controller fed the estimator's undelayed `x̂` pays nothing — the cost is
//! the information the delay withholds, not the predictor.

use std::collections::VecDeque;

use rcdpr_plant::{Joints, Mode, N_MODES, ParamError, Plant, PlantParams, PlantState, Robot};
use serde::{Deserialize, Serialize};

/// `[controller] delay_compensation`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DelayCompensation {
    /// The paper's design: the estimate is used as if it were current.
    #[default]
    None,
    /// Predict the state over the estimate's age (module docs).
    Predict,
}

/// `[controller.delay]`: what the delay compensation ([`DelayCompensation::Predict`]) is
/// told. Ignored with `delay_compensation = "none"`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DelayConfig {
    /// The command channel's latency, ms: a command sent at tick `k` is taken to hold at
    /// the plant from tick `k + L` (`L` this latency in plant ticks, rounded). The
    /// controller then predicts its estimate to `k + L`, the time its command takes
    /// effect, plans and commands for that time, and its actuator shadow applies every
    /// command `L` late. Default 0 (the command acts at once). The controller cannot
    /// measure it (the estimate carries no joints and the command no echo): set it to the
    /// channel's nominal latency (with uniform jitter on `[0, j]`: `delay + j/2`).
    pub command_latency_ms: f64,
}

impl Default for DelayConfig {
    fn default() -> Self {
        Self { command_latency_ms: 0.0 }
    }
}

/// The longest command latency the predictor keeps commands for, ms.
pub const MAX_COMMAND_LATENCY_MS: f64 = 500.0;

impl DelayConfig {
    /// Check ranges: `command_latency_ms` in `[0, MAX_COMMAND_LATENCY_MS]`.
    pub fn validate(&self, prefix: &str, errs: &mut Vec<ParamError>) {
        ParamError::in_range(errs, prefix, "command_latency_ms", self.command_latency_ms, 0.0, MAX_COMMAND_LATENCY_MS);
    }
}

/// Modes whose weight is below this are left out of the prediction's mix.
const MIN_WEIGHT: f64 = 1e-3;

/// The actuator shadow and the predictor (module docs). Time is counted in plant ticks of
/// `dt` seconds.
#[derive(Clone, Debug)]
pub struct Predictor {
    plant: Plant,
    dt: f64,
    /// The shadow's state (joints, slider velocities) at tick `at`.
    shadow: PlantState,
    at: u64,
    /// Joint states of the shadow at past ticks, oldest first, `(tick, state)`.
    history: VecDeque<(u64, PlantState)>,
    /// Commands in effect, `(tick, joints)`, oldest first; each holds from the step after its
    /// tick (the tick it was sent at plus the command latency).
    commands: VecDeque<(u64, Joints)>,
    keep: u64,
    /// The command latency, ticks.
    latency: u64,
}

impl Predictor {
    /// Starting at rest in `initial` at tick 0; `actuators`: the plant's slider and winch
    /// parameters (noise and failures are ignored); `dt`: the plant period, s; `keep`: the
    /// oldest estimate age to predict over, ticks (older ones are predicted from the oldest
    /// joints kept); `latency`: the command latency, ticks (a command sent at `k` holds from
    /// step `k + latency → k + latency + 1`).
    pub fn new(robot: Robot, actuators: &PlantParams, initial: PlantState, dt: f64, keep: u64, latency: u64) -> Self {
        let params = PlantParams { noise_scale: 0.0, failures: Vec::new(), ..actuators.clone() };
        let plant = Plant::new(robot, params, initial, 0);
        let mut history = VecDeque::new();
        history.push_back((0, initial));
        let mut commands = VecDeque::new();
        commands.push_back((0, initial.joints));
        Predictor { plant, dt, shadow: initial, at: 0, history, commands, keep: keep.max(1), latency }
    }

    /// The command latency, ticks: [`Predictor::predict`] is asked for the state at the tick
    /// a command sent now takes effect, `now + latency()`.
    pub fn latency(&self) -> u64 {
        self.latency
    }

    /// The command the controller sent at tick `k` (the plant holds it from step
    /// `k + latency → k + latency + 1`).
    pub fn sent(&mut self, k: u64, q: Joints) {
        self.commands.push_back((k + self.latency, q));
    }

    /// The command held over step `j → j+1`: the newest in effect at a tick ≤ `j`.
    fn command_at(&self, j: u64) -> Joints {
        self.commands.iter().rev().find(|(k, _)| *k <= j).map_or(self.commands[0].1, |c| c.1)
    }

    /// Advances the actuator shadow to tick `k`.
    fn advance_to(&mut self, k: u64) {
        while self.at < k {
            let cmd = self.command_at(self.at);
            self.plant.set_state(self.shadow);
            self.plant.integrate(self.at as f64 * self.dt, self.dt, &cmd);
            self.shadow = *self.plant.state();
            self.at += 1;
            self.history.push_back((self.at, self.shadow));
        }
        let oldest = k.saturating_sub(self.keep + self.latency);
        while self.history.len() > 1 && self.history[0].0 < oldest {
            self.history.pop_front();
        }
        // Keep the command held at the oldest tick kept, and every later one.
        while self.commands.len() > 1 && self.commands[1].0 <= oldest {
            self.commands.pop_front();
        }
    }

    /// The state at tick `to` predicted from the estimate `x` valid at tick `from` (≤ `to`):
    /// each mode's model with weight ≥ `MIN_WEIGHT` integrated from `x` under the shadow's
    /// joints, the results mixed by the renormalised weights. `from == to` returns `x`
    /// unchanged.
    pub fn predict(&mut self, from: u64, to: u64, x: &[f64; 6], weights: &[f64; N_MODES]) -> [f64; 6] {
        self.advance_to(to);
        if from >= to || !x.iter().all(|v| v.is_finite()) {
            return *x;
        }
        let start = self.history.iter().find(|(k, _)| *k >= from).copied().unwrap_or(self.history[0]);
        let total: f64 = weights.iter().filter(|w| **w >= MIN_WEIGHT).sum();
        if total <= 0.0 || total.is_nan() {
            return *x;
        }
        let mut mixed = [0.0; 6];
        for mode in Mode::ALL {
            let w = weights[mode.index()];
            if w < MIN_WEIGHT {
                continue;
            }
            let health = mode.healthy().mask();
            let mut s = start.1;
            s.x = *x;
            self.plant.set_state(s);
            for j in start.0.max(from)..to {
                let cmd = self.command_at(j);
                self.plant.integrate_with_health(j as f64 * self.dt, self.dt, &cmd, &health);
            }
            for (m, v) in mixed.iter_mut().zip(self.plant.state().x) {
                *m += w / total * v;
            }
        }
        mixed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rest() -> (Robot, PlantParams, PlantState) {
        let robot = Robot::default();
        let params = PlantParams { noise_scale: 0.0, ..PlantParams::default() };
        // The paper scenario's initial configuration (`rcdpr validate --initial`).
        let joints = Joints {
            ls: [0.025531250000000005, 0.24312500000000006, 0.38559374999999996, 0.28171875],
            lc: [0.3050463638175741, 0.457268263041601, 0.30503167088054245, 0.14228489369166683],
        };
        (robot, params, PlantState::at_rest([0.24999999174496917, 0.4299999972919816, 0.6788347776687566], joints))
    }

    #[test]
    fn the_prediction_is_the_plant_itself_when_the_model_is_exact() {
        let (robot, params, s0) = rest();
        let dt = 1e-3;
        let mut plant = Plant::new(robot.clone(), params.clone(), s0, 0);
        let mut p = Predictor::new(robot, &params, s0, dt, 1000, 0);
        // A step command at tick 0, then the true plant runs 25 ticks.
        let mut q = s0.joints;
        q.ls[1] += 0.01;
        q.lc[2] -= 0.005;
        p.sent(0, q);
        let x10 = {
            for j in 0..10 {
                plant.integrate(j as f64 * dt, dt, &q);
            }
            plant.state().x
        };
        for j in 10..25 {
            plant.integrate(j as f64 * dt, dt, &q);
        }
        let mut w = [0.0; N_MODES];
        w[0] = 1.0;
        let pred = p.predict(10, 25, &x10, &w);
        let truth = plant.state().x;
        for i in 0..6 {
            assert!((pred[i] - truth[i]).abs() < 1e-12, "{i}: {pred:?} vs {truth:?}");
        }
        // No age, no change.
        assert_eq!(p.predict(25, 25, &truth, &w), truth);
    }

    /// A plant that receives each command `latency` ticks after it was sent: the predictor
    /// told that latency reproduces it exactly, before and after the command takes effect.
    #[test]
    fn the_prediction_reproduces_a_plant_whose_commands_arrive_late() {
        let (robot, params, s0) = rest();
        let dt = 1e-3;
        let latency = 7;
        let mut plant = Plant::new(robot.clone(), params.clone(), s0, 0);
        let mut p = Predictor::new(robot, &params, s0, dt, 1000, latency);
        assert_eq!(p.latency(), latency);
        let mut q = s0.joints;
        q.ls[0] += 0.01;
        q.lc[1] -= 0.004;
        // Sent at tick 3: the plant holds the initial joints until tick 3 + 7 = 10.
        p.sent(3, q);
        let held = |j: u64| if j < 3 + latency { s0.joints } else { q };
        let mut x = vec![plant.state().x];
        for j in 0..40 {
            plant.integrate(j as f64 * dt, dt, &held(j));
            x.push(plant.state().x);
        }
        let mut w = [0.0; N_MODES];
        w[0] = 1.0;
        for (from, to) in [(2, 9), (5, 12), (10, 40), (0, 40)] {
            let pred = p.predict(from, to, &x[from as usize], &w);
            for i in 0..6 {
                assert!(
                    (pred[i] - x[to as usize][i]).abs() < 1e-12,
                    "{from}→{to} [{i}]: {pred:?} vs {:?}",
                    x[to as usize]
                );
            }
        }
        // Ignoring the latency (the command acting at once) is measurably wrong.
        let mut eager = Predictor::new(Robot::default(), &params, s0, dt, 1000, 0);
        eager.sent(3, q);
        let wrong = eager.predict(10, 40, &x[10], &w);
        assert!((wrong[0] - x[40][0]).abs() + (wrong[1] - x[40][1]).abs() > 1e-6, "{wrong:?} vs {:?}", x[40]);
    }

    #[test]
    fn a_command_latency_out_of_range_is_named_by_its_key() {
        for bad in [-1.0, f64::NAN, MAX_COMMAND_LATENCY_MS + 1.0] {
            let mut errs = Vec::new();
            DelayConfig { command_latency_ms: bad }.validate("controller.delay", &mut errs);
            assert_eq!(errs.len(), 1, "{bad}");
            assert_eq!(errs[0].key, "controller.delay.command_latency_ms");
        }
        let mut errs = Vec::new();
        DelayConfig { command_latency_ms: 22.5 }.validate("controller.delay", &mut errs);
        assert!(errs.is_empty());
    }
}
