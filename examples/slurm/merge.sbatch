#!/usr/bin/env bash
#SBATCH --job-name=rcdpr-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=rcdpr-merge-%j.out
# The merge of a sharded sweep: the same rcdpr command line without --shard, run after
# every task of the array has succeeded (submit.sh: --dependency=afterok:<array>). It runs
# nothing more — every run directory is complete — and writes the whole sweep.csv and
# sweep.html (stress.csv, stress.html) and prints the verdict. RCDPR as in shard.sbatch.
set -euo pipefail
exec "${RCDPR:-rcdpr}" "$@"
