#!/usr/bin/env bash
# The whole test suite: unit tests, integration tests that run the real binary, doc tests, and
# the training package's pytest suite (scripts/train/tests, tiny data, CPU) in its pinned
# virtual environment (scripts/train/setup.sh, idempotent), and the Python package's (built with
# `pip install .` into .venv, python/tests and its examples; scripts/python.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo test --locked "$@"
scripts/train/setup.sh
(cd scripts/train && ../../.venv-train/bin/python -m pytest)
PROFILE=dev scripts/python.sh
