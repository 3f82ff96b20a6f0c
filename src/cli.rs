//! The command line: raw arguments become a validated configuration before anything runs
//! (a bad flag or scenario value is refused by name, exit 2); errors map to the exit codes
//! of [`crate::exit::ExitCode`]. It uses every other module; none uses it.

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use rcdpr_bridge::{Role, RunId};

use crate::exit::{ExitCode, ExitError};
use crate::scenario;
use crate::summary::print_summary;
use crate::timeouts::{MAX_SECONDS, Timeouts, parse_seconds, seconds};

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
    Validate {
        /// The scenario.
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Print the initial state every role starts from (JSON: pose, joints) instead.
        #[arg(long)]
        initial: bool,
    },
    /// Make the outputs of a run whose recorder was killed readable: a finished run.mcap from
    /// every whole chunk of the cut one (kept as run.mcap.partial), timeseries.csv without a
    /// torn last line; print what was kept.
    Recover {
        /// The run's output directory.
        dir: PathBuf,
    },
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
        /// Refused: `simulate` runs unpaced, as fast as it can; watch a run live with
        /// `rcdpr launch --clock realtime --live HOST:PORT`.
        #[arg(long, value_name = "HOST:PORT")]
        live: Option<String>,
    },
    /// Run a scenario over a grid of scenario values and seeds (the cross product), each run
    /// an `rcdpr simulate` in a child process of its own, in parallel; judge every run
    /// against the scenario's requirements table; write sweep.csv and sweep.html into --out and
    /// print the verdict table. Finished runs are not redone.
    Sweep(SweepArgs),
    /// A sweep over a channel impairment, the channels and the controller designs: per
    /// design and channel, the largest impairment at which the design held (every check's
    /// pass rate over the seeds ≥ the requirements' pass_rate); stress.csv and stress.html
    /// in --out.
    Stress(StressArgs),
    /// Run a scenario as separate processes over iceoryx2 (plant, estimator, controller,
    /// recorder); write the same outputs as `simulate` into --out.
    Launch(LaunchArgs),
    /// The plant role of a launched run (started by `launch`, or by hand for `--external`).
    Plant(RoleArgs),
    /// The estimator role of a launched run.
    Estimator(RoleArgs),
    /// The controller role of a launched run.
    Controller(RoleArgs),
    /// Our plant as an FMU.
    #[command(subcommand)]
    Fmu(FmuCommand),
    /// Benchmarks of the machinery.
    #[command(subcommand)]
    Bench(BenchCommand),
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

/// `rcdpr bench …`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Latency of the iceoryx2 transport with the wire's payloads (one-way plant → estimator,
    /// round trip plant → estimator → controller → plant), event-driven and busy-polling,
    /// against a plain iceoryx2 ping-pong of the same sizes; writes ipc.json and ipc.svg.
    Ipc {
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Measured round trips per series (in 4 rounds, each after a warm-up of 200).
        #[arg(long, default_value_t = crate::bench_ipc::DEFAULT_SAMPLES, value_parser = parse_samples)]
        samples: usize,
    },
}

/// `--samples`: 1 to 10 million.
fn parse_samples(v: &str) -> Result<usize, String> {
    match v.parse::<usize>() {
        Ok(n) if (1..=10_000_000).contains(&n) => Ok(n),
        _ => Err(format!("{v} is not a sample count from 1 to 10000000")),
    }
}

/// Where and how a sweep runs (`rcdpr sweep`, `rcdpr stress`).
#[derive(Debug, clap::Args)]
pub struct ExecArgs {
    /// Output directory: one sub-directory per run, named from its grid values and seed.
    #[arg(long)]
    pub out: PathBuf,
    /// Runs at a time (default: SLURM_CPUS_PER_TASK inside a Slurm job, else the number of CPUs).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub jobs: Option<u32>,
    /// Run only the I-th of N deterministic slices (I/N, I from 1) and write its rows to
    /// sweep.shard-I-of-N.csv (stress.shard-…); the same command without --shard on a directory holding
    /// every shard's runs runs nothing more and writes the whole table. `slurm`: the slice of the Slurm
    /// job-array task this runs in (sbatch --array=1-N; examples/slurm/).
    #[arg(long, value_name = "I/N|slurm")]
    pub shard: Option<crate::sweep::batch::ShardArg>,
    /// Exit with status 1 when a requirement is not met in some run.
    #[arg(long)]
    pub check: bool,
    /// Keep each run's run.mcap (by default removed when the run has finished; the paper
    /// run's is ≈ 143 MB with zstd chunks).
    #[arg(long)]
    pub keep_mcap: bool,
}

