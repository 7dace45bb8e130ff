#!/usr/bin/env bash
# The whole test suite: unit tests, integration tests that run the real binary, doc tests.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo test --locked "$@"
