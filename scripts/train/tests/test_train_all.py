"""scripts/train-all.sh's fine-tuning queue on the CPU: EXTRA_DATA pools a second dataset and
INIT_RUNS starts a network from another run's best.pt, and a network with no such file from
its seed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from tinydata import make_dataset

from pmsgp_train import train as T

REPO = Path(__file__).resolve().parents[3]


def test_train_all_fine_tunes_on_both_datasets_from_the_given_runs(dataset224: Path, tmp_path: Path) -> None:
    extra = make_dataset(tmp_path / "meshes", size=224, n_train=2, n_test=1, n_objects=0)
    first = tmp_path / "first"
    assert T.main([
        "--arch", "ggcnn", "--dataset", str(dataset224), "--out", str(first / "ggcnn"), "--recipe", "cpu",
        "--epochs", "1", "--batches-per-epoch", "1", "--batch-size", "1", "--val-images", "1", "--quiet",
        "--channels-last", "--regression", "grasps",
    ]) == 0  # fmt: skip
    runs = tmp_path / "runs"
    env = {
        **os.environ,
        "PYTHON": sys.executable,
        "DATA_DIR": str(dataset224),
        "EXTRA_DATA": str(extra),
        "INIT_RUNS": str(first),
        "RUNS_DIR": str(runs),
        "TRAIN_RECORD": str(tmp_path / "no-record"),
        "ARCHS": "ggcnn ggcnn2",
        "EPOCHS": "1",
        "BATCHES": "1",
        "VAL_IMAGES": "1",
        "JOBS": "1",
    }
    r = subprocess.run([str(REPO / "scripts" / "train-all.sh")], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "ggcnn2 starts from its seed" in r.stdout, r.stdout
    tuned = json.loads((runs / "ggcnn" / "recipe.json").read_text())
    assert tuned["dataset"] == [str(dataset224.resolve()), str(extra.resolve())]
    assert tuned["recipe"]["init"] == str((first / "ggcnn" / "best.pt").resolve()) and tuned["recipe"]["init_epoch"] == 1
    fresh = json.loads((runs / "ggcnn2" / "recipe.json").read_text())
    assert fresh["recipe"]["init"] is None and len(fresh["dataset"]) == 2
