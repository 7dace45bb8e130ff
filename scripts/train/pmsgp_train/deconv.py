"""Transposed convolutions rewritten as ordinary ones, so ONNX Runtime's CPU kernels run them fast.

    python -m pmsgp_train.deconv IN.onnx OUT.onnx

Why: ONNX Runtime's CPU `ConvTranspose` is a GEMM followed by a scalar col2im, outside the
blocked (NCHWc) convolution path that its `Conv` takes. Measured on this project's 2-core AMD EPYC
(AVX2, one intra-op thread; scripts/train/README.md has the table): GR-ConvNet-16's last 9 x 9
transposed convolution at 224 x 224 was about half of a forward, GG-CNN's 9 x 9 stride-3 one
nearly two thirds.

How (one 2-D `ConvTranspose` with stride s, kernel k, no groups or dilation, equal strides):
output pixel p + pads_begin = r + s m (phase r in [0, s)) takes the kernel taps r + s j, so
every phase is an ordinary convolution of the input with a sub-kernel of J = ceil(k / s) taps
(flipped, as a transposed convolution's kernel is applied mirrored). The s^2 phases become the
output channels of one `Conv` (weights C_out s^2 x C_in x J x J, zero where a phase has fewer
taps), `DepthToSpace` (CRD order) interleaves them back into pixels, and a `Slice` drops the
border the padding removes. Stride 1 is the case J = k without the interleave, and its padding
goes straight into the `Conv`. The arithmetic is the same sum of the same products in another
order, so the outputs agree to float32 rounding (export.py checks every export against torch).
Each new `Conv` keeps, in its doc_string, the transposed convolution it replaced (its weight
and bias names, stride and kernel), so `original_weights` gives those tensors back under their
names (from_onnx.py reads a rewritten export into the model code with it).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Sequence

import numpy as np
import onnx
from onnx import helper, numpy_helper

INT64_MAX = 2**63 - 1
# Outputs of a rewritten model within this of the original's (export.py's float32 tolerance).
TOLERANCE = 1e-4


def _attrs(node: onnx.NodeProto) -> dict:
    return {a.name: helper.get_attribute_value(a) for a in node.attribute}


def _plan(node: onnx.NodeProto, weights: dict[str, np.ndarray]) -> dict | None:
    """What the rewrite of `node` needs, or None where it does not apply (then the node stays)."""
    if node.op_type != "ConvTranspose" or len(node.input) < 2 or node.input[1] not in weights:
        return None
    if len(node.input) > 2 and node.input[2] and node.input[2] not in weights:
        return None  # a bias computed in the graph
    w = weights[node.input[1]]
    if w.ndim != 4 or w.dtype != np.float32 or w.shape[2] != w.shape[3]:
        return None
    a = _attrs(node)
    k = w.shape[2]
    strides = list(a.get("strides", [1, 1]))
    if a.get("group", 1) != 1 or any(d != 1 for d in a.get("dilations", [1, 1])):
        return None
    if "output_shape" in a or a.get("auto_pad", b"NOTSET") not in (b"NOTSET", "NOTSET"):
        return None
    if list(a.get("kernel_shape", [k, k])) != [k, k] or len(strides) != 2 or strides[0] != strides[1]:
        return None
    s = strides[0]
    pads = list(a.get("pads", [0, 0, 0, 0]))
    out_pad = list(a.get("output_padding", [0, 0]))
    if len(pads) != 4 or len(out_pad) != 2 or out_pad[0] != out_pad[1]:
        return None
    if pads[0] != pads[1] or pads[2] != pads[3]:
        return None  # one begin and one end pad for both axes keeps the slice one node
    begin, end, op = pads[0], pads[2], out_pad[0]
    j = math.ceil(k / s)
    if s == 1:
        # The padding goes into the Conv itself, which needs it non-negative.
        if op != 0 or begin > k - 1 or end > k - 1:
            return None
        return {"s": 1, "k": k, "j": k, "conv_pads": [k - 1 - begin] * 2 + [k - 1 - end] * 2}
    # Interleaved length s (L_in + J - 1 + extra); the slice keeps [begin, total - cut).
    extra = max(0, math.ceil((op + k - end - s * j) / s))
    cut = s * j + s * extra - op - k + end
    return {"s": s, "k": k, "j": j, "conv_pads": [j - 1] * 2 + [j - 1 + extra] * 2, "begin": begin, "cut": cut}


def phase_weights(w: np.ndarray, s: int) -> np.ndarray:
    """A transposed convolution's weights (C_in x C_out x k x k) as the phase convolution's
    (C_out s^2 x C_in x J x J): V[o s^2 + rh s + rw, i, th, tw] = W[i, o, rh + s (J-1-th),
    rw + s (J-1-tw)], zero past the kernel."""
    c_in, c_out, k, _ = w.shape
    j = math.ceil(k / s)
    v = np.zeros((c_out, s, s, c_in, j, j), np.float32)
    for rh in range(s):
        for rw in range(s):
            for th in range(j):
                for tw in range(j):
                    kh, kw = rh + s * (j - 1 - th), rw + s * (j - 1 - tw)
                    if kh < k and kw < k:
                        v[:, rh, rw, :, th, tw] = w[:, :, kh, kw].T
    return v.reshape(c_out * s * s, c_in, j, j)


def transposed_weights(v: np.ndarray, s: int, k: int) -> np.ndarray:
    """`phase_weights` undone: the C_in x C_out x k x k weights of the transposed convolution."""
    j = v.shape[2]
    c_out, c_in = v.shape[0] // (s * s), v.shape[1]
    v = v.reshape(c_out, s, s, c_in, j, j)
    w = np.zeros((c_in, c_out, k, k), np.float32)
    for kh in range(k):
        for kw in range(k):
            w[:, :, kh, kw] = v[:, kh % s, kw % s, :, j - 1 - kh // s, j - 1 - kw // s].T
    return w


def replaced(node: onnx.NodeProto) -> dict | None:
    """What a `Conv` made by `rewrite` replaced (weight and bias names, stride, kernel), else None."""
    if node.op_type != "Conv" or not node.doc_string.startswith("{"):
        return None
    try:
        meta = json.loads(node.doc_string)
    except json.JSONDecodeError:
        return None
    return meta if meta.get("replaces") == "ConvTranspose" else None


def original_weights(model: onnx.ModelProto, weights: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The weights and biases of every transposed convolution `rewrite` replaced in `model`,
    under their original names, from `weights` (the model's initializers by name)."""
    out: dict[str, np.ndarray] = {}
    for node in model.graph.node:
        meta = replaced(node)
        if meta is None:
            continue
        s = meta["stride"]
        out[meta["weight"]] = transposed_weights(weights[node.input[1]], s, meta["kernel"])
        if meta.get("bias") and len(node.input) > 2:
            out[meta["bias"]] = weights[node.input[2]][:: s * s].copy()
    return out


