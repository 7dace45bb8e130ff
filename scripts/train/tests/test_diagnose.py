"""The diagnosis tells a network that learned the angles from one that learned a constant."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pmsgp_train.data import GraspDataset, read_manifest, rows_of_split
from pmsgp_train.diagnose import diagnose, main


def test_the_targets_themselves_score_no_error_and_a_constant_angle_scores_one_decile(tiny_dataset: Path) -> None:
    data = GraspDataset(tiny_dataset, rows_of_split(read_manifest(tiny_dataset), "train"))
    targets = {data.sample(i).x.tobytes(): data.sample(i).y for i in range(len(data))}

    def perfect(x: np.ndarray):  # type: ignore[no-untyped-def]
        y = targets[x[0].tobytes()]
        return tuple(y[k][None] for k in range(4))

    def constant(x: np.ndarray):  # type: ignore[no-untyped-def]
        y = targets[x[0].tobytes()]
        return y[0][None], np.ones_like(y[1])[None], np.zeros_like(y[2])[None], y[3][None] / 2

    good, flat = diagnose(perfect, data), diagnose(constant, data)
    assert good.images == flat.images > 0
    assert good.angle_error_deg < 1e-6 and abs(good.width_ratio - 1.0) < 1e-6
    assert flat.angle_error_deg > 10.0 and abs(flat.width_ratio - 0.5) < 1e-6
    assert flat.top_angle_deciles_deg and set(flat.top_angle_deciles_deg) == {0.0}
    # The targets' own top grasp is in place and at its label's angle; the constant one is in
    # place but, at half width and angle 0, matches no more often than when turned.
    assert good.acc_label_angle == good.acc == 1.0
    assert flat.acc <= flat.acc_label_angle


def test_a_missing_dataset_is_exit_2(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["--model", str(tmp_path / "m.onnx"), "--dataset", str(tmp_path / "none")]) == 2
    assert "none" in capsys.readouterr().err
