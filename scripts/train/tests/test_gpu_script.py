"""scripts/gpu-train.sh, the GPU path of issue 28 (part 7), run through on the CPU: the steps
after the dataset (training through scripts/train-all.sh, export) on a tiny dataset, so the script
a GPU machine will run is known to reach its ONNX files. The GPU itself is not tested here."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import onnx
import pytest

REPO = Path(__file__).resolve().parents[3]


def test_the_gpu_script_trains_and_exports_on_a_given_dataset(dataset224: Path, tmp_path: Path) -> None:
    out = tmp_path / "gpu"
    env = {
        **os.environ,
        "DEVICE": "cpu",
        "PYTHON": sys.executable,
        "DATA_DIR": str(dataset224),
        "ARCHS": "ggcnn",
        "EPOCHS": "1",
        "BATCHES": "1",
        "VAL_IMAGES": "1",
    }
    r = subprocess.run(
        [str(REPO / "scripts" / "gpu-train.sh"), str(out)], env=env, capture_output=True, text=True, timeout=600
    )
    assert r.returncode == 0, r.stdout + r.stderr + (out / "log.txt").read_text()
    times = (out / "times.txt").read_text()
    assert "train " in times and "export-ggcnn " in times, times
    assert "dataset " not in times, "a given dataset is not made again"
    model = onnx.load(str(out / "ggcnn.onnx"))
    assert [i.name for i in model.graph.input] == ["input"]
    assert len(model.graph.output) == 4
    log = (out / "runs" / "ggcnn" / "log.csv").read_text().splitlines()
    assert len(log) == 2, log  # the header and the one epoch asked for


def test_the_gpu_script_refuses_a_python_without_a_gpu(tmp_path: Path) -> None:
    import torch

    if torch.cuda.is_available():
        pytest.skip("a GPU machine: the script would start its real work")
    env = {**os.environ, "PYTHON": sys.executable, "DATA_DIR": str(tmp_path)}
    env.pop("DEVICE", None)
    r = subprocess.run(
        [str(REPO / "scripts" / "gpu-train.sh"), str(tmp_path / "gpu")], env=env, capture_output=True, text=True
    )
    assert r.returncode == 2, r.stderr
    assert "sees no GPU" in r.stderr and "DEVICE=cpu" in r.stderr
