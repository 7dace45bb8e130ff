#!/usr/bin/env bash
# Runs scripts/slurm/reproduce.sbatch and merge.sbatch as Slurm would, without Slurm: the array's
# N tasks one after another with SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT set, then the
# merge. For trying the recipe (and for its test, tests/shard_cli.rs); PMSGP, SHARDS and OUT as
# for the scripts.
#
#   scripts/slurm/local.sh N [pmsgp reproduce arguments]    e.g.  scripts/slurm/local.sh 3 --quick
set -euo pipefail
n=${1:?usage: scripts/slurm/local.sh N [pmsgp reproduce arguments]}
shift
case $n in '' | *[!0-9]* | 0) echo "local.sh: N must be a whole number from 1, not '$n'" >&2; exit 2 ;; esac
here=$(dirname "$0")
export PMSGP_ARGS="$*"
for ((k = 0; k < n; k++)); do
    SLURM_ARRAY_TASK_ID=$k SLURM_ARRAY_TASK_COUNT=$n bash "$here/reproduce.sbatch"
done
bash "$here/merge.sbatch"
