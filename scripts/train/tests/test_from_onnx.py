"""The committed GR-ConvNet read back into models.py computes what onnxruntime computes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
import torch

from pmsgp_train import models
from pmsgp_train.from_onnx import build_from_onnx, load_onnx_weights

COMMITTED = Path(__file__).resolve().parents[3] / "assets/models/grconvnet.onnx"


def test_the_committed_grconvnet_runs_in_torch_as_in_onnxruntime() -> None:
    net = build_from_onnx("grconvnet", COMMITTED)
    x = np.random.default_rng(0).uniform(-0.5, 0.5, (1, 4, 224, 224)).astype(np.float32)
    with torch.no_grad():
        mine = [t.numpy() for t in net(torch.from_numpy(x))]
    session = ort.InferenceSession(str(COMMITTED), providers=["CPUExecutionProvider"])
    theirs = session.run(None, {session.get_inputs()[0].name: x})
    for a, b in zip(mine, theirs):
        assert np.abs(a - b).max() < 1e-4


def with_trained_batch_norms(net: torch.nn.Module, seed: int) -> None:
    """Gives `net` a trained network's batch-norm statistics: fresh ones are all 0 and 1, which
    the exporter stores once under one name."""
    g = torch.Generator().manual_seed(seed)
    for m in net.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.1, 0.1, generator=g)
            m.running_var.uniform_(0.5, 1.5, generator=g)


def test_the_channel_size_comes_from_the_file(tmp_path: Path) -> None:
    from pmsgp_train.export import export

    x = torch.from_numpy(np.random.default_rng(1).uniform(-0.5, 0.5, (1, 4, 224, 224)).astype(np.float32))
    for channels in (8, 16):
        exported = models.build("grconvnet", seed=1, channels=channels).eval()
        with_trained_batch_norms(exported, seed=channels)
        ckpt = tmp_path / f"gr{channels}.pt"
        torch.save({"arch": "grconvnet", "epoch": 1, "recipe": {"channels": channels, "dropout": 0.0}, "model": exported.state_dict()}, ckpt)
        path = tmp_path / f"gr{channels}.onnx"
        export(ckpt, path)
        net = build_from_onnx("grconvnet", path)
        with torch.no_grad():
            for a, b in zip(net(x), exported(x)):
                assert (a - b).abs().max() < 1e-4
    with pytest.raises(ValueError, match="gr8.onnx"):
        load_onnx_weights(models.build("grconvnet", seed=5), tmp_path / "gr8.onnx")


def test_the_input_size_comes_from_the_file(tmp_path: Path) -> None:
    # A network exported at 112 (models.Downscaled) opens with the average pool of its input.
    from pmsgp_train.export import export

    exported = models.build("grconvnet", seed=2, channels=8, input_size=112).eval()
    with_trained_batch_norms(exported, seed=2)
    ckpt = tmp_path / "gr112.pt"
    recipe = {"channels": 8, "dropout": 0.0, "input_size": 112}
    torch.save({"arch": "grconvnet", "epoch": 1, "recipe": recipe, "model": exported.state_dict()}, ckpt)
    export(ckpt, tmp_path / "gr112.onnx")
    net = build_from_onnx("grconvnet", tmp_path / "gr112.onnx")
    assert isinstance(net, models.Downscaled) and net.factor == 2
    x = torch.from_numpy(np.random.default_rng(2).uniform(-0.5, 0.5, (1, 4, 224, 224)).astype(np.float32))
    with torch.no_grad():
        for a, b in zip(net(x), exported(x)):
            assert (a - b).abs().max() < 1e-4


def test_a_file_of_another_network_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="grconvnet.onnx"):
        load_onnx_weights(models.build("ggcnn"), COMMITTED)
