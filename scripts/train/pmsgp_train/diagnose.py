"""What a trained network's angle and width maps learned, beside its Acc (issue 28).

    python -m pmsgp_train.diagnose --model FILE(.pt|.onnx) --dataset DIR [--split test] [--json OUT]

Acc says whether the top grasp matches a label; this says why not. On every image of the split
with ground truth, against the targets training draws (`data.draw_targets`):

- the mean angle error on the positive pixels (modulo 180 degrees; a constant guess scores 45),
- the median ratio of predicted to labelled width on those pixels,
- the deciles of the top grasp's angle (the public metric's peak, GR-ConvNet's angle in degrees):
  a network that learned a constant angle has them all near one value;
- Acc, and Acc with the angle taken from the labels: the share of images whose top grasp,
  turned to some positive's angle, overlaps that positive by the metric's IoU. The gap between
  the two is what the angle alone costs.

A pixel's angle error is a blunt measure: on a round object every angle is a good grasp and the
label is whichever candidate was drawn last, so even a perfect network scores about 45 degrees
there. It is meant for comparing trainings on the same images.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .data import DatasetError, GraspDataset, read_manifest, rows_of_split
from .metric import IOU_THRESHOLD, Detection, detect_top, is_correct, post_process, raster_iou
from .predict import Predictor, load_predictor


@dataclass
class Diagnosis:
    images: int  # images with ground truth, the ones scored
    angle_error_deg: float  # mean over images of the mean error on their positive pixels
    width_ratio: float  # median over images of the median predicted / labelled width there
    top_angle_deciles_deg: list[float]  # of the top grasps (images with a peak over 0.2)
    peaks: int  # images with such a peak
    acc: float  # the metric's Acc (images with ground truth)
    acc_label_angle: float  # Acc with the top grasp turned to each positive's angle in turn


def angle_error_deg(pred_cos: np.ndarray, pred_sin: np.ndarray, target: np.ndarray, where: np.ndarray) -> float:
    """Mean |predicted - target angle| modulo pi, in degrees, over the pixels `where`."""
    a_t = np.arctan2(target[2], target[1]) / 2.0
    a_p = np.arctan2(pred_sin, pred_cos) / 2.0
    d = np.abs((a_p - a_t + np.pi / 2.0) % np.pi - np.pi / 2.0)
    return float(np.degrees(d[where]).mean())


def diagnose(predict: Predictor, data: GraspDataset) -> Diagnosis:
    errors, ratios, tops, correct, placed = [], [], [], 0, 0
    for i in range(len(data)):
        s = data.sample(i)
        if not s.grasps:
            continue
        pos, cos, sin, width = (m[0] for m in predict(s.x[None]))
        inside = (s.y[0] > 0.5) & (s.y[4] > 0)
        if not inside.any():
            continue
        errors.append(angle_error_deg(cos, sin, s.y, inside))
        ratios.append(float(np.median(width[inside] / np.maximum(s.y[3][inside], 1e-6))))
        top = detect_top(*post_process(pos, cos, sin, width))
        if top is not None:
            tops.append(math.degrees(top.angle))
            correct += is_correct(top, s.grasps)
            placed += any(
                raster_iou(Detection(top.row, top.col, g.gr_angle, top.length, top.jaw).corners(), g.corners()) > IOU_THRESHOLD
                for g in s.grasps
            )
    deciles = [round(float(v), 1) for v in np.quantile(tops, np.linspace(0.1, 0.9, 9))] if tops else []
    return Diagnosis(
        images=len(errors),
        angle_error_deg=float(np.mean(errors)) if errors else float("nan"),
        width_ratio=float(np.median(ratios)) if ratios else float("nan"),
        top_angle_deciles_deg=deciles,
        peaks=len(tops),
        acc=correct / len(errors) if errors else float("nan"),
        acc_label_angle=placed / len(errors) if errors else float("nan"),
    )


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pmsgp_train.diagnose", description=__doc__.split("\n\n")[0])
    p.add_argument("--model", required=True, type=Path)
    p.add_argument("--dataset", required=True, type=Path)
    p.add_argument("--split", default="test")
    p.add_argument("--json", type=Path)
    a = p.parse_args(argv)
    try:
        data = GraspDataset(a.dataset, rows_of_split(read_manifest(a.dataset), a.split))
    except DatasetError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    predict, _ = load_predictor(a.model)
    d = diagnose(predict, data)
    print(
        f"{a.model}: {d.images} images; angle error on the positives {d.angle_error_deg:.1f} deg (a constant guess: 45), "
        f"width {d.width_ratio:.2f} x the labels', top grasps' angle deciles {d.top_angle_deciles_deg} deg ({d.peaks} peaks); "
        f"Acc {100 * d.acc:.1f} %, {100 * d.acc_label_angle:.1f} % with the labels' angle"
    )
    if a.json:
        a.json.write_text(json.dumps(asdict(d), indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
