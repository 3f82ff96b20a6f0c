//! `rcdpr simulate`: the three stages stepped in one thread in deterministic lockstep (sim
//! time only), over in-memory ports, with the recorder's join consuming every sample as it
//! is sent — the run-time core's [`rcdpr_core::run_local`] with the run's [`Recorder`] as
//! its sink.
//!
//! Its errors carry their exit code ([`ExitError`]): taken from the core's error where it
//! arises, bad input for an `--out` that cannot take the run, a failed run for an output
//! that cannot be written.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rcdpr_bridge::RunId;
use rcdpr_core::{Assembly, LocalFailure, run_local};

use crate::exit::ExitError;
use crate::record::{Metrics, Recorder};
use crate::scenario::Scenario;
use crate::summary::progress;

/// Run a scenario in one process; write every output into `out`.
pub fn simulate(s: &Scenario, out: &Path) -> Result<(Metrics, PathBuf), ExitError> {
    let wall = Instant::now();
    // One thread in sim time is lockstep whatever the scenario's clock says (metrics.json
    // and the recording say so too).
    let mut s = s.clone();
    s.file.run.clock = crate::scenario::ClockKind::Lockstep;
    let s = &s;
    let parts = Assembly::of(&s.run_config())?;
    let sched = parts.schedule;
    // An FMU plant is unpacked in the output directory (removed when the plant is dropped).
    crate::outdir::check(out, s)?;
    let (plant, _) = parts.plant(Some(out))?;
    let run = RunId::new(&format!("simulate-{}", s.name.replace(|c: char| !c.is_ascii_alphanumeric(), "-")))
        .map_err(ExitError::failed)?;
    let hz = s.file.rates.plant_hz.round() as u64;
    let pb = progress(sched.last_tick() / hz.max(1), &format!("simulate {}", s.name));
    let ran = run_local(
        &parts,
        plant,
        || Recorder::create(s, out, &run),
        |k| {
            if k.is_multiple_of(hz) {
                pb.set_position(k / hz);
            }
        },
    );
    pb.finish_and_clear();
    match ran? {
        Ok(rec) => rec.recorder.finish(wall.elapsed().as_secs_f64(), None).map_err(ExitError::failed),
        Err(LocalFailure { error, tick: at, recording }) => {
            let error = ExitError::from(error);
            // A stage error or an output that cannot be written (a full disk): the outputs up
            // to here, with the `fault` object, as `launch` writes them.
            let fault = serde_json::json!({
                "process": "simulate",
                "kind": "failed",
                "last_completed_tick": at.checked_sub(1),
                "last_completed_t_s": at.checked_sub(1).map(|k| sched.t_ns(k) as f64 * 1e-9),
                "message": format!("{:#}", error.error),
            });
            match recording.recorder.finish_with(wall.elapsed().as_secs_f64(), None, Some(fault)) {
                Ok(_) => eprintln!("the outputs up to the fault are in {} (metrics.json has the fault)", out.display()),
                Err(err) => eprintln!("could not write every output up to the fault into {}: {err:#}", out.display()),
            }
            Err(error)
        }
    }
}
