"""A run saved to its record and restored on another machine resumes as if never interrupted."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from pmsgp_train import record as R
from pmsgp_train import train as T

from test_train import tiny_args


def test_a_restored_record_resumes_exactly_and_best_pt_loses_only_its_optimiser(tiny_dataset: Path, tmp_path: Path) -> None:
    straight, first, second, rec = (tmp_path / n for n in ("straight", "first", "second", "rec"))
    T.main(tiny_args("ggcnn", tiny_dataset, straight, 2))
    T.main(tiny_args("ggcnn", tiny_dataset, first, 1))
    info = R.save(first, rec)
    assert info["resumable"] and info["epochs_done"] == 1
    assert "optimizer" not in torch.load(rec / "best.pt", weights_only=False)
    # Another machine: only the record is there.
    assert R.restore(rec, second)
    T.main(tiny_args("ggcnn", tiny_dataset, second, 2, "--resume"))
    a = torch.load(straight / "checkpoint.pt", weights_only=False)
    b = torch.load(second / "checkpoint.pt", weights_only=False)
    assert all(torch.equal(a["model"][k], b["model"][k]) for k in a["model"])
    with pytest.raises(FileExistsError):
        R.restore(rec, second)


def test_a_checkpoint_over_the_limit_is_not_kept_and_restores_nothing(tiny_dataset: Path, tmp_path: Path) -> None:
    run, rec = tmp_path / "run", tmp_path / "rec"
    T.main(tiny_args("ggcnn", tiny_dataset, run, 1))
    info = R.save(run, rec, max_mb=0.001)
    assert not info["resumable"] and not (rec / "checkpoint.pt").exists()
    assert "starts this network again" in json.loads((rec / "RECORD.json").read_text())["note"]
    assert R.restore(rec, tmp_path / "fresh") == []
    assert R.main(["save", "--run", str(tmp_path / "none"), "--to", str(rec)]) == 2