def rewrite(model: onnx.ModelProto) -> int:
    """Rewrites every transposed convolution the module docstring covers, in place; returns how
    many. Weights are new initializers, so a tensor shared with another node is left as it was."""
    graph = model.graph
    # Only the tensors a transposed convolution reads are decoded (SE-ResUNet holds 16 M others).
    read = {x for n in graph.node if n.op_type == "ConvTranspose" for x in n.input[1:]}
    weights = {i.name: numpy_helper.to_array(i) for i in graph.initializer if i.name in read}
    uses: dict[str, int] = {}
    for n in graph.node:
        for name in n.input:
            uses[name] = uses.get(name, 0) + 1
    nodes, added, count = [], [], 0
    for n in graph.node:
        plan = _plan(n, weights)
        if plan is None:
            nodes.append(n)
            continue
        count += 1
        s, tag = plan["s"], (n.name or n.output[0]) + "__as_conv"
        w = weights[n.input[1]]
        v = phase_weights(w, s)
        inputs = [n.input[0], tag + "_w"]
        added.append(numpy_helper.from_array(v, tag + "_w"))
        if len(n.input) > 2 and n.input[2]:
            added.append(numpy_helper.from_array(np.repeat(weights[n.input[2]].astype(np.float32), s * s), tag + "_b"))
            inputs.append(tag + "_b")
        j = plan["j"]
        conv_out = n.output[0] if s == 1 else tag + "_phases"
        meta = {"replaces": "ConvTranspose", "weight": n.input[1], "bias": n.input[2] if len(n.input) > 2 else "", "stride": s, "kernel": plan["k"]}
        nodes.append(helper.make_node(
            "Conv", inputs, [conv_out], name=tag, doc_string=json.dumps(meta),
            kernel_shape=[j, j], pads=plan["conv_pads"], strides=[1, 1],
        ))  # fmt: skip
        if s > 1:
            nodes.append(helper.make_node("DepthToSpace", [conv_out], [tag + "_pixels"], name=tag + "_d2s", blocksize=s, mode="CRD"))
            end = -plan["cut"] if plan["cut"] > 0 else INT64_MAX
            consts = {"starts": [plan["begin"]] * 2, "ends": [end] * 2, "axes": [2, 3]}
            for key, val in consts.items():
                added.append(numpy_helper.from_array(np.array(val, np.int64), f"{tag}_{key}"))
            nodes.append(helper.make_node(
                "Slice", [tag + "_pixels", tag + "_starts", tag + "_ends", tag + "_axes"], [n.output[0]], name=tag + "_crop",
            ))  # fmt: skip
        for old in n.input[1:]:
            uses[old] = uses.get(old, 0) - 1
    del graph.node[:]
    graph.node.extend(nodes)
    graph.initializer.extend(added)
    # Weights no node reads any more (an initializer that is also a graph input stays: an old
    # IR version lists them there, and the input would be left without its value).
    fresh = {a.name for a in added} | {i.name for i in graph.input}
    kept = [i for i in graph.initializer if uses.get(i.name, 1) > 0 or i.name in fresh]
    del graph.initializer[:]
    graph.initializer.extend(kept)
    return count


