#!/usr/bin/env bash
# Merges the shards of scripts/slurm/reproduce.sbatch into one report, as one machine would have
# written it ($OUT/tables.md, tables.csv, plots/, every run). Queue it after the array:
#
#   sbatch --dependency=afterok:$jobid scripts/slurm/merge.sbatch
#
# It runs in the submit folder (the checkout), as the shards did: merge reads the same
# experiment, scene and model files and refuses, naming the problem, shards of another request
# or build, or a shard missing or given twice. Environment: PMSGP, SHARDS as for the array;
# OUT, the report's folder (default out/reproduce).
#SBATCH --job-name=pmsgp-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=4G
#SBATCH --time=00:30:00
set -euo pipefail
pmsgp=${PMSGP:-target/release/pmsgp}
shards=${SHARDS:-out/shards}
out=${OUT:-out/reproduce}
dirs=()
for manifest in "$shards"/*/shard.json; do
    [ -e "$manifest" ] && dirs+=("$(dirname "$manifest")")
done
if [ ${#dirs[@]} -eq 0 ]; then
    echo "merge.sbatch: no shard in $shards (no $shards/*/shard.json)" >&2
    exit 2
fi
exec "$pmsgp" merge "${dirs[@]}" --out "$out"
