#!/usr/bin/env bash
# Queues a sharded reproduction on Slurm: N array tasks of scripts/slurm/reproduce.sbatch, then
# scripts/slurm/merge.sbatch once every task has succeeded. Run it from the checkout.
#
#   scripts/slurm/submit.sh N [pmsgp reproduce arguments]    e.g.  scripts/slurm/submit.sh 8 --quick
set -euo pipefail
n=${1:?usage: scripts/slurm/submit.sh N [pmsgp reproduce arguments]}
shift
case $n in '' | *[!0-9]* | 0) echo "submit.sh: N must be a whole number from 1, not '$n'" >&2; exit 2 ;; esac
export PMSGP_ARGS="$*"
cd "$(dirname "$0")/../.."
job=$(sbatch --parsable --export=ALL --array="0-$((n - 1))" scripts/slurm/reproduce.sbatch)
# --parsable prints "jobid[;cluster]".
sbatch --export=ALL --dependency="afterok:${job%%;*}" scripts/slurm/merge.sbatch
