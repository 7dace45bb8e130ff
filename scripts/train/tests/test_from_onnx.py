"""The committed GR-ConvNet read back into models.py computes what onnxruntime computes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
import torch

from pmsgp_train import models
from pmsgp_train.from_onnx import load_onnx_weights

COMMITTED = Path(__file__).resolve().parents[3] / "assets/models/grconvnet.onnx"


def test_the_committed_grconvnet_runs_in_torch_as_in_onnxruntime() -> None:
    net = load_onnx_weights(models.build("grconvnet", seed=5), COMMITTED)
    x = np.random.default_rng(0).uniform(-0.5, 0.5, (1, 4, 224, 224)).astype(np.float32)
    with torch.no_grad():
        mine = [t.numpy() for t in net(torch.from_numpy(x))]
    session = ort.InferenceSession(str(COMMITTED), providers=["CPUExecutionProvider"])
    theirs = session.run(None, {session.get_inputs()[0].name: x})
    for a, b in zip(mine, theirs):
        assert np.abs(a - b).max() < 1e-4


def test_a_file_of_another_network_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="grconvnet.onnx"):
        load_onnx_weights(models.build("ggcnn"), COMMITTED)
