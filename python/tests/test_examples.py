"""The README's examples run as written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import ROOT


def test_the_numpy_example_runs_and_reports_both_policies(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, str(ROOT / "python/examples/numpy_policy.py"), str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, check=True,
    )
    lines = done.stdout.strip().splitlines()
    assert [line.split(":")[0].strip() for line in lines] == ["highest-point", "pmsgp"], done.stdout
    assert (tmp_path / "highest-point" / "attempts.csv").exists()
    assert (tmp_path / "pmsgp" / "summary.json").exists()
