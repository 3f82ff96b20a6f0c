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
    }
}
