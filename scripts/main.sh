#!/usr/bin/env bash
# The main job. For now: pour and settle the 50-household high-clutter pile and print a summary;
# the GSR reproduction replaces this once policies and trials exist.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo run --release --locked --quiet -- pile --scene scenes/high-clutter-household.toml --out out/pile "$@"
