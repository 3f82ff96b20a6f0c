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
//! `requirements.ff_only_set`), in a directory named `ff-only,<the run's name>`, after the
//! run and with each failure placed where the run's happened (`at_path_m`, [`FfOnly`]):
//! both controllers meet each failure at the same place on the path. Grid points whose
//! runs resolve to the same configuration (e.g. every channel of a stress test at zero
//! impairment) share one run, and its feedforward-only run, in the first such point's
//! directory.
//!
//! Each run directory keeps what `rcdpr simulate` wrote but `run.mcap`: without
//! `--keep-mcap` the runs record no channel ([`without_recording_unless`]) and the empty
//! file is removed once the run has finished (`keep_mcap`): ten paper seeds with their
//! feedforward-only runs would otherwise write ≈ 4 GB of recordings.
//!
//! Resumable: a run directory with a complete `metrics.json` (one that parses) is not run
//! again — unless its `scenario.toml` is not the configuration the sweep would run there,
//! which is refused (another sweep's directory). `--shard i/n` runs the i-th of n
//! deterministic slices (the runs, each with its feedforward-only run, dealt round robin)
//! and writes its rows to `sweep.shard-i-of-n.csv`; the same command without
//! `--shard` on a directory holding every shard's run directories runs nothing more and
//! writes the whole `sweep.csv` and `sweep.html`.
//!
//! The plan — grid axes, seeds, the runs they make, shards — is built in `plan` (its items
//! are re-exported here); this module runs a plan's shard in child processes, skips what
//! is done already, and reads and judges the results.

pub mod batch;
mod plan;
pub mod stress;
pub mod table;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result, bail};

use crate::requirements::judge;
pub use plan::{
    Axis, AxisValue, FfOnly, NO_RECORDING, Plan, PlannedRun, Shard, SweepSpec, Task, parse_grid, parse_seeds, run_name,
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

/// What a run's group (the run, then its feedforward-only run) still needs.
struct Group<'a> {
    run: &'a PlannedRun,
    /// The run itself is to run.
    run_it: bool,
    /// Its feedforward-only run as placed, once known (the run has happened): the task,
    /// whether it is to run; or why it cannot be made.
    ff: Option<Result<(Task, bool), String>>,
}

/// A lock whose holder panicked is still the data (each worker's writes are whole).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The feedforward-only run of `r` placed by the run's metrics `m`, as its group holds it:
/// the task and whether it is to run (not done already), or why it cannot be made; `None`
/// without one. A directory of another configuration is an error.
type PlacedFf = Option<Result<(Task, bool), String>>;
fn placed_ff(plan: &Plan, opts: &ExecOptions, r: &PlannedRun, m: &Metrics) -> Result<PlacedFf, ForeignRun> {
    let Some(ff) = &r.ff_only else { return Ok(None) };
    let task = match ff.placed(&plan.scenario, m) {
        Ok(t) => t,
        Err(e) => return Ok(Some(Err(format!("{e:#}")))),
    };
    let todo = matches!(done(&opts.out.join(&task.name), &task)?, Done::No);
    Ok(Some(Ok((task, todo))))
}

