"""int8 static quantisation of a grasp network's ONNX file (issue 29), with ONNX Runtime's QDQ
tooling, calibrated on a dataset's images as the harness feeds them.

    python -m pmsgp_train.quantise --model assets/models/grconvnet.onnx --dataset out/dataset \\
        --out out/quant/grconvnet.int8.onnx [--split train] [--images 64] [--seed 0] [--json FILE]

The result is an ordinary ONNX model with QuantizeLinear/DequantizeLinear pairs around its
convolutions (the QDQ format: int8 weights per output channel, uint8 activations with ranges
from MinMax calibration), the same input and outputs, which `grconvnet-onnx` runs like any other
(`--detector-model`). Whether it may be used is measured, not assumed: `pmsgp accuracy` on the
test and objects splits, and the reproduction's GSR, each against the fp32 file's intervals
(scripts/train/README.md, "int8"). The report printed (and written with --json) is the
agreement of the two files on the calibration images and on held-out ones: the largest and mean
absolute difference of the quality map, and how often the top-quality pixel is the same.

Calibration images are a seeded subset of the split (no augmentation), so the same call makes
the same file. The input goes through the harness's own normalisation (data.input_tensor).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from .data import GraspDataset, read_manifest, rows_of_split


@dataclass
class Agreement:
    images: int
    quality_max_abs: float
    quality_mean_abs: float
    same_peak: float | None  # share of images whose top-quality pixel is the same in both files


@dataclass
class Report:
    model: str
    out: str
    calibration_images: int
    fp32_bytes: int
    int8_bytes: int
    calibration: Agreement
    held_out: Agreement


def inputs(dataset: Path, split: str, k: int, seed: int, skip: int = 0) -> list[np.ndarray]:
    """k network inputs (1 x 4 x 224 x 224) of a seeded subset of the split, after the first
    `skip` of that subset (held-out images follow the calibration images)."""
    rows = rows_of_split(read_manifest(dataset), split)
    if not rows:
        raise ValueError(f"{dataset}: no image in the {split} split")
    order = np.random.default_rng([seed, 0x51]).permutation(len(rows))[skip : skip + k]
    data = GraspDataset(dataset, [rows[i] for i in sorted(order)])
    return [data.sample(i).x[None].astype(np.float32) for i in range(len(data))]


class _Reader:
    """onnxruntime.quantization's CalibrationDataReader over prepared inputs."""

    def __init__(self, name: str, xs: Sequence[np.ndarray]) -> None:
        self.name = name
        self.it: Iterator[np.ndarray] = iter(xs)

    def get_next(self) -> dict[str, np.ndarray] | None:
        x = next(self.it, None)
        return None if x is None else {self.name: x}


def agreement(fp32: Path, int8: Path, xs: Sequence[np.ndarray]) -> Agreement:
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    a = ort.InferenceSession(str(fp32), opts, providers=["CPUExecutionProvider"])
    b = ort.InferenceSession(str(int8), opts, providers=["CPUExecutionProvider"])
    name = a.get_inputs()[0].name
    worst, total, same, cells = 0.0, 0.0, 0, 0
    for x in xs:
        qa = a.run(None, {name: x})[0].reshape(-1)
        qb = b.run(None, {name: x})[0].reshape(-1)
        d = np.abs(qa - qb)
        worst = max(worst, float(d.max()))
        total += float(d.sum())
        cells += d.size
        same += int(np.argmax(qa) == np.argmax(qb))
    n = len(xs)
    return Agreement(
        images=n,
        quality_max_abs=round(worst, 6),
        quality_mean_abs=round(total / max(cells, 1), 6),
        same_peak=round(same / n, 4) if n else None,
    )


def quantise(model: Path, dataset: Path, out: Path, split: str = "train", images: int = 64, seed: int = 0) -> Report:
    import onnx
    from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    name = onnx.load(str(model), load_external_data=False).graph.input[0].name
    calib = inputs(dataset, split, images, seed)
    held = inputs(dataset, split, max(images // 4, 1), seed, skip=images)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        # ONNX Runtime's recommended pre-processing: shape inference and graph optimisation, so
        # that convolutions and their activations are quantised as fused units.
        pre = Path(tmp) / "pre.onnx"
        quant_pre_process(str(model), str(pre), skip_symbolic_shape=True)
        part = out.with_name(out.name + ".part")
        quantize_static(
            str(pre),
            str(part),
            _Reader(name, calib),
            quant_format=QuantFormat.QDQ,
            activation_type=QuantType.QUInt8,
            weight_type=QuantType.QInt8,
            per_channel=True,
            calibrate_method=CalibrationMethod.MinMax,
        )
        part.replace(out)
    return Report(
        model=str(model),
        out=str(out),
        calibration_images=len(calib),
        fp32_bytes=model.stat().st_size,
        int8_bytes=out.stat().st_size,
        calibration=agreement(model, out, calib),
        held_out=agreement(model, out, held),
    )


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pmsgp_train.quantise", description=__doc__.split("\n\n")[0])
    p.add_argument("--model", required=True, type=Path)
    p.add_argument("--dataset", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--split", default="train")
    p.add_argument("--images", type=int, default=64, help="calibration images (a quarter as many more are held out)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path)
    a = p.parse_args(argv)
    if not a.model.is_file():
        print(f"error: {a.model}: no such model file", file=sys.stderr)
        return 2
    try:
        r = quantise(a.model, a.dataset, a.out, a.split, a.images, a.seed)
    except (ValueError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    text = json.dumps(asdict(r), indent=2)
    if a.json:
        a.json.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
