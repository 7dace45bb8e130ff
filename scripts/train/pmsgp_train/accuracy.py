"""The paper's Acc of a trained network on one split of the dataset (see `metric`).

    python -m pmsgp_train.accuracy --model FILE(.pt|.onnx) --dataset DIR [--split test]
        [--depth stereo|perfect] [--background keep|white] [--include-empty]
        [--per-image CSV] [--json OUT] [--device cpu|cuda] [--batch-size N]

Prints Acc with its 95 % Wilson interval and counts. `--per-image` writes one row per image,
`id,correct,x,y,theta_deg,length,jaw` (the top grasp; theta in Jacquard's convention), so the
Rust implementation can be checked against it image by image. Images without ground truth are
left out of Acc unless `--include-empty` (then they count as failures); either way their
number is reported.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .data import DatasetError, GraspDataset, manifest_sha256, read_manifest, rows_of_split
from .metric import AccResult, ImageResult, evaluate_maps, per_image_rows, summarise
from .predict import Predictor, load_predictor


def evaluate(predict: Predictor, data: GraspDataset, batch_size: int = 8) -> list[ImageResult]:
    """Every image of `data`, un-augmented, through `predict` and the metric."""
    results = []
    for start in range(0, len(data), batch_size):
        samples = [data.sample(i) for i in range(start, min(start + batch_size, len(data)))]
        maps = predict(np.stack([s.x for s in samples]))
        for j, s in enumerate(samples):
            results.append(evaluate_maps(tuple(m[j] for m in maps), s.grasps, s.id))  # type: ignore[arg-type]
    return results


def accuracy(
    model: Path,
    dataset: Path,
    split: str = "test",
    depth: str | None = None,
    background: str | None = None,
    include_empty: bool = False,
    device: str = "cpu",
    batch_size: int = 8,
) -> tuple[AccResult, list[ImageResult], dict[str, Any]]:
    """Acc, the per-image results and a report dict. Depth and background default to the
    checkpoint's training choice (stereo and keep for ONNX, which records none)."""
    predict, info = load_predictor(model, device)
    recipe = info.get("recipe", {})
    depth = depth or recipe.get("depth", "stereo")
    background = background or recipe.get("background", "keep")
    rows = rows_of_split(read_manifest(dataset), split)
    data = GraspDataset(dataset, rows, depth, background)  # type: ignore[arg-type]
    results = evaluate(predict, data, batch_size)
    acc = summarise(results, include_empty)
    report = {
        "model": str(model),
        "dataset": str(Path(dataset).resolve()),
        "manifest_sha256": manifest_sha256(dataset),
        "split": split,
        "depth": depth,
        "background": background,
        **acc.as_dict(),
        "trained": info,
    }
    return acc, results, report


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pmsgp_train.accuracy", description=__doc__.split("\n\n")[0])
    p.add_argument("--model", required=True, type=Path)
    p.add_argument("--dataset", required=True, type=Path)
    p.add_argument("--split", default="test", choices=("train", "test", "objects"))
    p.add_argument("--depth", choices=("stereo", "perfect"))
    p.add_argument("--background", choices=("keep", "white"))
    p.add_argument("--include-empty", action="store_true", help="count images without ground truth as failures")
    p.add_argument("--per-image", type=Path)
    p.add_argument("--json", type=Path)
    p.add_argument("--device", default="cpu")
    p.add_argument("--batch-size", type=int, default=8)
    a = p.parse_args(argv)
    try:
        acc, results, report = accuracy(
            a.model, a.dataset, a.split, a.depth, a.background, a.include_empty, a.device, a.batch_size
        )
    except DatasetError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    lo, hi = acc.wilson95
    print(
        f"Acc {acc.acc:.4f} ({acc.correct}/{acc.evaluated}), 95% Wilson [{lo:.4f}, {hi:.4f}]; "
        f"{acc.images} images in split {a.split}, {acc.empty} without ground truth "
        f"({'counted as failures' if acc.include_empty else 'left out'})"
    )
    if a.per_image:
        with a.per_image.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=["id", "correct", "x", "y", "theta_deg", "length", "jaw"])
            w.writeheader()
            w.writerows(per_image_rows(results))
    if a.json:
        a.json.write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
