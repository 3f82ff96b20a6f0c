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
//! `ff-only,<the first such run's name>`.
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

pub mod stress;
pub mod table;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};

use crate::requirements::{Requirements, judge};
use crate::scenario::{self, ClockKind};
use rcdpr_core::metrics::Metrics;
use table::{Row, RunStatus, Table};

/// One grid axis: a scenario key and the values it takes.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// Its column in `sweep.csv` and its name in run directories (the key, or a short name).
    pub column: String,
    /// The scenario key, `--set` syntax (`model.noise_scale`, `failure[1].at_s`).
    pub key: String,
    /// The values: what is printed, and the TOML value set.
    pub values: Vec<AxisValue>,
}

/// One value of an axis.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisValue {
    /// As printed (a string without its quotes).
    pub label: String,
    /// As set: the right-hand side of `--set key=…`.
    pub set: String,
}

impl AxisValue {
    /// A value whose label is its text, quotes stripped.
    pub fn of(text: &str) -> Self {
        let t = text.trim();
        let label = t.strip_prefix('"').and_then(|s| s.strip_suffix('"')).unwrap_or(t);
        Self { label: label.to_string(), set: t.to_string() }
    }
}

/// Split a comma-separated list at the commas outside brackets and quotes.
fn split_list(s: &str) -> Vec<String> {
    let (mut out, mut cur, mut depth, mut quoted) = (Vec::new(), String::new(), 0i32, false);
    for c in s.chars() {
        match c {
            '"' => quoted = !quoted,
            '[' | '{' if !quoted => depth += 1,
            ']' | '}' if !quoted => depth -= 1,
            ',' if !quoted && depth == 0 => {
                out.push(std::mem::take(&mut cur));
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur);
    out
}

/// `--grid key=v1,v2,…`: one axis (commas inside `[…]` or quotes do not split).
pub fn parse_grid(spec: &str) -> Result<Axis> {
    let bad =
        || anyhow!("--grid {spec:?}: expected KEY=V1,V2,… with a dotted scenario key, e.g. model.noise_scale=0,1");
    let (key, values) = spec.split_once('=').ok_or_else(bad)?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(bad());
    }
    if key == "run.seed" {
        bail!("--grid run.seed: give the seeds with --seeds");
    }
    let values: Vec<AxisValue> = split_list(values).iter().map(|v| AxisValue::of(v)).collect();
    if values.iter().any(|v| v.set.is_empty()) {
        return Err(bad());
    }
    for (i, v) in values.iter().enumerate() {
        if values[..i].iter().any(|w| w.set == v.set) {
            bail!("--grid {spec:?}: the value {} is given twice", v.set);
        }
    }
    Ok(Axis { column: key.to_string(), key: key.to_string(), values })
}

/// `--seeds`: `N` (seeds 1 to N), `A..B` (A to B, both included: `1..10` is ten seeds) or
/// a list `A,B,C`.
pub fn parse_seeds(spec: &str) -> Result<Vec<u64>> {
    let bad = || anyhow!("--seeds {spec:?}: expected N (seeds 1..N), A..B (inclusive, e.g. 1..10) or a list A,B,C");
    let num = |s: &str| s.trim().parse::<u64>().map_err(|_| bad());
    let s = spec.trim();
    let seeds: Vec<u64> = if let Some((a, b)) = s.split_once("..") {
        let (a, b) = (num(a)?, num(b.trim_start_matches('='))?);
        if a > b || b - a >= 100_000 {
            return Err(bad());
        }
        (a..=b).collect()
    } else if s.contains(',') {
        s.split(',').map(num).collect::<Result<_>>()?
    } else {
        let n = num(s)?;
        if n == 0 || n > 100_000 {
            return Err(bad());
        }
        (1..=n).collect()
    };
    for (i, x) in seeds.iter().enumerate() {
        if seeds[..i].contains(x) {
            bail!("--seeds {spec:?}: seed {x} is given twice");
        }
        if i64::try_from(*x).is_err() {
            bail!("--seeds {spec:?}: seed {x} is larger than {}", i64::MAX);
        }
    }
    Ok(seeds)
}

/// `--shard i/n`: the i-th (from 1) of n slices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// From 1.
    pub index: usize,
    /// How many.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let parsed = s.split_once('/').and_then(|(i, n)| Some((i.trim().parse().ok()?, n.trim().parse().ok()?)));
        match parsed {
            Some((index, count)) if count >= 1 && (1..=count).contains(&index) => Ok(Shard { index, count }),
            _ => Err(format!("{s:?}: expected I/N with 1 ≤ I ≤ N, e.g. 1/2")),
        }
    }
}

