//! `rcdpr sweep` and `rcdpr stress`: many runs of one scenario, judged against its
//! requirements ([`crate::requirements`]).
//!
//! A sweep is the cross product of grid axes (`--grid key=v1,v2,…`, any scenario key in
//! `--set` syntax) and seeds (`--seeds`), each run an `rcdpr simulate` of the resolved
//! scenario in a child process of its own, in one sub-directory of `--out` named from its
//! grid values and seed. Child processes rather than threads: a run that panics or aborts
//! takes only itself down (its row says so, the others go on), each run's outputs are
//! those of `rcdpr simulate` by construction, and its memory is returned when it ends;
//! starting a process costs milliseconds against a run's seconds.
//!
//! When a run's requirements ask for the §6.3 comparison (`requirements.ff_only`), the
//! sweep also runs the paired feedforward-only run (the run's overrides, then
//! `requirements.ff_only_set`); runs whose feedforward-only scenario resolves to the same
//! configuration share one (e.g. a grid over `rates.lqr_hz`), in a directory named
//! `ff-only,<the first such run's name>`. Grid points whose runs resolve to the same
//! configuration (e.g. every channel of a stress test at zero impairment) share one run
//! too, in the first such point's directory.
//!
//! Each run directory keeps what `rcdpr simulate` wrote but `run.mcap`: without
//! `--keep-mcap` the runs record no channel ([`without_recording_unless`]) and the empty
//! file is removed once the run has finished (`keep_mcap`): ten paper seeds with their
//! feedforward-only runs would otherwise write ≈ 4 GB of recordings.
//!
//! Resumable: a run directory with a complete `metrics.json` (one that parses) is not run
//! again — unless its `scenario.toml` is not the configuration the sweep would run there,
//! which is refused (another sweep's directory). `--shard i/n` runs the i-th of n
//! deterministic slices (the groups of runs sharing a feedforward-only run, dealt round
//! robin) and writes its rows to `sweep.shard-i-of-n.csv`; the same command without
//! `--shard` on a directory holding every shard's run directories runs nothing more and
//! writes the whole `sweep.csv` and `sweep.html`.
//!
//! The plan — grid axes, seeds, the runs they make, shards — is built in `plan` (its items
//! are re-exported here); this module runs a plan's shard in child processes, skips what
//! is done already, and reads and judges the results.

mod plan;
pub mod stress;
pub mod table;

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result, bail};

use crate::requirements::judge;
pub use plan::{
    Axis, AxisValue, NO_RECORDING, Plan, PlannedRun, Shard, SweepSpec, Task, parse_grid, parse_seeds, run_name,
    without_recording_unless,
};
use rcdpr_core::metrics::Metrics;
use table::{Row, RunStatus, Table};

/// How to run it.
#[derive(Clone, Debug)]
pub struct ExecOptions {
    /// Output directory.
    pub out: PathBuf,
    /// Runs at a time.
    pub jobs: usize,
    /// Only this slice.
    pub shard: Option<Shard>,
    /// The `rcdpr` binary each run is (default: this one).
    pub exe: Option<PathBuf>,
    /// Print a line per finished run.
    pub verbose: bool,
    /// Keep each run's `run.mcap` (by default removed once the run has finished: the
    /// table needs `metrics.json` only, and the paper run's recording is ≈ 143 MB).
    pub keep_mcap: bool,
}

/// A run directory's state.
#[derive(Debug)]
pub enum Done {
    /// A complete `metrics.json` of this configuration.
    Yes(Box<Metrics>),
    /// Not (completely) run.
    No,
}

/// A run directory holding a finished run of another configuration (bad input: `--out`).
#[derive(Debug, thiserror::Error)]
#[error(
    "{} holds a finished run of another configuration than this sweep's (its scenario.toml differs): use another \
     --out, or remove that directory",
    .0.display()
)]
pub struct ForeignRun(pub PathBuf);