/// Arguments of `rcdpr sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// The scenario, and overrides every run gets before the grid's.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Seeds: N (seeds 1 to N), A..B (both included: 1..10 is ten seeds) or A,B,C
    /// (default: the scenario's run.seed).
    #[arg(long)]
    pub seeds: Option<String>,
    /// A grid axis: any scenario key in --set syntax and its values, KEY=V1,V2,… (commas
    /// inside [..] or quotes do not split; repeatable: the runs are the cross product).
    #[arg(long = "grid", value_name = "KEY=V1,V2,…")]
    pub grid: Vec<String>,
    /// Output, parallelism, slice.
    #[command(flatten)]
    pub exec: ExecArgs,
}

/// Arguments of `rcdpr stress`.
#[derive(Debug, clap::Args)]
pub struct StressArgs {
    /// The scenario, and overrides every run gets.
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// The channels impaired, each in runs of its own (a list): measurement (plant →
    /// estimator), estimate (estimator → controller), command (controller → plant), or
    /// all: the impairment split over the three links so that the chain sees it — the
    /// delay and the jitter in whole ms when the total is whole, the remainder to the
    /// earlier links in the order measurement, estimate, command (20 ms → 7/7/6, 5 →
    /// 2/2/1), in thirds otherwise; the drop probability per link 1 − (1 − p)^(1/3), so a
    /// sample's chain is lost with probability p; --every on the measurement link.
    #[arg(long, default_value = "estimate")]
    pub channel: String,
    /// Fixed delays, ms (ascending list).
    #[arg(long, default_value = "0")]
    pub delay_ms: String,
    /// Extra delays drawn per sample, ms (ascending list): uniform on [0, j] or
    /// exponential with mean j (--jitter).
    #[arg(long, default_value = "0")]
    pub jitter_ms: String,
    /// The distribution of the extra delay.
    #[arg(long, default_value = "uniform", value_parser = crate::sweep::stress::JITTERS)]
    pub jitter: String,
    /// Probabilities that a sample is lost (ascending list).
    #[arg(long, default_value = "0")]
    pub drop: String,
    /// Decimation: only every n-th sample passes.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    pub every: u32,
    /// The controller designs: paper (the paper's LQR, delay_compensation = "none") and
    /// predict (the delay-tolerant one).
    #[arg(long, default_value = "paper,predict")]
    pub designs: String,
    /// Seeds: N (seeds 1 to N), A..B (both included) or A,B,C. Default 30: enough runs for
    /// a pass rate's interval to say something (30 of 30: 88.6–100 %).
    #[arg(long, default_value = "30")]
    pub seeds: String,
    /// Output, parallelism, slice.
    #[command(flatten)]
    pub exec: ExecArgs,
}

/// `rcdpr fmu …`.
#[derive(Debug, Subcommand)]
pub enum FmuCommand {
    /// Package the plant as an FMI 2.0 or 3.0 Co-Simulation FMU (the shared library is built
    /// by `cargo build --release`, beside this executable).
    Export {
        /// FMI version.
        #[arg(long, value_parser = ["2", "3"])]
        fmi: String,
        /// Output file, e.g. rcdpr_plant.fmu.
        #[arg(long)]
        out: PathBuf,
        /// The shared library (default: librcdpr_fmu.so next to this executable, or in its
        /// `deps/` directory, where cargo builds it with this binary).
        #[arg(long)]
        lib: Option<PathBuf>,
    },
}

/// `--clock` and `--speed`: shorthands for `--set run.clock=…` and `--set run.speed=…`.
#[derive(Debug, clap::Args)]
pub struct ClockArgs {
    /// Clock: deterministic `lockstep` or wall-clock paced `realtime` (default: the scenario's).
    #[arg(long, value_parser = ["lockstep", "realtime"])]
    pub clock: Option<String>,
    /// Real-time factor for `--clock realtime`, from 0.001 to 1000 (default: the scenario's).
    #[arg(long, value_parser = parse_speed)]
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

/// A clap value parser for `--speed`: a real-time factor in [`scenario::SPEED_RANGE`] (the
/// range `run.speed` is validated against; NaN and infinity are refused here, not as a
/// string the scenario then fails to read as a number).
fn parse_speed(v: &str) -> Result<f64, String> {
    let (lo, hi) = scenario::SPEED_RANGE;
    match v.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && (lo..=hi).contains(&x) => Ok(x),
        _ => Err(format!("{v} is not a real-time factor from {lo} to {hi}")),
    }
}

