//! What a sweep runs, decided before anything runs: the grid axes (`--grid`) and seeds
//! (`--seeds`) parsed, their cross product resolved into a [`Plan`] of named runs with
//! their bounds and their feedforward-only runs, and the plan's deterministic slices
//! (`--shard`).
//!
//! A feedforward-only run (§6.3) is planned with its run but placed by it: each of its
//! failures happens where the run's did ([`FfOnly::placed`]: `failure[i].at_path_m` = the
//! run's `at_path_m` at that failure), so both controllers meet the same geometry — judged
//! at the same time instead, the feedforward-only run meets a later cable 2–10 cm further
//! back along the path (still recovering from the first), where the rail left for a
//! slider differs. It runs after its run, so each run has its own.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};

use crate::requirements::Requirements;
use crate::scenario::{self, ClockKind};
use rcdpr_core::metrics::Metrics;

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
pub(super) fn split_list(s: &str) -> Vec<String> {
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
    /// The run (that of an earlier point when both resolve to the same configuration).
    pub task: Task,
    /// Its bounds.
    pub requirements: Requirements,
    /// Its feedforward-only run (`requirements.ff_only`), placed by it.
    pub ff_only: Option<FfOnly>,
}

/// A run's feedforward-only run, before its failures are placed where the run's happened
/// (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct FfOnly {
    /// Directory name under `--out`: `ff-only,<the run's name>`.
    pub name: String,
    /// The run's overrides, then `requirements.ff_only_set`.
    pub sets: Vec<String>,
    /// The scenario's `[[failure]]` entries: (index, cable letter).
    pub failures: Vec<(usize, String)>,
}

impl FfOnly {
    /// The run to make once its run has happened (`run`: that run's metrics): every
    /// failure the run had placed at the progress along the path where it happened
    /// (`failure[i].at_path_m`, which replaces the entry's `at_s`); one the run never
    /// reached stays as the scenario places it.
    pub fn placed(&self, scenario: &Path, run: &Metrics) -> Result<Task> {
        let mut sets = self.sets.clone();
        for (i, cable) in &self.failures {
            if let Some(at) = run.judgement.failures.iter().find(|f| &f.cable == cable).and_then(|f| f.at_path_m) {
                sets.push(format!("failure[{i}].at_path_m={at:?}"));
            }
        }
        let (expected, _) = resolve(scenario, &sets).with_context(|| {
            format!("the feedforward-only run {} placed by its run (--set {})", self.name, sets.join(" --set "))
        })?;
        Ok(Task { name: self.name.clone(), sets, expected })
    }
}

/// Every run of a sweep, before anything runs.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The scenario file.
    pub scenario: PathBuf,
    /// The axes.
    pub axes: Vec<Axis>,
    /// The grid runs, in grid order (seeds fastest); points resolving to the same
    /// configuration share one task.
    pub runs: Vec<PlannedRun>,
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
    resolve_with_failures(scenario, sets).map(|(t, r, _)| (t, r))
}

/// [`resolve`], and the scenario's `[[failure]]` entries: (index, cable letter).
type Resolved = (String, Requirements, Vec<(usize, String)>);
fn resolve_with_failures(scenario: &Path, sets: &[String]) -> Result<Resolved, scenario::ScenarioError> {
    let mut s = scenario::load(scenario, sets)?;
    s.file.run.clock = ClockKind::Lockstep;
    let failures = s.file.failure.iter().enumerate().map(|(i, f)| (i, f.cable.clone())).collect();
    Ok((s.to_toml(), Requirements::of(&s), failures))
}

impl Plan {
    /// Resolve every run (and feedforward-only run) of the sweep; any scenario the sweep
    /// would run is validated here, so a bad value is refused before anything runs. Each
    /// grid point sets each axis's `key=value`.
    pub fn new(spec: &SweepSpec) -> Result<Plan> {
        Plan::with_point_sets(spec, &|point| {
            spec.axes.iter().zip(point).map(|(a, &v)| format!("{}={}", a.key, a.values[v].set)).collect()
        })
    }

