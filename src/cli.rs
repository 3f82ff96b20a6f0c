//! The command line: raw arguments become a validated configuration before anything runs;
//! errors map to exit codes (2 = bad input, 1 = the run failed).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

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
    /// Override a scenario key before validation, e.g. `--set run.seed=3` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Load and validate a scenario; print the resolved configuration (defaults filled in).
    Validate(ScenarioArgs),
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
        Command::Simulate { scenario: a, out } => {
            let s = scenario::load(&a.scenario, &a.overrides)?;
            let (m, report) = crate::simulate::simulate(&s, &out)?;
            print_summary(&m);
            println!("report: {}", report.display());
            Ok(())
        }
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
