"""Shared fixtures: small scenes on the CPU renderer, run from the repository root (scenes and
models are read from the working directory, as the CLI reads them)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import pmsgp

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def _at_root(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)


@pytest.fixture
def scene() -> pmsgp.Scene:
    """Mid clutter at 4 objects: a trial in about a second on the CPU renderer."""
    return pmsgp.Scene(ROOT / "scenes/mid-clutter.toml", seed=3, objects=4)


def cli_binary() -> Path:
    """The CLI the tests compare with: PMSGP_BIN, else the debug build `cargo test` made."""
    path = Path(os.environ.get("PMSGP_BIN", ROOT / "target/debug/pmsgp"))
    if not path.exists():
        pytest.fail(f"{path}: no pmsgp binary to compare with (cargo build, or set PMSGP_BIN)")
    return path
