#!/usr/bin/env bash
# How much of each committed scene's settled pile lies outside the camera's home view (issue 27,
# part 3): `pmsgp pile` for seeds 0..N-1 of every scene in scenes/, then scripts/pile-view.py.
# Usage: scripts/pile-view.sh [SEEDS] [OUT]   (defaults: 10 seeds, out/pile-view)
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=${1:-10}
out=${2:-out/pile-view}
bin=${PMSGP:-}
if [ -z "$bin" ]; then
    cargo build --release --locked --quiet
    bin=target/release/pmsgp
fi
for f in scenes/*.toml; do
    s=$(basename "$f" .toml)
    for ((seed = 0; seed < seeds; seed++)); do
        "$bin" pile --scene "$f" --seed "$seed" --out "$out/$s-$seed" 2>&1 | { grep -v XDG_RUNTIME_DIR || true; } >/dev/null
    done
done
python3 scripts/pile-view.py "$out"/*/