/// What to sweep.
#[derive(Clone, Debug)]
pub struct SweepSpec {
    /// The scenario file every run loads.
    pub scenario: PathBuf,
    /// `--set` overrides before the grid's.
    pub sets: Vec<String>,
    /// Grid axes, the first varying slowest.
    pub axes: Vec<Axis>,
    /// Seeds (`None`: the scenario's own).
    pub seeds: Option<Vec<u64>>,
}

/// The override that leaves every channel out of a run's `run.mcap`.
pub const NO_RECORDING: &str = "record.channels=[]";

/// `spec` with its runs recording no channel, unless `keep_mcap`: a sweep removes each
/// run's `run.mcap` anyway, and writing it (the compression) costs as much CPU as a third
/// of the run (the paper run: 2.7 s of CPU against 1.7 s without). The resolved
/// `scenario.toml` says so; a `--set record.channels=…` of the user's still wins.
pub fn without_recording_unless(spec: &SweepSpec, keep_mcap: bool) -> SweepSpec {
    let mut s = spec.clone();
    if !keep_mcap {
        s.sets.insert(0, NO_RECORDING.to_string());
    }
    s
}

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

/// One planned run: where it goes, what it sets, what it must resolve to.
#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    /// Directory name under `--out`.
    pub name: String,
    /// Every `--set` of the child `rcdpr simulate`, in order.
    pub sets: Vec<String>,
    /// The resolved `scenario.toml` the run writes.
    pub expected: String,
}

/// A planned run of the grid.
#[derive(Clone, Debug)]
pub struct PlannedRun {
    /// The value index on each axis.
    pub point: Vec<usize>,
    /// Its seed.
    pub seed: u64,
    /// The run.
    pub task: Task,
    /// Its bounds.
    pub requirements: Requirements,
    /// Its feedforward-only run, an index into [`Plan::ff_only`].
    pub ff_only: Option<usize>,
}

/// Every run of a sweep, before anything runs.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The scenario file.
    pub scenario: PathBuf,
    /// The axes.
    pub axes: Vec<Axis>,
    /// The grid runs, in grid order (seeds fastest).
    pub runs: Vec<PlannedRun>,
    /// The distinct feedforward-only runs.
    pub ff_only: Vec<Task>,
}

/// A directory name from a run's grid values and seed: `key=value` parts joined by commas,
/// characters other than letters, digits and `._+-=,` dropped (`[`, `]`, quotes) or made `_`.
pub fn run_name(parts: &[(String, String)]) -> String {
    let clean = |s: &str| -> String {
        s.chars()
            .filter(|c| !matches!(c, '[' | ']' | '"' | '\''))
            .map(|c| if c.is_ascii_alphanumeric() || "._+-".contains(c) { c } else { '_' })
            .collect()
    };
    parts.iter().map(|(k, v)| format!("{}={}", clean(k), clean(v))).collect::<Vec<_>>().join(",")
}

