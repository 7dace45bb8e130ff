#!/usr/bin/env bash
# The gripper's calibration check (issue 14): the oracle (true masks, perfect plans) on every
# scene of experiments/, then its paper GSR and its failures by cause and by mechanism per
# scene (scripts/mechanisms.py). Usage: scripts/oracle-check.sh [SEED] [TRIALS] [OUT]
# Defaults: seed 0, 5 trials, out/oracle-check-SEED. SCENES="a b" picks scenes by name;
# PMSGP=path runs that binary instead of building this checkout's (to compare two builds side by
# side while one of them is being rebuilt).
set -euo pipefail
cd "$(dirname "$0")/.."
seed=${1:-0}
trials=${2:-5}
out=${3:-out/oracle-check-$seed}
scenes=${SCENES:-"mid-clutter mid-clutter-household high-clutter-household high-clutter-snacks high-clutter-toys high-clutter-ragdolls extreme-clutter-household extreme-clutter-snacks"}
bin=${PMSGP:-}
if [ -z "$bin" ]; then
    cargo build --release --locked --quiet
    bin=target/release/pmsgp
fi
for s in $scenes; do
    "$bin" run --scene "scenes/$s.toml" --policy oracle --seed "$seed" --trials "$trials" \
        --out "$out/$s" ${DEBUG:+--debug-dir "$out/$s/debug"} 2>&1 | { grep -v XDG_RUNTIME_DIR || true; }
done
python3 scripts/mechanisms.py "$out"/*/attempts.csv