/// Why a sweep could not be carried out: a directory of `--out` that belongs to another
/// sweep (bad input), or anything else (a run that could not be started, a file that could
/// not be written).
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// `--out` holds a finished run of another configuration.
    #[error(transparent)]
    Foreign(#[from] ForeignRun),
    /// Anything else.
    #[error(transparent)]
    Failed(#[from] anyhow::Error),
}

/// Whether `dir` holds a finished run of `task`: its `metrics.json` parses. An error if it
/// does but its `scenario.toml` is another configuration.
pub fn done(dir: &Path, task: &Task) -> Result<Done, ForeignRun> {
    let Ok(text) = std::fs::read_to_string(dir.join("metrics.json")) else { return Ok(Done::No) };
    let Ok(m) = serde_json::from_str::<Metrics>(&text) else { return Ok(Done::No) };
    let written = std::fs::read_to_string(dir.join("scenario.toml")).unwrap_or_default();
    if written != task.expected {
        return Err(ForeignRun(dir.to_path_buf()));
    }
    Ok(Done::Yes(Box::new(m)))
}

/// Run `rcdpr simulate` for `task` into `dir`, output into `dir/simulate.log`.
fn run_child(exe: &Path, scenario: &Path, task: &Task, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("create {}", dir.display()))?;
    // A stale metrics.json of an interrupted attempt must not count as done.
    let _ = std::fs::remove_file(dir.join("metrics.json"));
    let log_path = dir.join("simulate.log");
    let log = std::fs::File::create(&log_path).with_context(|| format!("create {}", log_path.display()))?;
    let mut cmd = Command::new(exe);
    cmd.arg("simulate").arg(scenario);
    for s in &task.sets {
        cmd.arg("--set").arg(s);
    }
    cmd.arg("--out").arg(dir);
    cmd.stdin(Stdio::null()).stdout(log.try_clone()?).stderr(log);
    let status = cmd.status().with_context(|| format!("start {}", exe.display()))?;
    if !status.success() {
        let log = std::fs::read_to_string(&log_path).unwrap_or_default();
        let tail: Vec<&str> = log.lines().rev().take(3).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        bail!("{status}: {}", tail.join(" / "));
    }
    Ok(())
}

/// What a sweep did.
#[derive(Debug)]
pub struct Outcome {
    /// One row per grid run of the shard.
    pub table: Table,
    /// Runs (grid and feedforward-only) found finished.
    pub done_already: usize,
    /// Runs started.
    pub ran: usize,
    /// Runs that failed.
    pub failed: usize,
    /// Wall time, s.
    pub wall_s: f64,
}

