"""pmsgp.accuracy: a detector's Acc on a dataset split, the built-in ones and a Python callable,
on the committed split (assets/datasets/table-1-test, 40 images), against the CLI's figure."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import pmsgp

from conftest import ROOT, cli_binary

SPLIT = ROOT / "assets/datasets/table-1-test"


def test_a_builtin_detector_scores_as_the_cli_does(tmp_path: Path) -> None:
    got = pmsgp.accuracy(SPLIT, pmsgp.Detector("antipodal"))
    out = tmp_path / "acc.json"
    subprocess.run(
        [str(cli_binary()), "accuracy", "--detector", "antipodal", "--dataset", str(SPLIT), "--json", str(out)],
        check=True,
        capture_output=True,
    )
    cli = json.loads(out.read_text())
    assert got["acc"] == cli["acc"] and got["images"] == cli["images"] == 40
    assert got["detector"] == "antipodal" and "model" not in got


def test_a_python_callable_is_scored_by_the_same_rule() -> None:
    builtin = pmsgp.Detector("antipodal")
    calls: list[tuple[tuple[int, ...], tuple[int, ...], float]] = []

    def mine(rgb: npt.NDArray[np.uint8], depth: npt.NDArray[np.float32], fx: float) -> dict[str, Any]:
        calls.append((rgb.shape, depth.shape, fx))
        # float64 maps are accepted: they are converted as they are read.
        return {k: v.astype(np.float64) for k, v in builtin.maps(rgb, depth, fx).items()}

    got = pmsgp.accuracy(SPLIT, mine)
    want = pmsgp.accuracy(SPLIT, builtin)
    assert got["acc"] == want["acc"], "the same maps give the same verdicts"
    assert got["detector"] == "mine" and len(calls) == 40
    assert calls[0][0] == (224, 224, 3) and calls[0][1] == (224, 224) and calls[0][2] > 0
    assert pmsgp.accuracy(SPLIT, mine, name="antipodal via Python")["detector"] == "antipodal via Python"


def test_bad_detectors_and_arguments_are_input_errors_and_a_raise_is_the_callers() -> None:
    def small(rgb: Any, depth: Any, fx: float) -> dict[str, Any]:
        z = np.zeros((10, 10), np.float32)
        return {"quality": z, "angle": z, "width": z}

    with pytest.raises(pmsgp.InputError, match="`quality` has shape \\[10, 10\\]; the crop is 224 x 224"):
        pmsgp.accuracy(SPLIT, small)
    with pytest.raises(pmsgp.InputError, match="no `width`"):
        pmsgp.accuracy(SPLIT, lambda rgb, depth, fx: {"quality": np.zeros((224, 224)), "angle": np.zeros((224, 224))})
    with pytest.raises(pmsgp.InputError, match="no dict"):
        pmsgp.accuracy(SPLIT, lambda rgb, depth, fx: None)

    class Broken(Exception):
        pass

    def raising(rgb: Any, depth: Any, fx: float) -> dict[str, Any]:
        raise Broken("my detector failed")

    with pytest.raises(Broken, match="my detector failed"):
        pmsgp.accuracy(SPLIT, raising)
    with pytest.raises(pmsgp.InputError, match="callable"):
        pmsgp.accuracy(SPLIT, 42)  # type: ignore[arg-type]
    with pytest.raises(pmsgp.InputError, match="split"):
        pmsgp.accuracy(SPLIT, pmsgp.Detector("antipodal"), split="val")
    with pytest.raises(pmsgp.InputError, match="depth"):
        pmsgp.accuracy(SPLIT, pmsgp.Detector("antipodal"), depth="lidar")
    with pytest.raises(pmsgp.InputError, match="manifest.csv"):
        pmsgp.accuracy(ROOT / "scenes", pmsgp.Detector("antipodal"))
