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
# How long (derived from measured work, not timed on a cluster): the full reproduction is
# 6,857 s of attempt work on one core (results/reference of 2026-12-25, a3a22b1's build: the
# attempts' wall_ms summed over its 180 trials, 3,499 s of wall on 2 cores of an AMD EPYC;
# 10,726 s on the AVX2 machine the day before, 35,956 s on 2026-12-17 with the 32-channel
# GR-ConvNet), so 8 tasks of 8 cores would take about 6,857 / 64 = 107 s if it spread evenly;
# but a task is never shorter than its longest trial, 234 s there (a 100-object PMSGP trial;
# the 40 such trials are dealt five to a task and run side by side on its cores), so expect 4-8
# minutes a task.
# --time=04:00:00 leaves room for slower nodes; the merge takes seconds.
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
