#!/usr/bin/env bash
# One shard of `pmsgp reproduce` per Slurm array task: task K of an array of N runs shard K/N
# into $SHARDS/K. Queue it with the merge after it (scripts/slurm/submit.sh does both):
#
#   jobid=$(sbatch --parsable --array=0-7 scripts/slurm/reproduce.sbatch)
#   sbatch --dependency=afterok:$jobid scripts/slurm/merge.sbatch
#
# The array must be 0..N-1 (N = SLURM_ARRAY_TASK_COUNT; a throttle such as %4 is fine). Run it
# from the checkout (sbatch starts it in the submit folder) after `cargo build --release`.
# Environment (sbatch passes the caller's on by default):
#   PMSGP       the binary (default target/release/pmsgp)
#   SHARDS      the shards' parent folder (default out/shards)
#   PMSGP_ARGS  more `pmsgp reproduce` arguments, split on spaces (e.g. "--quick --only I,III")
# A task that is requeued (preempted, or run again by hand) carries on with --resume: its
# finished trials are kept. scripts/slurm/local.sh runs the same tasks in a loop, without Slurm.
# How long (derived from measured work, not timed on a cluster): the full reproduction is about
# 36,000 s of trial work on one core (results/reference, 2026-12-17, with the 32-channel
# GR-ConvNet: tables.md's "Where the time goes"), so 8 tasks of 8 cores would take about
# 36,000 / 64 s = 10 minutes if it spread evenly; but a task is never shorter than its longest
# trial, a 100-object PMSGP trial of about 18 minutes (Table V: 5,544 s for 5 trials), so expect
# 20-30 minutes a task. --time=04:00:00 leaves room for slower nodes; the merge takes seconds.
#SBATCH --job-name=pmsgp-reproduce
#SBATCH --array=0-7
#SBATCH --cpus-per-task=8
#SBATCH --mem=8G
#SBATCH --time=04:00:00
#SBATCH --requeue
set -euo pipefail
k=${SLURM_ARRAY_TASK_ID:?not an array task: submit with sbatch --array=0-N}
n=${SLURM_ARRAY_TASK_COUNT:?not an array task: submit with sbatch --array=0-N}
pmsgp=${PMSGP:-target/release/pmsgp}
shards=${SHARDS:-out/shards}
# One trial per core the job was given (units run one per RAYON_NUM_THREADS thread).
if [ -n "${SLURM_CPUS_PER_TASK:-}" ]; then
    export RAYON_NUM_THREADS=$SLURM_CPUS_PER_TASK
fi
# shellcheck disable=SC2086 # PMSGP_ARGS is a list of arguments
exec "$pmsgp" reproduce ${PMSGP_ARGS:-} --shard "$k/$n" --resume --out "$shards/$k"
