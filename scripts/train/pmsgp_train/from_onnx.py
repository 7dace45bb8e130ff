"""A network's weights back from the ONNX model the harness runs, into this package's model code.

Issue 30 asks for a PyTorch policy that runs the committed GR-ConvNet (assets/models) through
`models.py` instead of ONNX Runtime. The committed files are exports (`export.py`): in eval mode
the exporter folds each convolution's batch norm into it, so those convolutions' weights come
back under generated names (`onnx::Conv_167`) and their batch norms are gone. This reads them
back: every state-dict tensor the model keeps under its own name is copied; the folded
convolutions are the graph's Conv nodes whose weight has no state-dict name, matched in graph
order to the model's convolutions missing from the file (checked shape by shape), and their
batch norms are set to the identity (weight 1, bias 0, mean 0, variance 1 - eps), so the module
computes what the file computes. `--fp16` exports (weights stored as `NAME__fp16` behind a
Cast) are read too, and so are exports whose transposed convolutions were rewritten as
convolutions (deconv.py): their weights come back under their own names. The test compares the
result with onnxruntime on the committed file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import torch
from onnx import numpy_helper
from torch import nn

from . import deconv


def _initializers(model: onnx.ModelProto) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for init in model.graph.initializer:
        arr = numpy_helper.to_array(init)
        name = init.name.removesuffix("__fp16")
        out[name] = arr.astype(np.float32)
    return out


def build_from_onnx(arch: str, path: Path) -> nn.Module:
    """`arch` built with the channel size `path` was exported with and its weights loaded: a
    network whose channel size can be set (GR-ConvNet's `--channel-size`) takes it from the
    file's first convolution, whose output count it is; the others are built as published."""
    from . import models

    path = Path(path)
    model = onnx.load(str(path))
    channels = None
    if models.ARCHS[arch].channels is not None:
        inits = _initializers(model)
        first = next((n for n in model.graph.node if n.op_type == "Conv"), None)
        if first is None or first.input[1] not in inits:
            raise ValueError(f"{path}: no convolution whose weights the file holds")
        channels = int(inits[first.input[1]].shape[0])
    # A network run below the contract's 224 (models.Downscaled) begins with its average pool.
    source = model.graph.input[0].name
    pool = next((n for n in model.graph.node if n.op_type == "AveragePool" and n.input[0] == source), None)
    input_size = None
    if pool is not None:
        kernel = next((list(a.ints) for a in pool.attribute if a.name == "kernel_shape"), [1])
        input_size = 224 // int(kernel[0])
    return _load_weights(models.build(arch, channels=channels, input_size=input_size), model, path)


def load_onnx_weights(net: nn.Module, path: Path) -> nn.Module:
    """Loads `path`'s weights into `net` (built by `models.build` with the file's architecture
    and channels) and puts it in eval mode. Raises ValueError naming the file and the tensor
    when the file does not fit the network."""
    path = Path(path)
    return _load_weights(net, onnx.load(str(path)), path)


def _load_weights(net: nn.Module, model: onnx.ModelProto, path: Path) -> nn.Module:
    """`load_onnx_weights` on a file already read (`path` names it in errors)."""
    inits = _initializers(model)
    inits.update(deconv.original_weights(model, inits))
    state = net.state_dict()
    new: dict[str, torch.Tensor] = {}

    def put(key: str, value: np.ndarray) -> None:
        want = tuple(state[key].shape)
        if tuple(value.shape) != want:
            raise ValueError(f"{path}: {key}: shape {tuple(value.shape)} in the file, {want} in the network")
        new[key] = torch.from_numpy(np.ascontiguousarray(value))

    for key in state:
        if key in inits:
            put(key, inits[key])
    convs = [
        (name, m)
        for name, m in net.named_modules()
        if isinstance(m, nn.Conv2d) and f"{name}.weight" not in inits
    ]
    folded = [
        n for n in model.graph.node if n.op_type == "Conv" and n.input[1] not in state and deconv.replaced(n) is None
    ]
    if len(folded) != len(convs):
        raise ValueError(
            f"{path}: {len(folded)} folded convolutions in the file, {len(convs)} in the network"
        )
    modules = dict(net.named_modules())
    for node, (name, conv) in zip(folded, convs):
        put(f"{name}.weight", inits[node.input[1]])
        if len(node.input) > 2 and node.input[2]:
            put(f"{name}.bias", inits[node.input[2]])
        parent, _, leaf = name.rpartition(".")
        bn_name = f"{parent}.{leaf.replace('conv', 'bn')}" if parent else leaf.replace("conv", "bn")
        bn = modules.get(bn_name)
        if not isinstance(bn, nn.BatchNorm2d):
            raise ValueError(f"{path}: {name}: no batch norm {bn_name} to fold it with")
        c = bn.num_features
        new[f"{bn_name}.weight"] = torch.ones(c)
        new[f"{bn_name}.bias"] = torch.zeros(c)
        new[f"{bn_name}.running_mean"] = torch.zeros(c)
        new[f"{bn_name}.running_var"] = torch.full((c,), 1.0 - bn.eps)
    missing = [k for k in state if k not in new and not k.endswith("num_batches_tracked")]
    if missing:
        raise ValueError(f"{path}: no weights for {', '.join(missing[:4])}")
    net.load_state_dict(new, strict=False)
    return net.eval()
