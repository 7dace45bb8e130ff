#!/usr/bin/env python3
"""Writes the ONNX models that pmsgp's tests and benchmarks run through ONNX Runtime.

No SAM or GR-ConvNet weights can be downloaded on the machines this project is built on, so the
learned back-ends are exercised on models that have the real models' signatures:

  sam-tiny-encoder.onnx   image [1,3,1024,1024] (SAM-normalised, longest side 1024, zero padded)
                          -> image_embeddings [1,256,64,64]: the mean colour of each 16x16 cell.
  sam-tiny-decoder.onnx   SAM's own decoder export signature (image_embeddings, point_coords,
                          point_labels, mask_input, has_mask_input, orig_im_size -> masks,
                          iou_predictions, low_res_masks): a cell is inside the mask when its
                          colour is within a threshold of the colour under a positive point.
  grconvnet-tiny.onnx     GR-ConvNet's format (input [batch,4,224,224], depth then RGB -> pos, cos,
                          sin, width): quality is high where the normalised depth is more than
                          5 mm above the crop's mean; the angle is 30 degrees and the width
                          0.3 (45 px) everywhere, so a test can check every output's decoding.
  grconvnet-wrong-input.onnx  the same with a 3-channel input, for the shape check.
  grconvnet-random.onnx   GR-ConvNet's full architecture (GenerativeResnet, 32 channels, 1.9 M
                          parameters, batch norms folded) with seeded random weights: not a
                          grasp model, only the inference cost of one (the benchmark's).
The GR-ConvNet-format models have a dynamic batch dimension, as pmsgp_train exports them.

The script needs only Python's standard library: it writes the protobuf wire format itself, so
setup needs no `onnx` package. The output is deterministic (byte for byte).

Usage: make_onnx_models.py OUT_DIR
"""

import math
import os
import random
import struct
import sys

# ---- protobuf wire format ----------------------------------------------------------------------


def varint(n):
    if n < 0:
        n += 1 << 64
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def key(field, wire):
    return varint((field << 3) | wire)


def f_int(field, n):
    return key(field, 0) + varint(n)


def f_bytes(field, data):
    if isinstance(data, str):
        data = data.encode()
    return key(field, 2) + varint(len(data)) + data


def f_float(field, x):
    return key(field, 5) + struct.pack("<f", x)


# ---- ONNX messages (field numbers from onnx.proto) -------------------------------------------

FLOAT, INT64 = 1, 7


def tensor(name, dims, values, dtype=FLOAT):
    fmt = "<%d%s" % (len(values), "f" if dtype == FLOAT else "q")
    msg = b"".join(f_int(1, d) for d in dims)
    msg += f_int(2, dtype) + f_bytes(8, name) + f_bytes(9, struct.pack(fmt, *values))
    return msg


def value_info(name, dims, dtype=FLOAT):
    shape = b""
    for d in dims:
        dim = f_bytes(2, d) if isinstance(d, str) else f_int(1, d)
        shape += f_bytes(1, dim)
    tensor_type = f_int(1, dtype) + f_bytes(2, shape)
    return f_bytes(1, name) + f_bytes(2, f_bytes(1, tensor_type))


def attr(name, value):
    msg = f_bytes(1, name)
    if isinstance(value, float):
        return msg + f_float(2, value) + f_int(20, 1)
    if isinstance(value, int):
        return msg + f_int(3, value) + f_int(20, 2)
    if isinstance(value, str):
        return msg + f_bytes(4, value) + f_int(20, 3)
    if isinstance(value, list):
        return msg + b"".join(f_int(8, v) for v in value) + f_int(20, 7)
    raise TypeError(value)


class Graph:
    def __init__(self, name):
        self.name = name
        self.nodes, self.inits, self.inputs, self.outputs = [], [], [], []
        self.count = 0

    def fresh(self, hint):
        self.count += 1
        return "%s_%d" % (hint, self.count)

    def const(self, values, dims=None, dtype=FLOAT):
        name = self.fresh("c")
        self.inits.append(tensor(name, dims if dims is not None else [len(values)], values, dtype))
        return name

    def op(self, op_type, inputs, out=None, **attrs):
        out = out or self.fresh(op_type.lower())
        msg = b"".join(f_bytes(1, i) for i in inputs) + f_bytes(2, out)
        msg += f_bytes(3, self.fresh("n_" + op_type)) + f_bytes(4, op_type)
        msg += b"".join(f_bytes(5, attr(k, v)) for k, v in sorted(attrs.items()))
        self.nodes.append(msg)
        return out

    def model(self, opset=17):
        graph = b"".join(f_bytes(1, n) for n in self.nodes) + f_bytes(2, self.name)
        graph += b"".join(f_bytes(5, t) for t in self.inits)
        graph += b"".join(f_bytes(11, v) for v in self.inputs)
        graph += b"".join(f_bytes(12, v) for v in self.outputs)
        opset_id = f_bytes(1, "") + f_int(2, opset)
        return f_int(1, 8) + f_bytes(2, "pmsgp make_onnx_models.py") + f_bytes(7, graph) + f_bytes(8, opset_id)


