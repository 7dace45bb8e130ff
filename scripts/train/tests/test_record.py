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
    # Weights over the limit (SE-ResUNet's 65 MB) leave best.pt out too, and a stale one goes.
    R.save(run, rec)
    assert (rec / "best.pt").is_file()
    info = R.save(run, rec, max_mb=1e-6)
    assert "best.pt" not in info["files"] and not (rec / "best.pt").exists()
    assert R.main(["save", "--run", str(tmp_path / "none"), "--to", str(rec)]) == 2


def test_a_run_cut_within_an_epoch_is_saved_with_its_partial_and_resumes_exactly_elsewhere(
    tiny_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    straight, cut, elsewhere, rec = (tmp_path / n for n in ("straight", "cut", "elsewhere", "rec"))
    size = dict(batch=2, steps=4, val=2)
    T.main(tiny_args("ggcnn", tiny_dataset, straight, 2, **size))
    real_save, seen = T.save_atomic, []

    def save_then_die(obj, path):  # type: ignore[no-untyped-def]
        real_save(obj, path)
        if path.name == "partial.pt":
            seen.append(1)
            if len(seen) == 5:  # epoch 2, after its second step
                raise KeyboardInterrupt

    monkeypatch.setattr(T, "save_atomic", save_then_die)
    with pytest.raises(KeyboardInterrupt):
        T.main(tiny_args("ggcnn", tiny_dataset, cut, 2, "--partial-seconds", "0.000001", **size))
    monkeypatch.setattr(T, "save_atomic", real_save)
    info = R.save(cut, rec)
    assert info["epochs_done"] == 1 and info["batches_into_next"] == 2
    assert {"checkpoint.pt", "partial.pt"} <= set(info["files"])
    assert R.restore(rec, elsewhere)
    T.main(tiny_args("ggcnn", tiny_dataset, elsewhere, 2, "--resume", **size))
    a = torch.load(straight / "checkpoint.pt", weights_only=False)
    b = torch.load(elsewhere / "checkpoint.pt", weights_only=False)
    assert all(torch.equal(a["model"][k], b["model"][k]) for k in a["model"])
    # A partial.pt alone (cut in the first epoch) is a run too: saved, and never overwritten.
    with pytest.raises(FileExistsError):
        R.restore(rec, cut)
