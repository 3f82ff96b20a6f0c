#!/usr/bin/env bash
# Submit a sharded rcdpr sweep or stress test to Slurm: an array of N slices and the merge
# as a job that starts when all of them have succeeded. Prints the two job ids.
#
#   examples/slurm/submit.sh N <rcdpr command line without --shard>
#   examples/slurm/submit.sh 4 sweep scenarios/paper.toml --seeds 1..200 --out out/s200
#
# A cancelled or failed array resumes: submit the same command again; finished runs (a
# complete metrics.json) are not redone. Extra sbatch options (a partition, a time limit)
# go in SBATCH_* environment variables (e.g. SBATCH_PARTITION=long) or in the scripts'
# #SBATCH lines. RCDPR names the binary (default: rcdpr on PATH).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
n=${1:?usage: submit.sh N <rcdpr command line without --shard>}
shift
[[ $n =~ ^[1-9][0-9]*$ ]] || { echo "submit.sh: N must be a positive integer, not '$n'" >&2; exit 2; }
array=$(sbatch --parsable --array="1-$n" "$here/shard.sbatch" "$@")
array=${array%%;*}
merge=$(sbatch --parsable --dependency="afterok:$array" --kill-on-invalid-dep=yes "$here/merge.sbatch" "$@")
merge=${merge%%;*}
echo "array $array ($n tasks), merge $merge (after the array succeeds)"
