"""ONNX export round trips (torch against onnxruntime), fp16 weights, and Acc on both."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import onnx
import pytest
from onnx import TensorProto

from pmsgp_train import accuracy as A
from pmsgp_train import export as E
from pmsgp_train import train as T


def checkpoint(arch: str, dataset: Path, out: Path) -> Path:
    T.main([
        "--arch", arch, "--dataset", str(dataset), "--out", str(out), "--epochs", "1",
        "--batches-per-epoch", "1", "--batch-size", "1", "--val-images", "1", "--quiet",
    ])  # fmt: skip
    return out / "checkpoint.pt"


@pytest.fixture(scope="module")
def ggcnn_ckpt(tiny_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return checkpoint("ggcnn", tiny_dataset, tmp_path_factory.mktemp("ggcnn"))


@pytest.fixture(scope="module")
def grconvnet_ckpt(tiny_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return checkpoint("grconvnet", tiny_dataset, tmp_path_factory.mktemp("grconvnet"))


def signature(path: Path) -> tuple[list, list, int]:
    m = onnx.load(str(path))
    dims = lambda v: [d.dim_param or d.dim_value for d in v.type.tensor_type.shape.dim]  # noqa: E731
    io = lambda vs: [(v.name, v.type.tensor_type.elem_type, dims(v)) for v in vs]  # noqa: E731
    return io(m.graph.input), io(m.graph.output), m.opset_import[0].version


def test_export_round_trip(ggcnn_ckpt: Path, tmp_path: Path) -> None:
    out = tmp_path / "ggcnn.onnx"
    assert E.main(["--checkpoint", str(ggcnn_ckpt), "--out", str(out)]) == 0
    ins, outs, opset = signature(out)
    F = TensorProto.FLOAT
    assert ins == [("input", F, ["batch", 4, 224, 224])]
    assert outs == [(n, F, ["batch", 1, 224, 224]) for n in ("pos", "cos", "sin", "width")]
    assert opset == 17


def test_fp16_export_round_trip_halves_the_file(grconvnet_ckpt: Path, tmp_path: Path) -> None:
    r32 = E.export(grconvnet_ckpt, tmp_path / "g32.onnx")
    r16 = E.export(grconvnet_ckpt, tmp_path / "g16.onnx", fp16=True)
    assert r32.ok and max(r32.max_abs_diff.values()) < 1e-4
    assert r16.ok and max(r16.max_abs_diff.values()) < 1e-2 and r16.fp16_tensors > 0
    assert r16.bytes < 0.55 * r32.bytes
    # The harness feeds and reads float32: only the stored weights changed.
    assert signature(tmp_path / "g16.onnx")[:2] == signature(tmp_path / "g32.onnx")[:2]
    m = onnx.load(str(tmp_path / "g16.onnx"))
    assert all(i.data_type != TensorProto.FLOAT for i in m.graph.initializer if i.dims and np.prod(i.dims) > 64)


def test_acc_is_the_same_from_the_checkpoint_and_its_onnx(ggcnn_ckpt: Path, tiny_dataset: Path, tmp_path: Path) -> None:
    onnx_file = tmp_path / "m.onnx"
    E.export(ggcnn_ckpt, onnx_file)
    per_pt, per_onnx, js = tmp_path / "pt.csv", tmp_path / "onnx.csv", tmp_path / "acc.json"
    A.main(["--model", str(ggcnn_ckpt), "--dataset", str(tiny_dataset), "--per-image", str(per_pt), "--json", str(js)])
    A.main(["--model", str(onnx_file), "--dataset", str(tiny_dataset), "--per-image", str(per_onnx)])
    a, b = list(csv.DictReader(per_pt.open())), list(csv.DictReader(per_onnx.open()))
    assert list(a[0]) == ["id", "correct", "x", "y", "theta_deg", "length", "jaw"]
    assert [r["id"] for r in a] == ["0006", "0007", "0008"]
    assert [(r["correct"], r["x"], r["y"]) for r in a] == [(r["correct"], r["x"], r["y"]) for r in b]
    report = json.loads(js.read_text())
    assert report["split"] == "test" and report["images"] == 3 and report["empty"] == 1
    assert report["evaluated"] == 2 and not report["include_empty"] and len(report["wilson95"]) == 2
    assert report["trained"]["arch"] == "ggcnn"


def test_a_network_trained_at_112_exports_to_the_224_contract(tiny_dataset: Path, tmp_path: Path) -> None:
    # FCG-Net at half resolution: its Mish and transposed-convolution rewrites act inside the
    # wrapper, and onnxruntime on the file computes what torch computes.
    T.main([
        "--arch", "fcgnet", "--dataset", str(tiny_dataset), "--out", str(tmp_path / "run"), "--epochs", "1",
        "--batches-per-epoch", "1", "--batch-size", "1", "--val-images", "1", "--quiet", "--input-size", "112",
    ])  # fmt: skip
    report = E.export(tmp_path / "run" / "checkpoint.pt", tmp_path / "f.onnx")
    assert report.ok and max(report.max_abs_diff.values()) < 1e-4 and report.deconvs_rewritten > 0
    ins, outs, _ = signature(tmp_path / "f.onnx")
    assert ins == [("input", TensorProto.FLOAT, ["batch", 4, 224, 224])]
    assert all(dims == ["batch", 1, 224, 224] for _, _, dims in outs)
    ops = [n.op_type for n in onnx.load(str(tmp_path / "f.onnx")).graph.node]
    assert "AveragePool" in ops and "Resize" in ops and "Softplus" not in ops


def test_export_needs_a_checkpoint(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        E.main(["--out", str(tmp_path / "x.onnx")])
