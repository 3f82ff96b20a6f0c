//! `rcdpr-core` as a library: a plant model of our own, driven by the paper's estimator and
//! controller from a `RunConfig` built in code — no scenario file, no iceoryx2.
//!
//! The plant is `rcdpr-plant`'s simulation with an end-effector 20 % heavier than the one
//! the estimator and controller are designed for; cable A snaps at 20 s.
//! `cargo run --release -p rcdpr-core --example custom_plant [duration_s]`

use anyhow::Result;
use rcdpr_core::stage::wire_samples;
use rcdpr_core::{Assembly, PathConfig, PlantModel, RunConfig, RuntimeError, run_local};
use rcdpr_plant::{Cable, CableFailure, Joints, Plant, PlantState};
use rcdpr_wire::{Measurement, Truth};

/// Our plant: any `PlantModel` will do — this one wraps the native simulation.
struct HeavyPlant(Plant);

impl PlantModel for HeavyPlant {
    fn observe(&mut self, t: f64) -> Result<(Measurement, Truth), RuntimeError> {
        let m = self.0.measure(t);
        Ok(wire_samples(&m, &self.0.truth(t)))
    }
    fn advance(&mut self, t: f64, dt: f64, q: &[f64; 8]) -> Result<(), RuntimeError> {
        self.0.integrate(t, dt, &Joints::from_array(q));
        Ok(())
    }
}

/// The run, its judged numbers as JSON.
pub fn run(duration_s: f64) -> Result<serde_json::Value> {
    let path = PathConfig { points: vec![[0.25, 0.43], [0.40, 0.43]], spacing_m: 0.01, speed_mps: 0.005 };
    let mut cfg = RunConfig::new("custom-plant", path, duration_s);
    cfg.plant.failures.push(CableFailure { cable: Cable::A, at_s: 20.0, ramp_s: 0.1 });
    let parts = Assembly::of(&cfg)?;

    let mut robot = cfg.robot.clone();
    robot.body.mass_kg *= 1.2;
    let rest = PlantState::at_rest(parts.initial.pose, parts.initial.joints);
    let plant = parts.plant_with(HeavyPlant(Plant::new(robot, cfg.plant.clone(), rest, cfg.seed)));

    let sink = || Ok::<_, RuntimeError>(parts.tick_join());
    let joined = run_local(&parts, plant, sink, |_| {})?.map_err(|f| f.error)?.recorder;
    let j = joined.judge(&rcdpr_controller::Path::from_polyline(&cfg.path.points, cfg.path.spacing_m)?, 0.005, 0.001);
    Ok(serde_json::to_value(j)?)
}

fn main() -> Result<()> {
    let duration_s = std::env::args().nth(1).map_or(Ok(40.0), |a| a.parse())?;
    println!("{}", serde_json::to_string_pretty(&run(duration_s)?)?);
    Ok(())
}
