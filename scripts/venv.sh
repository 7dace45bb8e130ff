#!/usr/bin/env bash
# scripts/venv.sh VENV REQUIREMENTS [PACKAGE]: creates the virtual environment VENV and installs
# the pinned REQUIREMENTS into it (a file with --hash lines is installed in pip's hash-checking
# mode: every package must match its sha256), then the local PACKAGE folder, if given, editable
# and without dependencies or build isolation (REQUIREMENTS holds its build backend), so nothing
# unpinned is fetched. Idempotent: the sha256 of the requirements file (and of PACKAGE's
# pyproject.toml) is stored in the venv after a successful install, so a second run with unchanged
# pins is a no-op (no pip call, no network), and a changed pin reinstalls. The hash is written only after pip succeeds, so an
# interrupted install is retried next time rather than taken as done. PYTHON picks the
# interpreter (default python3.11, else python3).
set -euo pipefail
VENV="$1"
REQ="$2"
PACKAGE="${3:-}"
STAMP="$VENV/.requirements.sha256"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null 2>&1 || PY=python3

want="$(cat "$REQ" ${PACKAGE:+"$PACKAGE/pyproject.toml"} | sha256sum | cut -d' ' -f1)"
if [ -x "$VENV/bin/python" ] && [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$want" ]; then
    echo "setup: $VENV is up to date" >&2
    exit 0
fi

if [ ! -x "$VENV/bin/python" ]; then
    "$PY" -m venv "$VENV"
fi
# The venv ignores itself (as Python 3.13's venv does), so the repository's .gitignore needs no
# entry for it and git status stays clean.
[ -f "$VENV/.gitignore" ] || echo '*' >"$VENV/.gitignore"
"$VENV/bin/python" -m pip install --quiet --upgrade pip
"$VENV/bin/python" -m pip install --quiet -r "$REQ"
if [ -n "$PACKAGE" ]; then
    "$VENV/bin/python" -m pip install --quiet --quiet --no-deps --no-build-isolation -e "$PACKAGE"
fi
echo "$want" >"$STAMP"
echo "setup: installed $REQ into $VENV" >&2