/// The resolved configuration a run with these overrides writes as its `scenario.toml`
/// (`rcdpr simulate` runs lockstep whatever the scenario says), and its bounds.
fn resolve(scenario: &Path, sets: &[String]) -> Result<(String, Requirements), scenario::ScenarioError> {
    let mut s = scenario::load(scenario, sets)?;
    s.file.run.clock = ClockKind::Lockstep;
    Ok((s.to_toml(), Requirements::of(&s)))
}

impl Plan {
    /// Resolve every run (and feedforward-only run) of the sweep; any scenario the sweep
    /// would run is validated here, so a bad value is refused before anything runs.
    pub fn new(spec: &SweepSpec) -> Result<Plan> {
        for (i, a) in spec.axes.iter().enumerate() {
            if a.values.is_empty() {
                bail!("grid axis {} has no values", a.key);
            }
            if spec.axes[..i].iter().any(|b| b.key == a.key) {
                bail!("--grid {}: the key is given twice", a.key);
            }
        }
        let seeds = match &spec.seeds {
            Some(s) if s.is_empty() => bail!("no seeds"),
            Some(s) => s.clone(),
            None => vec![scenario::load(&spec.scenario, &spec.sets)?.file.run.seed],
        };
        let n_points: usize = spec.axes.iter().map(|a| a.values.len()).product();
        if n_points.saturating_mul(seeds.len()) > 100_000 {
            bail!("{} runs: a sweep holds at most 100000", n_points.saturating_mul(seeds.len()));
        }
        let mut runs = Vec::new();
        let mut ff_only: Vec<Task> = Vec::new();
        let mut ff_index: HashMap<String, usize> = HashMap::new();
        for p in 0..n_points {
            // Mixed radix, the last axis fastest.
            let mut point = vec![0; spec.axes.len()];
            let mut rest = p;
            for (i, a) in spec.axes.iter().enumerate().rev() {
                point[i] = rest % a.values.len();
                rest /= a.values.len();
            }
            for &seed in &seeds {
                let mut sets = spec.sets.clone();
                let mut parts = Vec::new();
                for (a, &v) in spec.axes.iter().zip(&point) {
                    sets.push(format!("{}={}", a.key, a.values[v].set));
                    parts.push((a.column.clone(), a.values[v].label.clone()));
                }
                sets.push(format!("run.seed={seed}"));
                parts.push(("seed".into(), seed.to_string()));
                let name = run_name(&parts);
                let (expected, requirements) = resolve(&spec.scenario, &sets)
                    .with_context(|| format!("run {name} (--set {})", sets.join(" --set ")))?;
                let ff = if requirements.ff_only {
                    let mut ff_sets = sets.clone();
                    ff_sets.extend(requirements.ff_only_set.iter().cloned());
                    let (ff_expected, _) = resolve(&spec.scenario, &ff_sets).with_context(|| {
                        format!(
                            "the feedforward-only run of {name} (requirements.ff_only_set; --set {})",
                            ff_sets.join(" --set ")
                        )
                    })?;
                    let k = *ff_index.entry(ff_expected.clone()).or_insert_with(|| {
                        ff_only.push(Task { name: format!("ff-only,{name}"), sets: ff_sets, expected: ff_expected });
                        ff_only.len() - 1
                    });
                    Some(k)
                } else {
                    None
                };
                runs.push(PlannedRun {
                    point: point.clone(),
                    seed,
                    task: Task { name, sets, expected },
                    requirements,
                    ff_only: ff,
                });
            }
        }
        let mut names: Vec<&str> = runs.iter().map(|r| r.task.name.as_str()).collect();
        names.extend(ff_only.iter().map(|t| t.name.as_str()));
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                bail!("two runs would share the directory {n:?}: make the grid values differ in letters or digits");
            }
            if n.len() > 240 {
                bail!("the run directory name {n:?} is longer than 240 bytes: use fewer or shorter grid keys");
            }
        }
        Ok(Plan { scenario: spec.scenario.clone(), axes: spec.axes.clone(), runs, ff_only })
    }

    /// The runs of a shard (all without one) and their feedforward-only runs: the groups
    /// of runs sharing a feedforward-only run (a run without one is its own group), in
    /// order of first appearance, dealt round robin.
    pub fn shard(&self, shard: Option<Shard>) -> (Vec<usize>, Vec<usize>) {
        let mut group_of_ff: HashMap<usize, usize> = HashMap::new();
        let mut groups = 0;
        let mut run_groups = Vec::with_capacity(self.runs.len());
        for r in &self.runs {
            let g = match r.ff_only {
                Some(k) => *group_of_ff.entry(k).or_insert_with(|| {
                    groups += 1;
                    groups - 1
                }),
                None => {
                    groups += 1;
                    groups - 1
                }
            };
            run_groups.push(g);
        }
        let mine = |g: usize| shard.is_none_or(|s| g % s.count == s.index - 1);
        let runs: Vec<usize> = (0..self.runs.len()).filter(|&i| mine(run_groups[i])).collect();
        let mut ffs: Vec<usize> = runs.iter().filter_map(|&i| self.runs[i].ff_only).collect();
        ffs.dedup();
        ffs.sort_unstable();
        ffs.dedup();
        (runs, ffs)
    }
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

