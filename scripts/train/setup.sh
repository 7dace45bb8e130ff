#!/usr/bin/env bash
# Creates the training virtual environment at <repo>/.venv-train (VENV_TRAIN), installs the
# hashed lock requirements.lock into it and then this package (pyproject.toml: pmsgp_train and its
# commands, pmsgp-train, pmsgp-train-export, ...); idempotent (scripts/venv.sh).
# The lock is made from pyproject.toml's pins by uv (PyPI's `uv`):
#   uv pip compile scripts/train/pyproject.toml --extra test --generate-hashes \
#       --python-version 3.11 --python-platform x86_64-manylinux_2_28 --no-header \
#       -o scripts/train/requirements.lock
# (resolved for x86-64 Linux, the machines this runs on: torch's CUDA wheels come unconditionally).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
exec "$ROOT/scripts/venv.sh" "${VENV_TRAIN:-$ROOT/.venv-train}" "$HERE/requirements.lock" "$HERE"
