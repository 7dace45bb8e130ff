"""int8 QDQ quantisation of an exported network: a model the harness can run (same signature,
quantised convolutions), repeatable, and a report that compares it with the fp32 file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnx
import pytest

from pmsgp_train import export as E
from pmsgp_train import quantise as Q
from test_export import checkpoint, signature


@pytest.fixture(scope="module")
def ggcnn_onnx(dataset224: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("q")
    ckpt = checkpoint("ggcnn", dataset224, d / "run")
    out = d / "ggcnn.onnx"
    assert E.main(["--checkpoint", str(ckpt), "--out", str(out)]) == 0
    return out


def test_a_quantised_model_keeps_the_signature_and_quantises_its_convolutions(
    ggcnn_onnx: Path, dataset224: Path, tmp_path: Path
) -> None:
    out = tmp_path / "ggcnn.int8.onnx"
    js = tmp_path / "report.json"
    args = ["--model", str(ggcnn_onnx), "--dataset", str(dataset224), "--split", "train", "--images", "2"]
    assert Q.main([*args, "--out", str(out), "--json", str(js)]) == 0
    assert signature(out)[:2] == signature(ggcnn_onnx)[:2]
    ops = [n.op_type for n in onnx.load(str(out)).graph.node]
    assert ops.count("QuantizeLinear") > 0 and ops.count("DequantizeLinear") > 0
    weights = [i for i in onnx.load(str(out)).graph.initializer if i.data_type == onnx.TensorProto.INT8]
    assert weights, "no int8 weights"
    r = json.loads(js.read_text())
    assert r["calibration_images"] == 2 and r["calibration"]["images"] == 2
    # Quantisation error is small but not zero: a report of exactly 0 would mean it compared a
    # file with itself.
    assert 0 < r["calibration"]["quality_max_abs"] < 0.5
    # The same call makes the same file.
    again = tmp_path / "again.onnx"
    assert Q.main([*args, "--out", str(again)]) == 0
    assert again.read_bytes() == out.read_bytes()


def test_a_missing_model_or_dataset_is_exit_2_naming_it(ggcnn_onnx: Path, tmp_path: Path, capsys) -> None:
    assert Q.main(["--model", str(tmp_path / "no.onnx"), "--dataset", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "no.onnx" in capsys.readouterr().err
    assert Q.main(["--model", str(ggcnn_onnx), "--dataset", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "manifest.csv" in err and not (tmp_path / "o").exists()


def test_calibration_inputs_are_the_harness_normalisation(dataset224: Path) -> None:
    xs = Q.inputs(dataset224, "train", 2, seed=0)
    assert len(xs) == 2 and xs[0].shape == (1, 4, 224, 224)
    # Depth is centred (clip(d - mean(d))), colour has one mean over its three channels removed.
    assert abs(float(xs[0][0, 0].mean())) < 1e-3
    assert abs(float(xs[0][0, 1:].mean())) < 1e-3
    assert np.isfinite(xs[0]).all()
