//! Where a sweep's slice and parallelism come from when a batch system runs it: `--shard
//! I/N` as given, or `--shard slurm`, the slice of the Slurm job-array task it runs in
//! (`SLURM_ARRAY_TASK_ID` counted from `SLURM_ARRAY_TASK_MIN`, of `SLURM_ARRAY_TASK_COUNT`);
//! `--jobs` by default `SLURM_CPUS_PER_TASK` inside a Slurm job (with `task/none` a `-c1`
//! task still sees every CPU of the node), else the CPUs this process may use. The
//! environment comes in as a lookup so the rules are tested without one
//! (`examples/slurm/`, `.ci/oracles/slurm.sh` run them under a real Slurm).

use super::Shard;

/// `--shard`: a slice given as `I/N`, or `slurm`: the job-array task's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShardArg {
    /// `I/N`.
    Slice(Shard),
    /// `slurm`: from the job-array task's environment ([`ShardArg::resolve`]).
    Slurm,
}

impl std::str::FromStr for ShardArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s.trim() == "slurm" {
            return Ok(ShardArg::Slurm);
        }
        s.parse::<Shard>().map(ShardArg::Slice).map_err(|e| format!("{e}, or slurm (the job-array task's slice)"))
    }
}

impl ShardArg {
    /// The slice this process runs. `slurm`: the array must be contiguous with step 1 (e.g.
    /// `sbatch --array=1-4` or `0-3`), so that its tasks are the slices 1 … N exactly once.
    pub fn resolve(self, env: impl Fn(&str) -> Option<String>) -> Result<Shard, String> {
        match self {
            ShardArg::Slice(s) => Ok(s),
            ShardArg::Slurm => slurm_shard(&env),
        }
    }
}

fn slurm_shard(env: &impl Fn(&str) -> Option<String>) -> Result<Shard, String> {
    let var = |name: &str| -> Result<i64, String> {
        let v = env(name).ok_or_else(|| {
            format!("--shard slurm: {name} is not set (not a Slurm job-array task: submit with sbatch --array=1-N)")
        })?;
        v.trim().parse::<i64>().map_err(|_| format!("--shard slurm: {name}={v:?} is not an integer"))
    };
    let (id, min, max, count) = (
        var("SLURM_ARRAY_TASK_ID")?,
        var("SLURM_ARRAY_TASK_MIN")?,
        var("SLURM_ARRAY_TASK_MAX")?,
        var("SLURM_ARRAY_TASK_COUNT")?,
    );
    if let Some(step) = env("SLURM_ARRAY_TASK_STEP").filter(|s| s.trim() != "1") {
        return Err(format!("--shard slurm: the array's step is {step}; submit a contiguous one (--array=1-{count})"));
    }
    if count < 1 || max - min + 1 != count {
        return Err(format!(
            "--shard slurm: the array {min}-{max} has {count} tasks; submit a contiguous one (--array=1-{count})"
        ));
    }
    if !(min..=max).contains(&id) {
        return Err(format!("--shard slurm: SLURM_ARRAY_TASK_ID={id} is outside the array {min}-{max}"));
    }
    match (usize::try_from(id - min + 1), usize::try_from(count)) {
        (Ok(index), Ok(count)) => Ok(Shard { index, count }),
        _ => Err(format!("--shard slurm: array {min}-{max} out of range")),
    }
}

/// `--jobs` when not given: `SLURM_CPUS_PER_TASK` inside a Slurm job that sets it (a
/// positive integer), else `available` (the CPUs this process may use).
pub fn default_jobs(env: impl Fn(&str) -> Option<String>, available: usize) -> usize {
    env("SLURM_CPUS_PER_TASK").and_then(|v| v.trim().parse::<usize>().ok()).filter(|&n| n >= 1).unwrap_or(available)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |name| vars.iter().find(|(k, _)| *k == name).map(|(_, v)| v.to_string())
    }

    const ARRAY_1_TO_3: [(&str, &str); 3] =
        [("SLURM_ARRAY_TASK_MIN", "1"), ("SLURM_ARRAY_TASK_MAX", "3"), ("SLURM_ARRAY_TASK_COUNT", "3")];

    #[test]
    fn a_slice_is_itself_and_slurm_is_the_array_task_counted_from_its_minimum() {
        assert_eq!("2/3".parse::<ShardArg>().unwrap().resolve(env(&[])), Ok(Shard { index: 2, count: 3 }));
        assert!("0/3".parse::<ShardArg>().unwrap_err().contains("slurm"));
        let slurm: ShardArg = "slurm".parse().unwrap();
        for (id, index) in [("1", 1), ("2", 2), ("3", 3)] {
            let vars = [&ARRAY_1_TO_3[..], &[("SLURM_ARRAY_TASK_ID", id)]].concat();
            assert_eq!(slurm.resolve(env(&vars)), Ok(Shard { index, count: 3 }));
        }
        // --array=0-1: task 0 is slice 1.
        let vars = [
            ("SLURM_ARRAY_TASK_ID", "0"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_MAX", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
            ("SLURM_ARRAY_TASK_STEP", "1"),
        ];
        assert_eq!(slurm.resolve(env(&vars)), Ok(Shard { index: 1, count: 2 }));
    }

    #[test]
    fn slurm_outside_an_array_or_with_gaps_is_refused_by_name() {
        let slurm = ShardArg::Slurm;
        assert!(slurm.resolve(env(&[])).unwrap_err().contains("SLURM_ARRAY_TASK_ID is not set"));
        let gaps = [
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_MAX", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ];
        assert!(slurm.resolve(env(&gaps)).unwrap_err().contains("contiguous"));
        let step = [&ARRAY_1_TO_3[..], &[("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_STEP", "2")]].concat();
        assert!(slurm.resolve(env(&step)).unwrap_err().contains("step is 2"));
        let junk = [&ARRAY_1_TO_3[..], &[("SLURM_ARRAY_TASK_ID", "x")]].concat();
        assert!(slurm.resolve(env(&junk)).unwrap_err().contains("SLURM_ARRAY_TASK_ID=\"x\""));
    }

    #[test]
    fn jobs_default_to_the_slurm_task_cpus_else_the_available_ones() {
        assert_eq!(default_jobs(env(&[]), 8), 8);
        assert_eq!(default_jobs(env(&[("SLURM_CPUS_PER_TASK", "1")]), 8), 1);
        assert_eq!(default_jobs(env(&[("SLURM_CPUS_PER_TASK", "0")]), 8), 8);
        assert_eq!(default_jobs(env(&[("SLURM_CPUS_PER_TASK", "two")]), 8), 8);
    }
}