/// The latest `--t0-mono-ns` accepted: a start more than [`MAX_SECONDS`] (one day) after
/// now is a mistake, and near `u64::MAX` the deadlines `t0 + t / speed` overflow.
fn check_t0(t0_mono_ns: Option<u64>) -> Result<Option<u64>, ExitError> {
    let Some(t0) = t0_mono_ns else { return Ok(None) };
    let now = rcdpr_bridge::mono_now_ns();
    let latest = now.saturating_add((MAX_SECONDS * 1e9) as u64);
    if t0 > latest {
        return Err(ExitError::msg(
            ExitCode::BadInput,
            format!("--t0-mono-ns {t0}: expected a CLOCK_MONOTONIC time in ns at most one day from now (now: {now})"),
        ));
    }
    Ok(Some(t0))
}

/// `--run-id`, validated, or an error naming the flag.
fn run_id(id: &str) -> Result<RunId, ExitError> {
    RunId::new(id).map_err(|e| ExitError::msg(ExitCode::BadInput, format!("--run-id: {e}")))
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
    /// Realtime start, `CLOCK_MONOTONIC` ns (default: the launcher's `Running` status says).
    #[arg(long)]
    pub t0_mono_ns: Option<u64>,
    /// Write the loop statistics (JSON) here before reporting `Done`.
    #[arg(long, hide = true)]
    pub timing_file: Option<PathBuf>,
    /// Longest wait for a peer's sample in lockstep, and for the launcher's start, s.
    #[arg(long, default_value_t = 20.0, value_parser = parse_seconds)]
    pub peer_timeout_s: f64,
    /// The launcher that started this process: the role dies with it (set by the launcher).
    #[arg(long, hide = true, value_parser = clap::value_parser!(u32).range(1..))]
    pub launcher_pid: Option<u32>,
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
    #[arg(long, default_value_t = 120.0, value_parser = parse_seconds)]
    pub external_timeout_s: f64,
    /// How long the roles the launcher starts may take to get ready, s.
    #[arg(long, default_value_t = 60.0, value_parser = parse_seconds)]
    pub startup_timeout_s: f64,
    /// Longest wait of a lockstep role for a peer's sample, s.
    #[arg(long, default_value_t = 20.0, value_parser = parse_seconds)]
    pub peer_timeout_s: f64,
    /// Lockstep: a running role whose status heartbeat is silent this long counts as hung,
    /// s (realtime: 50 ms, or more at low speeds — see `src/timeouts.rs`).
    #[arg(long, default_value_t = 3.0, value_parser = parse_seconds)]
    pub max_silence_s: f64,
    /// Start this program for a role instead of `rcdpr <role>`, supervised like our own
    /// (`ROLE=PROGRAM`, repeatable); it gets the arguments `rcdpr <role>` would get.
    #[arg(long, value_name = "ROLE=PROGRAM")]
    pub role_exec: Vec<String>,
    /// The run id (default: a fresh one; 1-64 characters from A-Z a-z 0-9 - _).
    #[arg(long)]
    pub run_id: Option<String>,
    /// CPU placement: `auto` (lockstep: the stage roles share one CPU, the recorder gets
    /// the others; realtime: none), `off`, or the CPU number for the stage roles. Default:
    /// the scenario's `realtime.affinity` (itself `auto` by default).
    #[arg(long)]
    pub affinity: Option<crate::launch::Affinity>,
    /// Serve the run live to Foxglove at this `host:port` (e.g. `127.0.0.1:8765`; port 0:
    /// any free port, printed on stderr): the recording's channels over the Foxglove
    /// WebSocket protocol. Default: the scenario's `live.address` (none: not served).
    #[arg(long, value_name = "HOST:PORT")]
    pub live: Option<String>,
}