# ---- the models --------------------------------------------------------------------------------


def sam_encoder():
    g = Graph("sam_tiny_encoder")
    g.inputs.append(value_info("image", [1, 3, 1024, 1024]))
    pooled = g.op("AveragePool", ["image"], kernel_shape=[16, 16], strides=[16, 16])
    weights = [1.0 if (o < 3 and i == o) else 0.0 for o in range(256) for i in range(3)]
    g.op("Conv", [pooled, g.const(weights, [256, 3, 1, 1])], out="image_embeddings")
    g.outputs.append(value_info("image_embeddings", [1, 256, 64, 64]))
    return g.model()


def sam_decoder(threshold=0.5):
    g = Graph("sam_tiny_decoder")
    g.inputs += [
        value_info("image_embeddings", [1, 256, 64, 64]),
        value_info("point_coords", [1, "num_points", 2]),
        value_info("point_labels", [1, "num_points"]),
        value_info("mask_input", [1, 1, 256, 256]),
        value_info("has_mask_input", [1]),
        value_info("orig_im_size", [2]),
    ]
    i64 = lambda v: g.const(v, dtype=INT64)  # noqa: E731
    emb = g.op("Reshape", ["image_embeddings", i64([256, 4096])])
    emb3 = g.op("Unsqueeze", [emb, i64([2])])
    # Coordinates are in SAM's resized (longest side 1024) frame: 16 px per embedding cell.
    cell = g.op("Floor", [g.op("Div", ["point_coords", g.const([16.0], [])])])
    cell = g.op("Clip", [cell, g.const([0.0], []), g.const([63.0], [])])
    cx = g.op("Gather", [cell, g.const([0], [], INT64)], axis=2)
    cy = g.op("Gather", [cell, g.const([1], [], INT64)], axis=2)
    flat = g.op("Add", [g.op("Mul", [cy, g.const([64.0], [])]), cx])
    idx = g.op("Reshape", [g.op("Cast", [flat], to=INT64), i64([-1])])
    picked = g.op("Unsqueeze", [g.op("Gather", [emb, idx], axis=1), i64([1])])
    diff = g.op("Sub", [emb3, picked])
    dist = g.op("ReduceSum", [g.op("Mul", [diff, diff]), i64([0])], keepdims=0)
    # Only positive points (label 1) select; SAM's padding point has label -1.
    positive = g.op("Cast", [g.op("Equal", ["point_labels", g.const([1.0], [])])], to=FLOAT)
    away = g.op("Mul", [g.op("Sub", [g.const([1.0], []), positive]), g.const([1.0e6], [])])
    nearest = g.op("ReduceMin", [g.op("Add", [dist, away])], axes=[1], keepdims=0)
    logits = g.op("Sub", [g.const([threshold], []), nearest])
    # The unused prompt inputs take part with weight 0, so that no runtime prunes them.
    unused = g.op("Mul", [g.op("ReduceSum", ["mask_input"], keepdims=0), "has_mask_input"])
    logits = g.op("Add", [logits, g.op("Mul", [unused, g.const([0.0], [])])])
    grid = g.op("Reshape", [logits, i64([1, 1, 64, 64])])
    g.op("Resize", [grid, "", "", i64([1, 1, 256, 256])], out="low_res_masks", mode="nearest")
    # The valid (unpadded) part of the grid, scaled to the original image.
    longest = g.op("ReduceMax", ["orig_im_size"], keepdims=0)
    valid = g.op("Ceil", [g.op("Mul", ["orig_im_size", g.op("Div", [g.const([64.0], []), longest])])])
    cropped = g.op("Slice", [grid, i64([0, 0]), g.op("Cast", [valid], to=INT64), i64([2, 3])])
    sizes = g.op("Concat", [i64([1, 1]), g.op("Cast", ["orig_im_size"], to=INT64)], axis=0)
    g.op("Resize", [cropped, "", "", sizes], out="masks", mode="nearest")
    g.op("Identity", [g.const([1.0], [1, 1])], out="iou_predictions")
    g.outputs += [
        value_info("masks", [1, 1, "height", "width"]),
        value_info("iou_predictions", [1, 1]),
        value_info("low_res_masks", [1, 1, 256, 256]),
    ]
    return g.model()


