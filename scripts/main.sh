#!/usr/bin/env bash
# The main job: reproduce the paper's Tables I-V (5 trials each at the paper's object counts)
# into out/reproduce/, with tables.md, tables.csv and plots/. Extra arguments go to
# `pmsgp reproduce`: --quick for a minutes-long check, --only I,III, --resume after a crash.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo run --release --locked --quiet -- reproduce --out out/reproduce "$@"
