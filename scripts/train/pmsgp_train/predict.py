"""Running a trained network, from a training checkpoint (.pt) or an exported model (.onnx), on
batches of input tensors, so Acc is computed the same way for both."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from . import models

OUTPUT_NAMES = ("pos", "cos", "sin", "width")
INPUT_NAME = "input"

BatchMaps = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class Predictor(Protocol):
    def __call__(self, x: np.ndarray) -> BatchMaps:
        """N x 4 x 224 x 224 float32 -> the four maps, each N x 224 x 224."""
        ...


def load_checkpoint(path: Path, device: str = "cpu") -> tuple[torch.nn.Module, dict[str, Any]]:
    """The network of a checkpoint.pt / best.pt in eval mode, and the checkpoint's dict."""
    ckpt = torch.load(Path(path), map_location=device, weights_only=False)
    if "arch" not in ckpt or "model" not in ckpt:
        raise ValueError(f"{path}: not a pmsgp_train checkpoint (no arch/model)")
    model = models.build_from_recipe({**ckpt["recipe"], "arch": ckpt["arch"]})
    model.load_state_dict(ckpt["model"])
    return model.to(device).eval(), ckpt


class TorchPredictor:
    def __init__(self, model: torch.nn.Module, device: str = "cpu") -> None:
        self.model, self.device = model.eval(), device

    @torch.no_grad()
    def __call__(self, x: np.ndarray) -> BatchMaps:
        out = self.model(torch.from_numpy(np.ascontiguousarray(x, np.float32)).to(self.device))
        return tuple(o[:, 0].float().cpu().numpy() for o in out)  # type: ignore[return-value]


class OnnxPredictor:
    """onnxruntime on the CPU: the whole batch in one run where the model's batch dimension is
    dynamic (as `export` writes it), else one image at a time."""

    def __init__(self, path: Path) -> None:
        import onnxruntime as ort

        self.session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        inputs = self.session.get_inputs()
        if len(inputs) != 1:
            raise ValueError(f"{path}: expected one input, found {len(inputs)}")
        self.input = inputs[0].name
        self.batched = not isinstance(inputs[0].shape[0], int)
        names = [o.name for o in self.session.get_outputs()]
        # By name as the harness looks them up, else by order.
        self.outputs = list(OUTPUT_NAMES) if all(n in names for n in OUTPUT_NAMES) else names[:4]

    def __call__(self, x: np.ndarray) -> BatchMaps:
        if self.batched:
            out = self.session.run(self.outputs, {self.input: np.ascontiguousarray(x, np.float32)})
            return tuple(o[:, 0].astype(np.float32) for o in out)  # type: ignore[return-value]
        per_image = [
            self.session.run(self.outputs, {self.input: np.ascontiguousarray(x[i : i + 1], np.float32)})
            for i in range(len(x))
        ]
        return tuple(np.concatenate([o[k][:, 0] for o in per_image]).astype(np.float32) for k in range(4))  # type: ignore[return-value]


def load_predictor(path: Path, device: str = "cpu") -> tuple[Predictor, dict[str, Any]]:
    """A predictor for a .pt or .onnx file, and what is known of its training (the recipe, for
    a checkpoint; empty for ONNX)."""
    path = Path(path)
    if path.suffix == ".onnx":
        return OnnxPredictor(path), {}
    model, ckpt = load_checkpoint(path, device)
    return TorchPredictor(model, device), {"arch": ckpt["arch"], "epoch": ckpt["epoch"], "recipe": ckpt["recipe"]}
