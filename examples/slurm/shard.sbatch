#!/usr/bin/env bash
#SBATCH --job-name=rcdpr-shard
#SBATCH --cpus-per-task=2
#SBATCH --output=rcdpr-shard-%A_%a.out
# One slice of an `rcdpr sweep` or `rcdpr stress` per task of a Slurm job array: the
# arguments are the rcdpr command line without --shard, e.g.
#
#   sbatch --array=1-4 examples/slurm/shard.sbatch sweep scenarios/paper.toml --seeds 1..200 --out out/s200
#
# `--shard slurm` takes the slice from SLURM_ARRAY_TASK_ID (counted from the array's first
# task) of SLURM_ARRAY_TASK_COUNT; --jobs defaults to --cpus-per-task. Each task writes its
# rows to sweep.shard-I-of-N.csv in --out, which every task (and the merge) must see: a
# shared file system. `submit.sh` submits the array and the merge after it.
# RCDPR names the binary (default: rcdpr on PATH).
set -euo pipefail
exec "${RCDPR:-rcdpr}" "$@" --shard slurm
