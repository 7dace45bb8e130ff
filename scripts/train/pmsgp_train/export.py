"""Exports a training checkpoint to the ONNX model the harness's `grconvnet-onnx` runs.

    python -m pmsgp_train.export --checkpoint FILE --out FILE.onnx [--fp16]

The model (src/detect/grconvnet.rs): opset 17, one float32 input `input` of B x 4 x 224 x 224,
four float32 outputs `pos`, `cos`, `sin`, `width` of B x 1 x 224 x 224, in eval mode (dropout
off, batch norms at their running statistics and folded where the exporter can). The batch
dimension B is dynamic (named `batch`): the harness runs MGA's rotated views as one batch.

Transposed convolutions are rewritten as ordinary convolutions (deconv.py: the same sums, which
ONNX Runtime's CPU kernels run a quarter faster for GR-ConvNet and GG-CNN); the comparison
below checks the rewritten graph.

`--fp16` stores the weights as float16 and casts each back to float32 inside the graph (a
Cast node per weight), so the file is half the size (SE-ResUNet about 33 MB instead of 65)
while the input, outputs and arithmetic stay float32, which is what the harness feeds and reads.
It is a small explicit pass over the graph, not onnxconverter-common, to need no extra package.

Every export is checked: `onnx.checker.check_model`, the input/output signature above, and
onnxruntime against torch on a seeded batch of two inputs in the inputs' ranges (max abs difference under
1e-4, or 1e-2 with --fp16). A model that fails the comparison is still written, for
inspection, but the command exits non-zero; a structural failure raises before writing.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import onnx
import torch
from onnx import TensorProto, helper, numpy_helper

from . import SIZE, deconv
from .predict import INPUT_NAME, OUTPUT_NAMES, load_checkpoint

OPSET = 17
# The name of the dynamic batch dimension.
BATCH = "batch"
TOLERANCE = {False: 1e-4, True: 1e-2}
FP16_MAX = 65504.0


def weights_to_fp16(model: onnx.ModelProto) -> int:
    """Rewrites every float32 initializer as float16 plus a Cast back to float32 under the
    original name, so no consumer changes. Tensors out of float16's range stay float32.
    Returns the number of tensors converted."""
    graph = model.graph
    casts = []
    for init in graph.initializer:
        if init.data_type != TensorProto.FLOAT:
            continue
        arr = numpy_helper.to_array(init)
        if arr.size and float(np.abs(arr).max()) > FP16_MAX:
            continue
        name = init.name
        half = name + "__fp16"
        init.CopyFrom(numpy_helper.from_array(arr.astype(np.float16), half))
        casts.append(helper.make_node("Cast", [half], [name], name=f"cast_{half}", to=TensorProto.FLOAT))
    # Casts first, so the node list stays topologically sorted as ONNX requires.
    nodes = casts + list(graph.node)
    del graph.node[:]
    graph.node.extend(nodes)
    return len(casts)


def pin_output_shapes(model: onnx.ModelProto) -> None:
    """Writes the outputs' static dimensions (1 x 224 x 224 after the batch) into the graph.
    The exporter leaves them symbolic where the network crops its output by slicing (GG-CNN's
    228-pixel transposed convolutions cropped to 224), and the harness checks them on load."""
    for o in model.graph.output:
        dims = o.type.tensor_type.shape.dim
        for d, v in zip(dims[1:], (1, SIZE, SIZE)):
            d.Clear()
            d.dim_value = v


def check_signature(model: onnx.ModelProto) -> None:
    """What the harness's `GrConvNetOnnx::load` and `detect` need, in float32."""

    def dims(v: onnx.ValueInfoProto) -> list[int | str]:
        return [d.dim_param or d.dim_value for d in v.type.tensor_type.shape.dim]

    ins = [i for i in model.graph.input if i.name not in {x.name for x in model.graph.initializer}]
    if len(ins) != 1 or ins[0].name != INPUT_NAME or dims(ins[0]) != [BATCH, 4, SIZE, SIZE]:
        raise ValueError(f"input is not one `{INPUT_NAME}` of {BATCH}x4x{SIZE}x{SIZE}: {[(i.name, dims(i)) for i in ins]}")
    if ins[0].type.tensor_type.elem_type != TensorProto.FLOAT:
        raise ValueError("input is not float32")
    outs = list(model.graph.output)
    if [o.name for o in outs] != list(OUTPUT_NAMES):
        raise ValueError(f"outputs are {[o.name for o in outs]}, not {list(OUTPUT_NAMES)}")
    for o in outs:
        if o.type.tensor_type.elem_type != TensorProto.FLOAT or dims(o) != [BATCH, 1, SIZE, SIZE]:
            raise ValueError(f"output {o.name} is not float32 {BATCH}x1x{SIZE}x{SIZE}: {dims(o)}")


