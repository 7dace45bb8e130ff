#!/usr/bin/env bash
# The Python package: builds and installs it into <repo>/.venv (`pip install .`, maturin), runs
# its tests (python/tests, which run the numpy example and compare with the CLI: PMSGP_BIN, else
# the debug binary `cargo test` built, built here when missing), then installs it into the
# training environment (.venv-train, where torch is) and runs the PyTorch example there.
# PROFILE (default release, as a user's `pip install .`): scripts/test.sh passes dev, whose
# dependencies `cargo test` has already built. The second install reuses the first's build.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh >/dev/null
install() {
    PATH="$PWD/.venv/bin:$PATH" MATURIN_PEP517_ARGS="--profile ${PROFILE:-release}" \
        "$1" -m pip install --quiet --no-build-isolation --no-deps .
}
install .venv/bin/python
[ -n "${PMSGP_BIN:-}" ] || [ -x target/debug/pmsgp ] || cargo build --locked --quiet --bin pmsgp
.venv/bin/python -m pytest -q python/tests "$@"
scripts/train/setup.sh >/dev/null
.venv-train/bin/python -m pip install --quiet "$(grep '^maturin==' python/requirements.txt)"
install .venv-train/bin/python
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
.venv-train/bin/python python/examples/torch_policy.py "$out"