/// Run the command line.
pub fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::Done.into(),
        Err(f) => {
            // One write: standard error is unbuffered, and the roles of a run share it.
            let _ = std::io::Write::write_all(&mut std::io::stderr(), format!("error: {:#}\n", f.error).as_bytes());
            f.code.into()
        }
    }
}

fn bad_input(e: impl Into<anyhow::Error>) -> ExitError {
    ExitError::new(ExitCode::BadInput, e)
}

/// Dispatch one command.
pub fn run(cli: Cli) -> Result<(), ExitError> {
    match cli.command {
        Command::Validate { scenario: a, initial } => {
            let s = scenario::load(&a.scenario, &a.overrides)?;
            if initial {
                let init = rcdpr_core::Assembly::initial(&s.run_config())?;
                println!("{}", serde_json::to_string_pretty(&init.to_json()).map_err(ExitError::failed)?);
            } else {
                print!("# {} — valid; resolved configuration:\n{}", a.scenario.display(), s.to_toml());
            }
            if s.file.plant.kind == scenario::PlantKind::Fmu {
                // Open the FMU as the plant role will (unpack, map, instantiate, start values,
                // initialise), so a bad FMU or map is found before any run.
                let run = s.run_config();
                let init = rcdpr_core::Assembly::initial(&run)?;
                let (_, summary) = rcdpr_core::HostedPlant::new(&run, &init, None).map_err(bad_input)?;
                if let Some(f) = summary {
                    let j = serde_json::to_string_pretty(&f.to_json()).map_err(ExitError::failed)?;
                    let text = j.lines().map(|l| format!("# {l}")).collect::<Vec<_>>().join("\n");
                    println!("# plant FMU: opened, instantiated and initialised:\n{text}");
                }
            }
            Ok(())
        }
        Command::Recover { dir } => {
            print!("{}", crate::recover::recover(&dir)?.report());
            Ok(())
        }
        Command::Report { dir } => {
            let path = crate::report::write_report(&dir).map_err(bad_input)?;
            println!("report: {}", path.display());
            Ok(())
        }
        Command::Simulate { scenario: a, out, live } => {
            if let Some(addr) = live {
                return Err(ExitError::msg(
                    ExitCode::BadInput,
                    format!(
                        "--live {addr}: `rcdpr simulate` serves nothing live (it runs unpaced, as fast as it can, \
                         in one process); watch a run with `rcdpr launch --clock realtime --live {addr}`"
                    ),
                ));
            }
            let s = scenario::load(&a.scenario, &a.overrides)?;
            // Bad input (exit 2) when --out cannot take the run; `simulate` checks it too.
            crate::outdir::check(&out, &s)?;
            let (m, report) = crate::simulate::simulate(&s, &out)?;
            print_summary(&m);
            println!("report: {}", report.display());
            Ok(())
        }
        Command::Sweep(a) => {
            let axes = a.grid.iter().map(|g| crate::sweep::parse_grid(g)).collect::<anyhow::Result<Vec<_>>>();
            let seeds = a.seeds.as_deref().map(crate::sweep::parse_seeds).transpose().map_err(bad_input)?;
            let spec = crate::sweep::SweepSpec {
                scenario: a.scenario.scenario.clone(),
                sets: a.scenario.overrides.clone(),
                axes: axes.map_err(bad_input)?,
                seeds,
            };
            run_sweep(&spec, &a.exec, None)
        }
        Command::Stress(a) => {
            use crate::sweep::stress;
            let spec = stress::StressSpec {
                scenario: a.scenario.scenario.clone(),
                sets: a.scenario.overrides.clone(),
                channels: stress::parse_channels(&a.channel).map_err(bad_input)?,
                delay_ms: stress::parse_numbers("--delay-ms", &a.delay_ms, (0.0, 1e4)).map_err(bad_input)?,
                jitter_ms: stress::parse_numbers("--jitter-ms", &a.jitter_ms, (0.0, 1e4)).map_err(bad_input)?,
                jitter: a.jitter.clone(),
                drop_prob: stress::parse_numbers("--drop", &a.drop, (0.0, 1.0)).map_err(bad_input)?,
                every: a.every,
                designs: stress::parse_designs(&a.designs).map_err(bad_input)?,
                seeds: crate::sweep::parse_seeds(&a.seeds).map_err(bad_input)?,
            };
            let stressed = spec.sweep_spec(&a.exec.out).map_err(bad_input)?;
            run_sweep(&stressed.sweep, &a.exec, Some((&spec, stressed.first)))
        }
        Command::Launch(a) => {
            let overrides = a.clock.overrides(&a.scenario.overrides);
            let s = scenario::load(&a.scenario.scenario, &overrides)?;
            let run = match &a.run_id {
                Some(id) => run_id(id)?,
                None => RunId::fresh(),
            };
            let mut external: Vec<Role> = a.external.iter().filter_map(|r| Role::from_name(r)).collect();
            if a.external_plant {
                external.push(Role::Plant);
            }
            external.dedup();
            let timeouts = Timeouts {
                peer: seconds("--peer-timeout-s", a.peer_timeout_s).map_err(bad_input)?,
                startup: seconds("--startup-timeout-s", a.startup_timeout_s).map_err(bad_input)?,
                external: seconds("--external-timeout-s", a.external_timeout_s).map_err(bad_input)?,
                max_silence: seconds("--max-silence-s", a.max_silence_s).map_err(bad_input)?,
                ..Timeouts::default()
            };
            let mut role_exec = Vec::new();
            for spec in &a.role_exec {
                let parsed = spec.split_once('=').and_then(|(r, p)| {
                    Role::from_name(r).filter(|r| crate::launch::STAGES.contains(r)).map(|r| (r, PathBuf::from(p)))
                });
                match parsed {
                    Some((r, p)) if !p.as_os_str().is_empty() => role_exec.push((r, p)),
                    _ => {
                        return Err(ExitError::msg(
                            ExitCode::BadInput,
                            format!(
                                "--role-exec {spec:?}: expected ROLE=PROGRAM with ROLE one of plant, estimator, controller"
                            ),
                        ));
                    }
                }
            }
            let opts = crate::launch::LaunchOptions {
                out: a.out.clone(),
                run,
                external,
                timeouts,
                role_exec,
                affinity: a.affinity.unwrap_or_else(|| crate::launch::Affinity::of_setting(&s.file.realtime.affinity)),
                live: crate::live::LiveOptions::of(&s, a.live.as_deref())?,
            };
            let (m, report) = crate::launch::launch(&s, &opts)?;
            print_summary(&m);
            println!("report: {}", report.display());
            Ok(())
        }
        Command::Fmu(FmuCommand::Export { fmi, out, lib }) => {
            let v = if fmi == "2" { rcdpr_fmu::FmiVersion::V2 } else { rcdpr_fmu::FmiVersion::V3 };
            let lib = match lib {
                Some(l) => l,
                None => {
                    // Cargo builds the library with this binary (a dependency, in `deps/`);
                    // `cargo build -p rcdpr-fmu` also puts it next to the binary.
                    let exe = std::env::current_exe().map_err(ExitError::failed)?;
                    let beside = exe.with_file_name("librcdpr_fmu.so");
                    let in_deps = exe.with_file_name("deps").join("librcdpr_fmu.so");
                    if beside.is_file() || !in_deps.is_file() { beside } else { in_deps }
                }
            };
            if !lib.is_file() {
                return Err(ExitError::msg(
                    ExitCode::BadInput,
                    format!(
                        "{}: no such shared library; build it with `cargo build --release -p rcdpr-fmu`",
                        lib.display()
                    ),
                ));
            }
            rcdpr_fmu::package(v, &lib, &out).map_err(bad_input)?;
            println!("fmu: {}", out.display());
            Ok(())
        }
        Command::Bench(BenchCommand::Ipc { out, samples }) => {
            // Before the minutes of measuring: --out must take ipc.json and ipc.svg.
            crate::outdir::check_room(&out, 1 << 20)?;
            let path = crate::bench_ipc::bench_ipc(&out, samples)?;
            println!("wrote {}", path.display());
            Ok(())
        }
        Command::Plant(a) => run_role(Role::Plant, &a, None),
        Command::Estimator(a) => run_role(Role::Estimator, &a, None),
        Command::Controller(a) => run_role(Role::Controller, &a, None),
        Command::Recorder { role, out } => run_role(Role::Recorder, &role, Some(&out)),
    }
}

