#!/usr/bin/env bash
# Creates the training virtual environment at <repo>/.venv-train (VENV_TRAIN) and installs
# requirements.txt into it; idempotent (scripts/venv.sh).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
exec "$ROOT/scripts/venv.sh" "${VENV_TRAIN:-$ROOT/.venv-train}" "$HERE/requirements.txt"