/// Whether `dir` holds a finished run of `task`: its `metrics.json` parses. An error if it
/// does but its `scenario.toml` is another configuration.
pub fn done(dir: &Path, task: &Task) -> Result<Done> {
    let Ok(text) = std::fs::read_to_string(dir.join("metrics.json")) else { return Ok(Done::No) };
    let Ok(m) = serde_json::from_str::<Metrics>(&text) else { return Ok(Done::No) };
    let written = std::fs::read_to_string(dir.join("scenario.toml")).unwrap_or_default();
    if written != task.expected {
        return Err(ForeignRun(dir.to_path_buf()).into());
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
pub fn execute(plan: &Plan, opts: &ExecOptions) -> Result<Outcome> {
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
    for &i in &runs {
        if let Some(k) = plan.runs[i].ff_only
            && !queued[k]
        {
            queued[k] = true;
            tasks.push(&plan.ff_only[k]);
        }
        tasks.push(&plan.runs[i].task);
    }
    debug_assert_eq!(tasks.len(), runs.len() + ffs.len());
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

    const SHORT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/short.toml");

    fn spec(axes: &[&str], seeds: &str) -> SweepSpec {
        SweepSpec {
            scenario: SHORT.into(),
            sets: vec![],
            axes: axes.iter().map(|a| parse_grid(a).unwrap()).collect(),
            seeds: Some(parse_seeds(seeds).unwrap()),
        }
    }

    #[test]
    fn seeds_grids_and_shards_parse_or_are_refused_by_name() {
        assert_eq!(parse_seeds("1..10").unwrap(), (1..=10).collect::<Vec<_>>());
        assert_eq!(parse_seeds("3").unwrap(), [1, 2, 3]);
        assert_eq!(parse_seeds("4,9").unwrap(), [4, 9]);
        assert_eq!(parse_seeds("7..7").unwrap(), [7]);
        for bad in ["", "0", "x", "5..2", "1,1", "1..x"] {
            assert!(parse_seeds(bad).unwrap_err().to_string().contains("--seeds"), "{bad}");
        }
        let a = parse_grid("path.points=[[0.25,0.43],[0.6,0.43]],[[0.3,0.4],[0.5,0.4]]").unwrap();
        assert_eq!(a.values.len(), 2);
        assert_eq!(a.values[1].set, "[[0.3,0.4],[0.5,0.4]]");
        let a = parse_grid("controller.delay_compensation=\"none\",predict").unwrap();
        assert_eq!(a.values.iter().map(|v| v.label.as_str()).collect::<Vec<_>>(), ["none", "predict"]);
        assert!(parse_grid("model.noise_scale").is_err());
        assert!(parse_grid("model..x=1").is_err());
        assert!(parse_grid("model.noise_scale=1,,2").is_err());
        assert!(parse_grid("model.noise_scale=1,1").unwrap_err().to_string().contains("twice"));
        assert!(parse_grid("run.seed=1,2").unwrap_err().to_string().contains("--seeds"));
        assert_eq!("2/3".parse::<Shard>(), Ok(Shard { index: 2, count: 3 }));
        for bad in ["0/2", "3/2", "1", "a/b", "1/0"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn grid_expands_to_the_cross_product_named_by_values_and_seed() {
        let p = Plan::new(&spec(&["model.noise_scale=0,1", "rates.lqr_hz=10,50"], "1..2")).unwrap();
        let names: Vec<&str> = p.runs.iter().map(|r| r.task.name.as_str()).collect();
        assert_eq!(names.len(), 8);
        assert_eq!(names[0], "model.noise_scale=0,rates.lqr_hz=10,seed=1");
        assert_eq!(names[1], "model.noise_scale=0,rates.lqr_hz=10,seed=2");
        assert_eq!(names[2], "model.noise_scale=0,rates.lqr_hz=50,seed=1");
        assert_eq!(names[7], "model.noise_scale=1,rates.lqr_hz=50,seed=2");
        assert_eq!(p.runs[5].task.sets, ["model.noise_scale=1", "rates.lqr_hz=10", "run.seed=2"]);
        assert!(p.runs[5].task.expected.contains("lqr_hz = 10.0") && p.runs[5].task.expected.contains("seed = 2"));
        // Noise off judges no §6.3 comparison; with noise, lqr_hz 10 and 50 share one
        // feedforward-only run per seed (it sets lqr_hz = 50).
        assert!(p.runs[..4].iter().all(|r| r.ff_only.is_none()));
        assert_eq!(p.ff_only.len(), 2);
        assert_eq!(p.runs[4].ff_only, p.runs[6].ff_only);
        assert_eq!(p.ff_only[0].name, "ff-only,model.noise_scale=1,rates.lqr_hz=10,seed=1");
        assert!(p.ff_only[0].expected.contains("lqr = false"));
    }

    #[test]
    fn the_feedforward_only_overrides_make_paper_ff_only_toml() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios");
        let s = |f: &str, sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            scenario::load(&Path::new(dir).join(f), &sets).unwrap().file
        };
        assert_eq!(s("paper.toml", &crate::requirements::DEFAULT_FF_ONLY_SET), s("paper-ff-only.toml", &[]));
    }

    #[test]
    fn shards_partition_the_runs_by_feedforward_group() {
        let p = Plan::new(&spec(&["rates.lqr_hz=10,50"], "1..3")).unwrap();
        assert_eq!(p.ff_only.len(), 3, "one per seed");
        let (all, all_ff) = p.shard(None);
        assert_eq!((all.len(), all_ff.len()), (6, 3));
        let (a, fa) = p.shard(Some(Shard { index: 1, count: 2 }));
        let (b, fb) = p.shard(Some(Shard { index: 2, count: 2 }));
        let mut both: Vec<usize> = a.iter().chain(&b).copied().collect();
        both.sort_unstable();
        assert_eq!(both, all);
        assert!(fa.iter().all(|k| !fb.contains(k)));
        // A run and its feedforward-only run are in the same shard.
        for (runs, ffs) in [(&a, &fa), (&b, &fb)] {
            assert!(runs.iter().all(|&i| ffs.contains(&p.runs[i].ff_only.unwrap())));
        }
        assert_eq!(p.shard(Some(Shard { index: 1, count: 2 })), (a, fa), "deterministic");
    }

    #[test]
    fn a_bad_grid_value_is_refused_before_anything_runs() {
        let e = Plan::new(&spec(&["model.noise_scale=0,-1"], "1")).unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("model.noise_scale=-1") && msg.contains("noise_scale"), "{msg}");
    }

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