/// Plan, run (what is not done already), judge, write the table and print the verdict;
/// `stress` (its spec and first appended impairment entry): the stress test's overrides per
/// grid point, files and verdict.
fn run_sweep(
    spec: &crate::sweep::SweepSpec,
    a: &ExecArgs,
    stress: Option<(&crate::sweep::stress::StressSpec, usize)>,
) -> Result<(), ExitError> {
    use crate::sweep::{self, stress as st};
    let spec_run = sweep::without_recording_unless(spec, a.keep_mcap);
    let plan = match stress {
        Some((s, first)) => sweep::Plan::with_point_sets(&spec_run, &|p| s.point_sets(first, p)),
        None => sweep::Plan::new(&spec_run),
    }
    .map_err(bad_input)?;
    let stress = stress.is_some();
    // Creatable and writable before any run starts (each run's `rcdpr simulate` checks the
    // room for its own outputs).
    crate::outdir::check_room(&a.out, crate::outdir::OTHER_OUTPUTS_BYTES)?;
    let env = |name: &str| std::env::var(name).ok();
    let shard = a.shard.map(|s| s.resolve(env)).transpose().map_err(|e| ExitError::msg(ExitCode::BadInput, e))?;
    let jobs = a.jobs.map_or_else(
        || sweep::batch::default_jobs(env, std::thread::available_parallelism().map_or(1, |n| n.get())),
        |j| j as usize,
    );
    let opts = sweep::ExecOptions { out: a.out.clone(), jobs, shard, exe: None, verbose: true, keep_mcap: a.keep_mcap };
    let outcome = sweep::execute(&plan, &opts).map_err(|e| match e {
        sweep::SweepError::Foreign(f) => ExitError::new(ExitCode::BadInput, f),
        sweep::SweepError::Failed(e) => ExitError::new(ExitCode::Failed, e),
    })?;
    let stem = if stress { "stress" } else { "sweep" };
    let name = spec.scenario.file_stem().map_or("scenario".into(), |s| s.to_string_lossy().into_owned());
    let t = &outcome.table;
    let write = |file: String, text: String| -> Result<PathBuf, ExitError> {
        let p = a.out.join(file);
        std::fs::write(&p, text)
            .map_err(|e| ExitError::msg(ExitCode::Failed, format!("write {}: {e}", p.display())))?;
        Ok(p)
    };
    let csv = write(sweep::csv_name(stem, shard), t.to_csv())?;
    print!("{}", t.verdict());
    if stress {
        print!("{}", st::verdict(t));
    }
    println!(
        "{stem}: {} runs in {:.2} s wall ({} done already, {} jobs)",
        outcome.ran, outcome.wall_s, outcome.done_already, jobs
    );
    println!("table: {}", csv.display());
    if shard.is_none() {
        let html = if stress { crate::report::stress_html(t, &name) } else { crate::report::sweep_html(t, &name) };
        println!("report: {}", write(format!("{stem}.html"), html)?.display());
    }
    if outcome.failed > 0 {
        return Err(ExitError::msg(
            ExitCode::Failed,
            format!("{} runs failed (their simulate.log in {} says why)", outcome.failed, a.out.display()),
        ));
    }
    let unmet = t.rows.iter().filter(|r| !r.all_met()).count();
    if a.check && unmet > 0 {
        return Err(ExitError::msg(ExitCode::Failed, format!("--check: requirements not met in {unmet} runs")));
    }
    Ok(())
}

fn run_role(role: Role, a: &RoleArgs, out: Option<&std::path::Path>) -> Result<(), ExitError> {
    if let Some(pid) = a.launcher_pid {
        crate::launch::die_with_launcher(pid)?;
    }
    let overrides = a.clock.overrides(&a.scenario.overrides);
    let s = scenario::load(&a.scenario.scenario, &overrides)?;
    let run = run_id(&a.run_id)?;
    let mut opts = crate::roles::RoleOptions::new(run);
    opts.t0_mono_ns = check_t0(a.t0_mono_ns)?;
    opts.timing_file = a.timing_file.clone();
    opts.timeouts.peer = seconds("--peer-timeout-s", a.peer_timeout_s).map_err(bad_input)?;
    opts.scenario_dir =
        a.scenario.scenario.parent().map(|p| if p.as_os_str().is_empty() { ".".into() } else { p.into() });
    match out {
        Some(dir) => crate::roles::recorder::run_recorder_role(&s, &opts, dir),
        None => crate::roles::run_stage_role(role, &s, &opts, &mut crate::roles::NoHooks),
    }
}