    /// [`Plan::new`] with each grid point's overrides given by `point_sets` (from the value
    /// index on each axis) instead of each axis's `key=value`: for a grid whose overrides
    /// depend on several axes at once (`rcdpr stress` splits one impairment over the
    /// channels, [`super::stress`]). The axes still name the runs and the table's columns.
    pub fn with_point_sets(spec: &SweepSpec, point_sets: &dyn Fn(&[usize]) -> Vec<String>) -> Result<Plan> {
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
        let mut grid_index: HashMap<String, usize> = HashMap::new();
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
                sets.extend(point_sets(&point));
                let mut parts = Vec::new();
                for (a, &v) in spec.axes.iter().zip(&point) {
                    parts.push((a.column.clone(), a.values[v].label.clone()));
                }
                sets.push(format!("run.seed={seed}"));
                parts.push(("seed".into(), seed.to_string()));
                let name = run_name(&parts);
                let (expected, requirements, failures) = resolve_with_failures(&spec.scenario, &sets)
                    .with_context(|| format!("run {name} (--set {})", sets.join(" --set ")))?;
                // A grid point resolving to the configuration of an earlier one (every channel
                // of a stress test at zero impairment) is that run: it shares its directory.
                if let Some(&i) = grid_index.get(&expected) {
                    let first: &PlannedRun = &runs[i];
                    let (task, requirements, ff_only) =
                        (first.task.clone(), first.requirements.clone(), first.ff_only.clone());
                    runs.push(PlannedRun { point: point.clone(), seed, task, requirements, ff_only });
                    continue;
                }
                grid_index.insert(expected.clone(), runs.len());
                let ff = if requirements.ff_only {
                    let mut ff_sets = sets.clone();
                    ff_sets.extend(requirements.ff_only_set.iter().cloned());
                    // Refused now if it cannot run at all (its placement is checked when made).
                    resolve(&spec.scenario, &ff_sets).with_context(|| {
                        format!(
                            "the feedforward-only run of {name} (requirements.ff_only_set; --set {})",
                            ff_sets.join(" --set ")
                        )
                    })?;
                    Some(FfOnly { name: format!("ff-only,{name}"), sets: ff_sets, failures })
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
        let owners: Vec<&PlannedRun> =
            (runs.iter().enumerate()).filter(|(i, r)| grid_index[&r.task.expected] == *i).map(|(_, r)| r).collect();
        let mut names: Vec<&str> = owners.iter().map(|r| r.task.name.as_str()).collect();
        names.extend(owners.iter().filter_map(|r| r.ff_only.as_ref()).map(|f| f.name.as_str()));
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                bail!("two runs would share the directory {n:?}: make the grid values differ in letters or digits");
            }
            if n.len() > 240 {
                bail!("the run directory name {n:?} is longer than 240 bytes: use fewer or shorter grid keys");
            }
        }
        Ok(Plan { scenario: spec.scenario.clone(), axes: spec.axes.clone(), runs })
    }

    /// The runs of a shard (all without one), each with its feedforward-only run: the
    /// distinct runs in grid order (the grid points sharing one run's directory go with
    /// it), dealt round robin.
    pub fn shard(&self, shard: Option<Shard>) -> Vec<usize> {
        let mut group_of: HashMap<&str, usize> = HashMap::new();
        (0..self.runs.len())
            .filter(|&i| {
                let next = group_of.len();
                let g = *group_of.entry(self.runs[i].task.name.as_str()).or_insert(next);
                shard.is_none_or(|s| g % s.count == s.index - 1)
            })
            .collect()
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
        // Noise off judges no §6.3 comparison; with noise, each run has its own
        // feedforward-only run, placed by it.
        assert!(p.runs[..4].iter().all(|r| r.ff_only.is_none()));
        let ff = p.runs[4].ff_only.as_ref().unwrap();
        assert_eq!(ff.name, "ff-only,model.noise_scale=1,rates.lqr_hz=10,seed=1");
        assert_eq!(ff.failures, [(0, "A".to_string())]);
        assert!(ff.sets.starts_with(&p.runs[4].task.sets) && ff.sets.len() > p.runs[4].task.sets.len());
    }

    #[test]
    fn the_feedforward_only_run_is_placed_where_its_run_failed() {
        let p = Plan::new(&spec(&[], "1")).unwrap();
        let ff = p.runs[0].ff_only.as_ref().unwrap();
        let mut m = crate::sweep::table::tests::metrics(1);
        m.judgement.failures[0].at_path_m = Some(0.049_876_5);
        let t = ff.placed(&p.scenario, &m).unwrap();
        assert_eq!(t.sets.last().unwrap(), "failure[0].at_path_m=0.0498765");
        assert!(t.expected.contains("at_path_m = 0.0498765") && t.expected.contains("lqr = false"), "{}", t.expected);
        assert!(!t.expected.contains("at_s = 10.0"));
        // A failure the run never reached: placed as the scenario places it.
        m.judgement.failures[0].at_path_m = None;
        let t = ff.placed(&p.scenario, &m).unwrap();
        assert_eq!(t.sets, ff.sets);
        assert!(t.expected.contains("at_s = 10.0"));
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
    fn shards_partition_the_runs() {
        let p = Plan::new(&spec(&["rates.lqr_hz=10,50"], "1..3")).unwrap();
        let all = p.shard(None);
        assert_eq!(all.len(), 6);
        let a = p.shard(Some(Shard { index: 1, count: 2 }));
        let b = p.shard(Some(Shard { index: 2, count: 2 }));
        let mut both: Vec<usize> = a.iter().chain(&b).copied().collect();
        both.sort_unstable();
        assert_eq!(both, all);
        assert!(a.iter().all(|i| !b.contains(i)));
        assert_eq!(p.shard(Some(Shard { index: 1, count: 2 })), a, "deterministic");
    }

    #[test]
    fn grid_points_resolving_to_the_same_configuration_share_one_run() {
        // 0 and 0.0 are one noise scale (noise off: no feedforward-only run either): the
        // second point's runs are the first's, run once, in the same shard.
        let p = Plan::new(&spec(&["model.noise_scale=0,0.0", "rates.lqr_hz=10,50"], "1..2")).unwrap();
        assert_eq!(p.runs.len(), 8);
        for i in 0..4 {
            assert_eq!(p.runs[i + 4].point, [1, p.runs[i].point[1]]);
            assert_eq!(p.runs[i + 4].task, p.runs[i].task, "run {i}");
        }
        assert_eq!(p.runs[4].task.name, "model.noise_scale=0,rates.lqr_hz=10,seed=1");
        assert_ne!(p.runs[0].task, p.runs[1].task, "another seed is another run");
        for count in 1..=3 {
            let mut all = Vec::new();
            for index in 1..=count {
                let runs = p.shard(Some(Shard { index, count }));
                for i in 0..4 {
                    assert_eq!(runs.contains(&i), runs.contains(&(i + 4)), "shard {index}/{count}");
                }
                all.extend(runs);
            }
            all.sort_unstable();
            assert_eq!(all, (0..8).collect::<Vec<_>>());
        }
        // The overrides from a function of the point: both points set 0.5, one run per seed.
        let p =
            Plan::with_point_sets(&spec(&["model.noise_scale=0,1"], "1"), &|_| vec!["model.noise_scale=0.5".into()])
                .unwrap();
        assert_eq!(p.runs[0].task.sets, ["model.noise_scale=0.5", "run.seed=1"]);
        assert_eq!(p.runs[0].task.name, "model.noise_scale=0,seed=1", "named by the axes' labels");
        assert_eq!(p.runs[1].task, p.runs[0].task);
        assert_eq!(p.runs[1].ff_only, p.runs[0].ff_only);
    }

    #[test]
    fn a_bad_grid_value_is_refused_before_anything_runs() {
        let e = Plan::new(&spec(&["model.noise_scale=0,-1"], "1")).unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("model.noise_scale=-1") && msg.contains("noise_scale"), "{msg}");
    }
}