def max_difference(a: onnx.ModelProto, b: onnx.ModelProto) -> float:
    """The largest absolute difference between the outputs of `a` and `b` in onnxruntime on
    export.py's seeded check input."""
    import onnxruntime as ort

    from .export import check_input

    x = check_input()

    def run(m: onnx.ModelProto) -> list[np.ndarray]:
        s = ort.InferenceSession(m.SerializeToString(), providers=["CPUExecutionProvider"])
        return s.run(None, {s.get_inputs()[0].name: x})

    return max(float(np.abs(p.astype(np.float64) - q).max()) for p, q in zip(run(a), run(b)))


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pmsgp_train.deconv", description=__doc__.split("\n\n")[0])
    p.add_argument("model", type=Path, help="an ONNX model in the harness's format")
    p.add_argument("out", type=Path)
    a = p.parse_args(argv)
    try:
        model = onnx.load(str(a.model))
    except Exception as e:  # onnx raises DecodeError, OSError, ...: one line either way
        print(f"error: {a.model}: not an ONNX model ({e})", file=sys.stderr)
        return 2
    original = onnx.ModelProto()
    original.CopyFrom(model)
    n = rewrite(model)
    onnx.checker.check_model(model, full_check=True)
    diff = max_difference(original, model)
    tmp = a.out.with_name(a.out.name + ".tmp")
    onnx.save(model, str(tmp))
    tmp.replace(a.out)
    print(f"{a.out}: {n} transposed convolutions rewritten; outputs differ by at most {diff:.2e}")
    return 0 if diff < TOLERANCE else 1


if __name__ == "__main__":
    sys.exit(main())