/// Run the plan's shard (what is not done already), `jobs` at a time — each run, then its
/// feedforward-only run placed by it, in one worker — then read every run's metrics and
/// judge them.
pub fn execute(plan: &Plan, opts: &ExecOptions) -> Result<Outcome, SweepError> {
    let t0 = Instant::now();
    let exe = match &opts.exe {
        Some(e) => e.clone(),
        None => std::env::current_exe().context("the rcdpr binary")?,
    };
    std::fs::create_dir_all(&opts.out).with_context(|| format!("create {}", opts.out.display()))?;
    let runs = plan.shard(opts.shard);
    // What is done already: a directory of another configuration is refused before
    // anything runs (a feedforward-only run's, once its run is done, too). Grid points
    // sharing one run are one group, run once.
    let mut groups = Vec::with_capacity(runs.len());
    let mut group_of: HashMap<&str, usize> = HashMap::new();
    let mut done_already = 0;
    for &i in &runs {
        let r = &plan.runs[i];
        if group_of.contains_key(r.task.name.as_str()) {
            continue;
        }
        group_of.insert(&r.task.name, groups.len());
        let (run_it, ff) = match done(&opts.out.join(&r.task.name), &r.task)? {
            Done::Yes(m) => {
                done_already += 1;
                (false, placed_ff(plan, opts, r, &m)?)
            }
            Done::No => (true, None),
        };
        if matches!(ff, Some(Ok((_, false)))) {
            done_already += 1;
        }
        groups.push(Group { run: r, run_it, ff });
    }
    let to_run: usize = groups
        .iter()
        .map(|g| {
            usize::from(g.run_it)
                + match &g.ff {
                    None => usize::from(g.run.ff_only.is_some()),
                    Some(Ok((_, todo))) => usize::from(*todo),
                    Some(Err(_)) => 0,
                }
        })
        .sum();
    if opts.verbose {
        let shard = opts.shard.map_or(String::new(), |s| format!(" (shard {}/{})", s.index, s.count));
        let total = groups.len() + groups.iter().filter(|g| g.run.ff_only.is_some()).count();
        println!(
            "sweep{shard}: {total} runs, {done_already} done already, {to_run} to run, {} at a time",
            opts.jobs.min(to_run).max(1)
        );
    }
    let failures: Mutex<HashMap<String, String>> = Mutex::new(HashMap::new());
    let next = Mutex::new(0usize);
    let finished = Mutex::new(0usize);
    let ran = Mutex::new(0usize);
    let foreign: Mutex<Option<ForeignRun>> = Mutex::new(None);
    let groups: Vec<Mutex<Group>> = groups.into_iter().map(Mutex::new).collect();
    let run_one = |t: &Task| -> bool {
        let started = Instant::now();
        let dir = opts.out.join(&t.name);
        let r = run_child(&exe, &plan.scenario, t, &dir);
        if r.is_ok() && !opts.keep_mcap {
            let _ = std::fs::remove_file(dir.join("run.mcap"));
        }
        *lock(&ran) += 1;
        let mut k = lock(&finished);
        *k += 1;
        let took = started.elapsed().as_secs_f64();
        match r {
            Ok(()) => {
                if opts.verbose {
                    println!("[{}/{to_run}] {}: {took:.2} s", *k, t.name);
                }
                true
            }
            Err(e) => {
                if opts.verbose {
                    println!("[{}/{to_run}] {}: FAILED after {took:.2} s: {e:#}", *k, t.name);
                }
                lock(&failures).insert(t.name.clone(), format!("{e:#}"));
                false
            }
        }
    };
    let workers = opts.jobs.max(1).min(to_run.max(1));
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let i = {
                        let mut n = lock(&next);
                        let i = *n;
                        *n += 1;
                        i
                    };
                    let Some(g) = groups.get(i) else { break };
                    let mut g = lock(g);
                    if g.run_it && !run_one(&g.run.task) {
                        continue;
                    }
                    if g.ff.is_none() && g.run.ff_only.is_some() {
                        let dir = opts.out.join(&g.run.task.name);
                        let placed = match done(&dir, &g.run.task) {
                            Ok(Done::Yes(m)) => placed_ff(plan, opts, g.run, &m),
                            Ok(Done::No) => Ok(Some(Err("its run left no complete metrics.json".into()))),
                            Err(f) => Err(f),
                        };
                        g.ff = placed.unwrap_or_else(|f| {
                            *lock(&foreign) = Some(f);
                            None
                        });
                    }
                    if let Some(Ok((t, true))) = &g.ff {
                        run_one(t);
                    }
                }
            });
        }
    });
    if let Some(f) = lock(&foreign).take() {
        return Err(SweepError::Foreign(f));
    }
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
    let groups: Vec<Group> = groups.into_iter().map(|g| g.into_inner().unwrap_or_else(|e| e.into_inner())).collect();
    let mut rows = Vec::new();
    for &i in &runs {
        let r = &plan.runs[i];
        let g = &groups[group_of[r.task.name.as_str()]];
        let m = read(&r.task);
        let ff: Option<(String, Result<Metrics, String>)> = r.ff_only.as_ref().map(|f| match &g.ff {
            Some(Ok((t, _))) => (t.name.clone(), read(t)),
            Some(Err(e)) => (f.name.clone(), Err(e.clone())),
            None => (f.name.clone(), Err("not run".into())),
        });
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
    let ran = ran.into_inner().unwrap_or_else(|e| e.into_inner());
    Ok(Outcome {
        table: Table { axes: plan.axes.clone(), rows },
        done_already,
        ran,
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
