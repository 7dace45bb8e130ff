#!/usr/bin/env bash
# The Python package: builds and installs it into <repo>/.venv (`pip install .`, maturin, the
# release profile, so the harness's dependencies are shared with `cargo build --release`), then
# runs its tests (python/tests) and examples (python/examples) there. The tests compare with
# the CLI: PMSGP_BIN, else the debug binary `cargo test` built (built here when missing).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null
PATH="$PWD/.venv/bin:$PATH" .venv/bin/python -m pip install --quiet --no-build-isolation .
[ -n "${PMSGP_BIN:-}" ] || [ -x target/debug/pmsgp ] || cargo build --locked --quiet --bin pmsgp
.venv/bin/python -m pytest -q python/tests "$@"
