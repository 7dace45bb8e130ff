#!/usr/bin/env bash
# Creates the training virtual environment at <repo>/.venv-train (VENV_TRAIN), installs the
# hashed lock requirements.lock into it and then this package (pyproject.toml: pmsgp_train and its
# commands, pmsgp-train, pmsgp-train-export, ...); idempotent (scripts/venv.sh).
# The lock is made from pyproject.toml's pins by uv (PyPI's `uv`):
#   uv pip compile scripts/train/pyproject.toml --extra test --generate-hashes \
#       --python-version 3.11 --no-header -o scripts/train/requirements.lock
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
exec "$ROOT/scripts/venv.sh" "${VENV_TRAIN:-$ROOT/.venv-train}" "$HERE/requirements.lock" "$HERE"