def grconvnet_tiny(channels=4):
    g = Graph("grconvnet_tiny")
    g.inputs.append(value_info("input", ["batch", channels, 224, 224]))
    i64 = lambda v: g.const(v, dtype=INT64)  # noqa: E731
    depth = g.op("Slice", ["input", i64([0]), i64([1]), i64([1])])
    zero = g.op("Mul", [depth, g.const([0.0], [])])
    raised = g.op("Mul", [g.op("Add", [depth, g.const([0.005], [])]), g.const([-200.0], [])])
    g.op("Sigmoid", [raised], out="pos")
    g.op("Add", [zero, g.const([math.cos(math.radians(60))], [])], out="cos")
    g.op("Add", [zero, g.const([math.sin(math.radians(60))], [])], out="sin")
    g.op("Add", [zero, g.const([0.3], [])], out="width")
    g.outputs += [value_info(n, ["batch", 1, 224, 224]) for n in ("pos", "cos", "sin", "width")]
    return g.model()


def grconvnet_random(seed=0):
    """GR-ConvNet's GenerativeResnet (input 4, channel size 32) with He-scaled random weights."""
    rng = random.Random(seed)
    g = Graph("grconvnet_random")
    g.inputs.append(value_info("input", ["batch", 4, 224, 224]))

    def weights(shape, fan_in):
        std = math.sqrt(2.0 / fan_in)
        n = 1
        for d in shape:
            n *= d
        return g.const([rng.gauss(0.0, std) for _ in range(n)], shape)

    def conv(x, cin, cout, k, stride=1, pad=0, relu=True):
        w = weights([cout, cin, k, k], cin * k * k)
        b = g.const([0.0] * cout, [cout])
        y = g.op("Conv", [x, w, b], kernel_shape=[k, k], strides=[stride, stride], pads=[pad] * 4)
        return g.op("Relu", [y]) if relu else y

    def deconv(x, cin, cout, k, stride, pad, out_pad, relu=True):
        w = weights([cin, cout, k, k], cin * k * k // (stride * stride))
        b = g.const([0.0] * cout, [cout])
        y = g.op(
            "ConvTranspose",
            [x, w, b],
            kernel_shape=[k, k],
            strides=[stride, stride],
            pads=[pad] * 4,
            output_padding=[out_pad, out_pad],
        )
        return g.op("Relu", [y]) if relu else y

    x = conv("input", 4, 32, 9, pad=4)
    x = conv(x, 32, 64, 4, stride=2, pad=1)
    x = conv(x, 64, 128, 4, stride=2, pad=1)
    for _ in range(5):
        y = conv(x, 128, 128, 3, pad=1)
        y = conv(y, 128, 128, 3, pad=1, relu=False)
        x = g.op("Add", [x, y])
    x = deconv(x, 128, 64, 4, 2, 1, 1)
    x = deconv(x, 64, 32, 4, 2, 2, 1)
    x = deconv(x, 32, 32, 9, 1, 4, 0, relu=False)
    for name in ("pos", "cos", "sin", "width"):
        w = weights([1, 32, 2, 2], 32 * 4)
        g.op("Conv", [x, w, g.const([0.0], [1])], out=name, kernel_shape=[2, 2])
    g.outputs += [value_info(n, ["batch", 1, 224, 224]) for n in ("pos", "cos", "sin", "width")]
    return g.model()


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__.strip().splitlines()[-1])
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    models = {
        "sam-tiny-encoder.onnx": sam_encoder,
        "sam-tiny-decoder.onnx": sam_decoder,
        "grconvnet-tiny.onnx": grconvnet_tiny,
        "grconvnet-wrong-input.onnx": lambda: grconvnet_tiny(channels=3),
        "grconvnet-random.onnx": grconvnet_random,
    }
    for name, make in models.items():
        path = os.path.join(out, name)
        # Written aside and renamed, so an interrupted run leaves no half model behind.
        with open(path + ".part", "wb") as f:
            f.write(make())
        os.replace(path + ".part", path)


if __name__ == "__main__":
    main()
