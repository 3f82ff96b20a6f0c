//! Delay compensation (issue 19): the controller's estimate is stamped with the time it is
//! valid for, so the controller knows how old it is when it arrives. With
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

use std::collections::VecDeque;

use rcdpr_plant::{Joints, Mode, N_MODES, Plant, PlantParams, PlantState, Robot};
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
    /// Commands sent, `(tick, joints)`, oldest first; each holds from the step after its tick.
    commands: VecDeque<(u64, Joints)>,
    keep: u64,
}

impl Predictor {
    /// Starting at rest in `initial` at tick 0; `actuators`: the plant's slider and winch
    /// parameters (noise and failures are ignored); `dt`: the plant period, s; `keep`: the
    /// oldest estimate age to predict over, ticks (older ones are predicted from the oldest
    /// joints kept).
    pub fn new(robot: Robot, actuators: &PlantParams, initial: PlantState, dt: f64, keep: u64) -> Self {
        let params = PlantParams { noise_scale: 0.0, failures: Vec::new(), ..actuators.clone() };
        let plant = Plant::new(robot, params, initial, 0);
        let mut history = VecDeque::new();
        history.push_back((0, initial));
        let mut commands = VecDeque::new();
        commands.push_back((0, initial.joints));
        Predictor { plant, dt, shadow: initial, at: 0, history, commands, keep: keep.max(1) }
    }

    /// The command the controller sent at tick `k` (the plant holds it from step `k → k+1`).
    pub fn sent(&mut self, k: u64, q: Joints) {
        self.commands.push_back((k, q));
    }

    /// The command held over step `j → j+1`: the newest sent at a tick ≤ `j`.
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
        let oldest = k.saturating_sub(self.keep);
        while self.history.len() > 1 && self.history[0].0 < oldest {
            self.history.pop_front();
        }
        // Keep the command held at the oldest tick kept, and every later one.
        while self.commands.len() > 1 && self.commands[1].0 <= oldest {
            self.commands.pop_front();
        }
    }

    /// The state at tick `to` predicted from the estimate `x` valid at tick `from` (≤ `to`)
    /// and the IMM weights. `from == to` returns `x` unchanged.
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
        let mut p = Predictor::new(robot, &params, s0, dt, 1000);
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
}
