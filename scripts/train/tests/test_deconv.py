"""Transposed convolutions rewritten as convolutions (deconv.py): the same outputs as torch's
ConvTranspose2d for every stride, padding and output padding the networks use and some they
do not, the weights recoverable, and the command's errors."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from pmsgp_train import deconv as D
from pmsgp_train import export as E
from pmsgp_train import models


def exported(module: torch.nn.Module, x: torch.Tensor, dynamic: bool = False) -> onnx.ModelProto:
    f = io.BytesIO()
    axes = {n: {0: "b", 2: "h", 3: "w"} for n in ("x", "y")} if dynamic else None
    torch.onnx.export(module, (x,), f, opset_version=17, input_names=["x"], output_names=["y"], dynamic_axes=axes, dynamo=False)
    return onnx.load_from_string(f.getvalue())


def run(model: onnx.ModelProto, x: np.ndarray) -> np.ndarray:
    s = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    return s.run(None, {"x": x})[0]


# (in, out, kernel, stride, padding, output padding): GR-ConvNet's three, GG-CNN's three,
# FCG-Net's stride-2 3 x 3, and shapes where a phase has fewer taps than another or a padding
# of 0 or above the stride.
SHAPES = [
    (16, 16, 9, 1, 4, 0), (64, 32, 4, 2, 1, 1), (32, 16, 4, 2, 2, 1),
    (8, 8, 3, 2, 1, 1), (8, 16, 5, 2, 2, 1), (16, 32, 9, 3, 3, 1), (64, 32, 3, 2, 1, 1),
    (5, 3, 4, 3, 0, 2), (4, 6, 7, 2, 3, 0), (3, 3, 2, 1, 0, 0), (3, 2, 1, 1, 0, 0),
]  # fmt: skip


@pytest.mark.parametrize("shape", SHAPES)
def test_a_rewritten_transposed_convolution_gives_torchs_output(shape: tuple) -> None:
    cin, cout, k, s, p, op = shape
    torch.manual_seed(sum(shape))
    m = torch.nn.ConvTranspose2d(cin, cout, k, stride=s, padding=p, output_padding=op).eval()
    x = torch.randn(2, cin, 13, 11)
    model = exported(m, x)
    assert D.rewrite(model) == 1
    onnx.checker.check_model(model, full_check=True)
    assert "ConvTranspose" not in [n.op_type for n in model.graph.node]
    got, want = run(model, x.numpy()), m(x).detach().numpy()
    assert got.shape == want.shape
    assert np.abs(got - want).max() < 1e-5
    # The weights come back as torch holds them.
    inits = {i.name: onnx.numpy_helper.to_array(i) for i in model.graph.initializer}
    back = D.original_weights(model, inits)
    w, b = (back[n] for n in sorted(back, key=lambda n: "bias" in n))
    assert np.array_equal(w, m.weight.detach().numpy()) and np.array_equal(b, m.bias.detach().numpy())


def test_what_the_rewrite_does_not_cover_is_left_as_it_was() -> None:
    x = torch.randn(1, 4, 9, 9)
    for m in (
        torch.nn.ConvTranspose2d(4, 4, 3, stride=2, groups=2),
        torch.nn.ConvTranspose2d(4, 4, 3, stride=(1, 2)),
        torch.nn.ConvTranspose2d(4, 4, 3, dilation=2),
        torch.nn.ConvTranspose2d(4, 4, 3, padding=(1, 0)),
    ):
        model = exported(m.eval(), x)
        before = model.SerializeToString()
        assert D.rewrite(model) == 0
        assert model.SerializeToString() == before


def test_every_network_exports_without_transposed_convolutions(tmp_path: Path) -> None:
    for arch in ("ggcnn", "grconvnet"):
        ckpt = tmp_path / f"{arch}.pt"
        net = models.build(arch, seed=2, channels=8 if arch == "grconvnet" else None).eval()
        torch.save({"arch": arch, "epoch": 1, "recipe": {"channels": 8 if arch == "grconvnet" else None, "dropout": 0.0}, "model": net.state_dict()}, ckpt)
        for fp16 in (False, True):
            out = tmp_path / f"{arch}-{fp16}.onnx"
            report = E.export(ckpt, out, fp16=fp16)
            assert report.ok and report.deconvs_rewritten == 3, report
            assert "ConvTranspose" not in [n.op_type for n in onnx.load(str(out)).graph.node]


def test_the_command_rewrites_a_file_and_refuses_what_is_not_a_model(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    net = torch.nn.Sequential(torch.nn.Conv2d(4, 8, 3, padding=1), torch.nn.ConvTranspose2d(8, 4, 4, stride=2, padding=1))
    x = torch.randn(1, 4, 32, 32)
    src, dst = tmp_path / "in.onnx", tmp_path / "out.onnx"
    onnx.save(exported(net.eval(), x, dynamic=True), str(src))
    assert D.main([str(src), str(dst)]) == 0
    assert "1 transposed convolutions rewritten" in capsys.readouterr().out
    assert [n.op_type for n in onnx.load(str(dst)).graph.node] == ["Conv", "Conv", "DepthToSpace", "Slice"]
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"not a model")
    assert D.main([str(bad), str(tmp_path / "never.onnx")]) == 2
    assert "bad.onnx" in capsys.readouterr().err and not (tmp_path / "never.onnx").exists()
