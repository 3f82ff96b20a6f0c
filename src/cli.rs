//! The command line: raw arguments become a validated configuration before anything runs;
//! errors map to exit codes (2 = bad input, 1 = the run failed).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand};
use rcdpr_bridge::{Role, RunId};

use crate::scenario::{self, ScenarioError};

/// Fault-tolerant control and co-simulation of a reconfigurable cable-driven parallel robot.
#[derive(Debug, Parser)]
#[command(name = "rcdpr", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Scenario selection shared by every command that runs one.
#[derive(Debug, clap::Args)]
pub struct ScenarioArgs {
    /// Scenario file (TOML), e.g. scenarios/paper.toml.
    pub scenario: PathBuf,
    /// Override a scenario key before validation, e.g. `--set run.seed=3` or
    /// `--set failure[1].at_s=55` (an entry of `[[failure]]`, from 0; repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Load and validate a scenario; print the resolved configuration (defaults filled in).
    Validate(ScenarioArgs),
    /// Rebuild report.html from a run's timeseries.csv, metrics.json and scenario.toml.
    Report {
        /// The run's output directory.
        dir: PathBuf,
    },
    /// Run a scenario in one process, deterministic lockstep; write metrics.json,
    /// timeseries.csv, run.mcap and report.html into --out.
    Simulate {
        /// The scenario.
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Output directory.
        #[arg(long, default_value = "out/simulate")]
        out: PathBuf,
    },
    /// Run a scenario as separate processes over iceoryx2 (plant, estimator, controller,
    /// recorder); write the same outputs as `simulate` into --out.
    Launch(LaunchArgs),
    /// The plant role of a launched run (started by `launch`, or by hand for `--external`).
    Plant(RoleArgs),
    /// The estimator role of a launched run.
    Estimator(RoleArgs),
    /// The controller role of a launched run.
    Controller(RoleArgs),
    /// A recorder process for a launched run (the launcher records in a thread of its own;
    /// this is for a second recording or a launcher of another implementation).
    Recorder {
        /// The role's arguments.
        #[command(flatten)]
        role: RoleArgs,
        /// Output directory.
        #[arg(long, default_value = "out/recorder")]
        out: PathBuf,
    },
}

/// `--clock` and `--speed`: shorthands for `--set run.clock=…` and `--set run.speed=…`.
#[derive(Debug, clap::Args)]
pub struct ClockArgs {
    /// Clock: deterministic `lockstep` or wall-clock paced `realtime` (default: the scenario's).
    #[arg(long, value_parser = ["lockstep", "realtime"])]
    pub clock: Option<String>,
    /// Real-time factor for `--clock realtime` (default: the scenario's).
    #[arg(long)]
    pub speed: Option<f64>,
}

impl ClockArgs {
    /// The overrides they stand for, after the explicit `--set`s.
    pub fn overrides(&self, explicit: &[String]) -> Vec<String> {
        let mut v = explicit.to_vec();
        if let Some(c) = &self.clock {
            v.push(format!("run.clock={c}"));
        }
        if let Some(x) = self.speed {
            v.push(format!("run.speed={x}"));
        }
        v
    }
}

/// Arguments of a process role (`plant`, `estimator`, `controller`, `recorder`).
#[derive(Debug, clap::Args)]
pub struct RoleArgs {
    /// The scenario (the same file and overrides as the launcher's).
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// The run to join (the launcher prints it).
    #[arg(long)]
    pub run_id: String,
    /// Clock and speed.
    #[command(flatten)]
    pub clock: ClockArgs,
    /// Realtime start, wall ns since the UNIX epoch (default: derived from the launcher's
    /// `Running` status).
    #[arg(long)]
    pub t0_wall_ns: Option<u64>,
    /// Write the loop statistics (JSON) here before reporting `Done`.
    #[arg(long, hide = true)]
    pub timing_file: Option<PathBuf>,
    /// Longest wait for a peer in lockstep, and for the launcher's start, s.
    #[arg(long, hide = true, default_value_t = 20.0)]
    pub peer_timeout_s: f64,
}

/// Arguments of `rcdpr launch`.
#[derive(Debug, clap::Args)]
pub struct LaunchArgs {
    /// The scenario.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Output directory.
    #[arg(long, default_value = "out/launch")]
    pub out: PathBuf,
    /// Clock and speed.
    #[command(flatten)]
    pub clock: ClockArgs,
    /// Do not start this role: wait for a process that follows the contract to provide it
    /// (repeatable).
    #[arg(long, value_parser = ["plant", "estimator", "controller"])]
    pub external: Vec<String>,
    /// Short for `--external plant`.
    #[arg(long)]
    pub external_plant: bool,
    /// How long to wait for an external role, s.
    #[arg(long, default_value_t = 120.0)]
    pub external_timeout_s: f64,
    /// The run id (default: a fresh one; 1-64 characters from A-Z a-z 0-9 - _).
    #[arg(long)]
    pub run_id: Option<String>,
    /// CPU placement: `auto` (lockstep: the stage roles share one CPU, the recorder gets
    /// the others; realtime: none), `off`, or the CPU number for the stage roles.
    #[arg(long, default_value = "auto")]
    pub affinity: crate::launch::Affinity,
}