/// Run the plan's shard (what is not done already), `jobs` at a time; then read every
/// run's metrics and judge them.
pub fn execute(plan: &Plan, opts: &ExecOptions) -> Result<Outcome, SweepError> {
    let t0 = Instant::now();
    let exe = match &opts.exe {
        Some(e) => e.clone(),
        None => std::env::current_exe().context("the rcdpr binary")?,
    };
    std::fs::create_dir_all(&opts.out).with_context(|| format!("create {}", opts.out.display()))?;
    let (runs, ffs) = plan.shard(opts.shard);
    // Feedforward-only runs first within their group, so pairs finish together.
    let mut tasks: Vec<&Task> = Vec::new();
    let mut queued = vec![false; plan.ff_only.len()];
    // Grid points resolving to the same configuration share one task: run it once.
    let mut queued_runs: HashSet<&str> = HashSet::new();
    for &i in &runs {
        if let Some(k) = plan.runs[i].ff_only
            && !queued[k]
        {
            queued[k] = true;
            tasks.push(&plan.ff_only[k]);
        }
        if queued_runs.insert(&plan.runs[i].task.name) {
            tasks.push(&plan.runs[i].task);
        }
    }
    debug_assert_eq!(tasks.len(), queued_runs.len() + ffs.len());
    let mut todo = Vec::new();
    let mut done_already = 0;
    for t in &tasks {
        match done(&opts.out.join(&t.name), t)? {
            Done::Yes(_) => done_already += 1,
            Done::No => todo.push(*t),
        }
    }
    if opts.verbose {
        let shard = opts.shard.map_or(String::new(), |s| format!(" (shard {}/{})", s.index, s.count));
        println!(
            "sweep{shard}: {} runs, {done_already} done already, {} to run, {} at a time",
            tasks.len(),
            todo.len(),
            opts.jobs.min(todo.len()).max(1)
        );
    }
    let failures: Mutex<HashMap<String, String>> = Mutex::new(HashMap::new());
    let next = Mutex::new(0usize);
    let finished = Mutex::new(0usize);
    std::thread::scope(|scope| {
        for _ in 0..opts.jobs.max(1).min(todo.len()) {
            scope.spawn(|| {
                loop {
                    let i = {
                        let mut n = next.lock().unwrap_or_else(|e| e.into_inner());
                        let i = *n;
                        *n += 1;
                        i
                    };
                    let Some(t) = todo.get(i) else { break };
                    let started = Instant::now();
                    let dir = opts.out.join(&t.name);
                    let r = run_child(&exe, &plan.scenario, t, &dir);
                    if r.is_ok() && !opts.keep_mcap {
                        let _ = std::fs::remove_file(dir.join("run.mcap"));
                    }
                    let mut k = finished.lock().unwrap_or_else(|e| e.into_inner());
                    *k += 1;
                    let took = started.elapsed().as_secs_f64();
                    match r {
                        Ok(()) if opts.verbose => println!("[{}/{}] {}: {took:.2} s", *k, todo.len(), t.name),
                        Ok(()) => {}
                        Err(e) => {
                            if opts.verbose {
                                println!("[{}/{}] {}: FAILED after {took:.2} s: {e:#}", *k, todo.len(), t.name);
                            }
                            failures.lock().unwrap_or_else(|e| e.into_inner()).insert(t.name.clone(), format!("{e:#}"));
                        }
                    }
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap_or_else(|e| e.into_inner());
    let read = |t: &Task| -> Result<Metrics, String> {
        if let Some(e) = failures.get(&t.name) {
            return Err(e.clone());
        }
        match done(&opts.out.join(&t.name), t) {
            Ok(Done::Yes(m)) => Ok(*m),
            Ok(Done::No) => Err("no complete metrics.json after the run".into()),
            Err(e) => Err(format!("{e:#}")),
        }
    };
    let ff_metrics: HashMap<usize, Result<Metrics, String>> =
        ffs.iter().map(|&k| (k, read(&plan.ff_only[k]))).collect();
    let mut rows = Vec::new();
    for &i in &runs {
        let r = &plan.runs[i];
        let m = read(&r.task);
        let ff = r.ff_only.map(|k| (plan.ff_only[k].name.clone(), ff_metrics[&k].clone()));
        let (status, metrics, ff_m, checks) = match (&m, &ff) {
            (Err(e), _) => (RunStatus::Failed(e.clone()), None, None, Vec::new()),
            (Ok(_), Some((n, Err(e)))) => {
                (RunStatus::Failed(format!("its feedforward-only run {n}: {e}")), m.ok(), None, Vec::new())
            }
            (Ok(m), ff) => {
                let ffm = ff.as_ref().and_then(|(_, f)| f.as_ref().ok());
                let checks = judge(&r.requirements, m, ffm);
                (RunStatus::Ok, Some(m.clone()), ffm.cloned(), checks)
            }
        };
        rows.push(Row {
            point: r.point.clone(),
            seed: r.seed,
            name: r.task.name.clone(),
            status,
            metrics,
            ff_only_name: ff.map(|(n, _)| n),
            ff_only: ff_m,
            checks,
            pass_rate: r.requirements.pass_rate,
        });
    }
    let failed = failures.len();
    Ok(Outcome {
        table: Table { axes: plan.axes.clone(), rows },
        done_already,
        ran: todo.len(),
        failed,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// The CSV file name of a shard's rows (or of the whole table).
pub fn csv_name(stem: &str, shard: Option<Shard>) -> String {
    match shard {
        Some(s) => format!("{stem}.shard-{}-of-{}.csv", s.index, s.count),
        None => format!("{stem}.csv"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn done_needs_a_complete_metrics_json_of_the_same_configuration() {
        let dir = std::env::temp_dir().join(format!("rcdpr-sweep-done-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let task = Task { name: "x".into(), sets: vec![], expected: "[run]\nseed = 1\n".into() };
        assert!(matches!(done(&dir, &task).unwrap(), Done::No));
        std::fs::write(dir.join("scenario.toml"), &task.expected).unwrap();
        std::fs::write(dir.join("metrics.json"), "{\"scenario\": \"short\", \"seed\": 1").unwrap();
        assert!(matches!(done(&dir, &task).unwrap(), Done::No), "a truncated metrics.json is not done");
        let m = table::tests::metrics(1);
        std::fs::write(dir.join("metrics.json"), serde_json::to_string(&m).unwrap()).unwrap();
        assert!(matches!(done(&dir, &task).unwrap(), Done::Yes(_)));
        std::fs::write(dir.join("scenario.toml"), "[run]\nseed = 2\n").unwrap();
        assert!(done(&dir, &task).unwrap_err().to_string().contains("another configuration"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