def check_input(seed: int = 0, batch: int = 2) -> np.ndarray:
    """A seeded batch in the normalised ranges the harness produces (depth within a few cm of
    its mean, colour within +-0.5), so the comparison exercises realistic activations; two
    images, so a batch dimension fixed at export time would fail it."""
    rng = np.random.default_rng(seed)
    x = np.empty((batch, 4, SIZE, SIZE), np.float32)
    x[:, 0] = rng.uniform(-0.05, 0.05, (batch, SIZE, SIZE))
    x[:, 1:] = rng.uniform(-0.5, 0.5, (batch, 3, SIZE, SIZE))
    return x


@dataclass
class ExportReport:
    checkpoint: str
    out: str
    arch: str
    epoch: int
    fp16: bool
    fp16_tensors: int
    deconvs_rewritten: int
    bytes: int
    max_abs_diff: dict[str, float]
    tolerance: float
    ok: bool


def export(checkpoint: Path, out: Path, fp16: bool = False) -> ExportReport:
    """Exports and checks; see the module docstring."""
    model, ckpt = load_checkpoint(checkpoint, "cpu")
    x = check_input()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    with warnings.catch_warnings():
        # The TorchScript exporter warns that it is deprecated in favour of dynamo, which needs
        # onnxscript; for these plain convolutional graphs the TorchScript path is enough.
        warnings.simplefilter("ignore")
        torch.onnx.export(
            model,
            (torch.from_numpy(x),),
            str(tmp),
            opset_version=OPSET,
            input_names=[INPUT_NAME],
            output_names=list(OUTPUT_NAMES),
            dynamic_axes={n: {0: BATCH} for n in (INPUT_NAME, *OUTPUT_NAMES)},
            do_constant_folding=True,
            dynamo=False,
        )
    proto = onnx.load(str(tmp))
    pin_output_shapes(proto)
    rewritten = deconv.rewrite(proto)
    converted = weights_to_fp16(proto) if fp16 else 0
    proto.producer_name = "pmsgp_train"
    onnx.save(proto, str(tmp))
    onnx.checker.check_model(str(tmp), full_check=True)
    check_signature(proto)

    import onnxruntime as ort

    session = ort.InferenceSession(str(tmp), providers=["CPUExecutionProvider"])
    got = session.run(list(OUTPUT_NAMES), {INPUT_NAME: x})
    with torch.no_grad():
        want = [t.numpy() for t in model(torch.from_numpy(x))]
    diff = {n: float(np.abs(g.astype(np.float64) - w).max()) for n, g, w in zip(OUTPUT_NAMES, got, want)}
    ok = all(d < TOLERANCE[fp16] for d in diff.values()) and all(g.dtype == np.float32 for g in got)
    os.replace(tmp, out)
    return ExportReport(
        checkpoint=str(checkpoint),
        out=str(out),
        arch=ckpt["arch"],
        epoch=int(ckpt["epoch"]),
        fp16=fp16,
        fp16_tensors=converted,
        deconvs_rewritten=rewritten,
        bytes=out.stat().st_size,
        max_abs_diff=diff,
        tolerance=TOLERANCE[fp16],
        ok=ok,
    )


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pmsgp_train.export", description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--fp16", action="store_true", help="float16 weights, float32 input and outputs")
    a = p.parse_args(argv)
    report = export(a.checkpoint, a.out, a.fp16)
    print(json.dumps(asdict(report), indent=2))
    if not report.ok:
        print(f"export: onnxruntime differs from torch by more than {report.tolerance}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
