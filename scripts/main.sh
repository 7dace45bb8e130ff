#!/usr/bin/env bash
# The main job: five oracle trials on the mid-clutter scene (Table I's), printing the paper GSR
# with its 95 % interval and the failures by cause. The table reproduction replaces this once
# PMSGP and the baselines exist.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo run --release --locked --quiet -- run --scene scenes/mid-clutter.toml --policy oracle --out out/oracle-mid-clutter "$@"