/// An error with the exit code it maps to.
#[derive(Debug)]
pub struct Failure {
    /// Process exit code.
    pub code: u8,
    /// What went wrong.
    pub error: anyhow::Error,
}

impl From<ScenarioError> for Failure {
    fn from(e: ScenarioError) -> Self {
        Failure { code: 2, error: e.into() }
    }
}

impl From<anyhow::Error> for Failure {
    fn from(error: anyhow::Error) -> Self {
        Failure { code: 1, error }
    }
}

/// Run the command line.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {:#}", f.error);
            ExitCode::from(f.code)
        }
    }
}

/// Dispatch one command.
pub fn run(cli: Cli) -> Result<(), Failure> {
    match cli.command {
        Command::Validate(a) => {
            let s = scenario::load(&a.scenario, &a.overrides)?;
            print!("# {} — valid; resolved configuration:\n{}", a.scenario.display(), s.to_toml());
            Ok(())
        }
        Command::Report { dir } => {
            let path = crate::report::write_report(&dir).map_err(|e| Failure { code: 2, error: e })?;
            println!("report: {}", path.display());
            Ok(())
        }
        Command::Simulate { scenario: a, out } => {
            let s = scenario::load(&a.scenario, &a.overrides)?;
            let (m, report) = crate::simulate::simulate(&s, &out)?;
            print_summary(&m);
            println!("report: {}", report.display());
            Ok(())
        }
        Command::Launch(a) => {
            let overrides = a.clock.overrides(&a.scenario.overrides);
            let s = scenario::load(&a.scenario.scenario, &overrides)?;
            let run = match &a.run_id {
                Some(id) => RunId::new(id).map_err(|e| Failure { code: 2, error: e.into() })?,
                None => RunId::fresh(),
            };
            let mut external: Vec<Role> = a.external.iter().filter_map(|r| Role::from_name(r)).collect();
            if a.external_plant {
                external.push(Role::Plant);
            }
            external.dedup();
            let opts = crate::launch::LaunchOptions {
                scenario_path: a.scenario.scenario.clone(),
                overrides,
                out: a.out.clone(),
                run,
                external,
                external_timeout: Duration::from_secs_f64(a.external_timeout_s.max(0.0)),
                startup_timeout: Duration::from_secs(60),
                max_silence: Duration::from_secs(30),
                affinity: a.affinity,
            };
            let (m, report) = crate::launch::launch(&s, &opts)?;
            print_summary(&m);
            println!("report: {}", report.display());
            Ok(())
        }
        Command::Plant(a) => run_role(Role::Plant, &a, None),
        Command::Estimator(a) => run_role(Role::Estimator, &a, None),
        Command::Controller(a) => run_role(Role::Controller, &a, None),
        Command::Recorder { role, out } => run_role(Role::Recorder, &role, Some(&out)),
    }
}

fn run_role(role: Role, a: &RoleArgs, out: Option<&std::path::Path>) -> Result<(), Failure> {
    let overrides = a.clock.overrides(&a.scenario.overrides);
    let s = scenario::load(&a.scenario.scenario, &overrides)?;
    let run = RunId::new(&a.run_id).map_err(|e| Failure { code: 2, error: e.into() })?;
    let mut opts = crate::roles::RoleOptions::new(run);
    opts.t0_wall_ns = a.t0_wall_ns;
    opts.timing_file = a.timing_file.clone();
    opts.peer_timeout = Duration::from_secs_f64(a.peer_timeout_s.max(0.0));
    match out {
        Some(dir) => crate::roles::run_recorder_role(&s, &opts, dir),
        None => crate::roles::run_stage_role(role, &s, &opts),
    }
}

/// The headline numbers of a run, one line each.
pub fn print_summary(m: &crate::record::Metrics) {
    let j = &m.judgement;
    println!(
        "{}: {:.1} s simulated in {:.2} s wall ({:.0}x real time), seed {}, noise {}",
        m.scenario, m.sim_time_s, m.wall_time_s, m.realtime_factor, m.seed, m.noise_scale
    );
    for f in &j.failures {
        let opt = |v: Option<f64>, unit: &str, scale: f64| {
            v.map_or("never".to_string(), |v| format!("{:.3} {unit}", v * scale))
        };
        println!(
            "  cable {} at {:.1} s: detected after {}, recovered in {}, rejoined {} along the path, max cross-track {:.2} mm in 5 s",
            f.cable,
            f.at_s,
            opt(f.detection_delay_s, "s", 1.0),
            opt(f.recovery_time_s, "s", 1.0),
            opt(f.rejoin_offset_m, "mm", 1e3),
            f.post_failure_max_cross_track_m * 1e3
        );
    }
    println!(
        "  cross-track rms {:.3} mm, max {:.3} mm (smoothed {:.3} mm); speed error rms {:.3} mm/s; min healthy tension {:.3} N",
        j.cross_track_rms_m * 1e3,
        j.cross_track_max_m * 1e3,
        j.cross_track_smoothed_max_m * 1e3,
        j.speed_rms_error_mps * 1e3,
        j.min_tension_healthy_n
    );
    println!(
        "  wrong mode {:.2} %, estimation rms {:.3} mm, path completed: {}{}",
        j.wrong_mode_fraction * 100.0,
        j.estimation_rms_m * 1e3,
        j.path_completed,
        j.completion_time_s.map_or(String::new(), |t| format!(" at {t:.1} s"))
    );
}
