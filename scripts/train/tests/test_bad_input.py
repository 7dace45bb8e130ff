"""A dataset with a missing mask, a truncated TIFF or a grasps file with a NaN: the trainer and
the scorer exit 2 with one line naming the file, before any checkpoint is written."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from pmsgp_train import accuracy as A
from pmsgp_train import train as T
from pmsgp_train.data import read_manifest

from test_train import tiny_args

SUFFIX = {"mask": "_mask.png", "tiff": "_stereo_depth.tiff", "nan": "_grasps.txt"}
TINY_MODEL = Path(__file__).resolve().parents[3] / ".cache" / "models" / "grconvnet-tiny.onnx"


def broken(tiny_dataset: Path, tmp_path: Path, how: str) -> Path:
    """A copy of the tiny dataset with every image broken `how`, so whichever is read first fails."""
    data = tmp_path / "data"
    shutil.copytree(tiny_dataset, data)
    for row in read_manifest(data):
        f = data / row.group / f"{row.id}{SUFFIX[how]}"
        if how == "mask":
            f.unlink()
        elif how == "tiff":
            f.write_bytes(f.read_bytes()[:1000])
        else:
            f.write_text("nan;10;20;30;8\n" + f.read_text())
    return data


@pytest.mark.parametrize("how", sorted(SUFFIX))
def test_the_trainer_and_the_scorer_exit_2_naming_the_broken_file(
    tiny_dataset: Path, tmp_path: Path, how: str, capsys: pytest.CaptureFixture[str]
) -> None:
    data = broken(tiny_dataset, tmp_path, how)
    out = tmp_path / "run"
    code = T.main(tiny_args("ggcnn", data, out, 1))
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.startswith(f"error: {data}") and SUFFIX[how] in err and "\n" not in err, err
    assert not (out / "checkpoint.pt").exists()
    code = A.main(["--model", str(TINY_MODEL), "--dataset", str(data), "--split", "train"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.startswith(f"error: {data}") and SUFFIX[how] in err and "\n" not in err, err
