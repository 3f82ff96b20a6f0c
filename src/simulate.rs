//! `rcdpr simulate`: the three stages stepped in one thread in deterministic lockstep
//! (sim time only). The order within a tick is the data flow: the controller (at its
//! ticks) reads the estimate of the tick, the plant steps with the command, the
//! estimator reads the new measurement.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rcdpr_bridge::RunId;

use crate::record::{Metrics, Recorder};
use crate::scenario::Scenario;
use crate::stages::{ControllerStage, EstimatorStage, Initial, PlantStage, total_ticks};

/// A progress bar on a terminal, hidden otherwise.
pub fn progress(total: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} s sim ({elapsed}, eta {eta})") {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(what.to_string());
    pb
}

/// Run a scenario in one process; write every output into `out`.
pub fn simulate(s: &Scenario, out: &Path) -> Result<(Metrics, PathBuf)> {
    let wall = Instant::now();
    // One thread in sim time is lockstep whatever the scenario's clock says (metrics.json
    // and the recording say so too).
    let mut s = s.clone();
    s.file.run.clock = crate::scenario::ClockKind::Lockstep;
    let s = &s;
    let init = Initial::of(s)?;
    let mut plant = PlantStage::new(s, &init);
    let mut est = EstimatorStage::new(s, &init)?;
    let mut ctrl = ControllerStage::new(s, &init)?;
    let run = RunId::new(&format!("simulate-{}", s.name.replace(|c: char| !c.is_ascii_alphanumeric(), "-")))?;
    let mut rec = Recorder::create(s, out, &run)?;
    let n = total_ticks(s);
    let hz = s.file.rates.plant_hz.round() as u64;
    let pb = progress(n / hz.max(1), &format!("simulate {}", s.name));
    let est_every = est.every();
    let mut estimate = None;
    for k in 0..=n {
        let (m, tr) = plant.observe();
        rec.truth(&tr)?;
        rec.measurement(&m)?;
        if k == 0 || k.is_multiple_of(est_every) {
            let e = est.step(&m)?;
            rec.estimate(&e)?;
            estimate = Some(e);
        } else if let Some(mut e) = estimate {
            // Between estimator ticks the latest estimate stands for this tick.
            e.header.t_sim_ns = m.header.t_sim_ns;
            rec.estimate(&e)?;
        }
        if k == n {
            break;
        }
        if ctrl.is_tick(k)
            && let Some(e) = &estimate
        {
            let (cmd, plan) = ctrl.step(e)?;
            if let Some(p) = &plan {
                rec.plan(p)?;
            }
            rec.command(&cmd)?;
            plant.apply(&cmd)?;
        }
        plant.advance();
        rec.flush(k)?;
        if k.is_multiple_of(hz) {
            pb.set_position(k / hz);
        }
    }
    pb.finish_and_clear();
    rec.finish(wall.elapsed().as_secs_f64(), None)
}
