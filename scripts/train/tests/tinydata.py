"""A tiny dataset in the harness's layout: boxes on a table, one grasp across each box's short
side, written as `pmsgp dataset` writes (manifest.csv, <group>/<id>_{RGB.png, perfect_depth.tiff,
stereo_depth.tiff, mask.png, grasps.txt})."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tifffile
from PIL import Image
from skimage.draw import polygon

from pmsgp_train.data import Grasp, format_grasps

TABLE = 0.50  # metres
TOP = 0.46
COLOURS = [(200, 40, 40), (40, 160, 60), (50, 70, 200)]


@dataclass(frozen=True)
class Box:
    """A box seen from above: centre (x, y), long side `length` along Jacquard angle `theta`."""

    x: float
    y: float
    theta_deg: float
    length: float
    width: float

    def grasp(self) -> Grasp:
        # Closing across the short side: the axis turns 90 degrees from the long side, and the
        # opening is the short side plus clearance for the fingers.
        return Grasp(self.x, self.y, self.theta_deg + 90.0, self.width * 1.6, self.width * 0.5)

    def corners(self) -> np.ndarray:
        return Grasp(self.x, self.y, self.theta_deg, self.length, self.width).corners()


def write_image(
    root: Path, group: str, id: str, size: int, boxes: list[Box], holes: bool = True, untried: list[Box] | None = None
) -> None:
    """`untried` boxes are drawn but not labelled: their pixels go to `_ignore.png`, as the
    harness writes the objects no candidate was tried on."""
    d = root / group
    d.mkdir(parents=True, exist_ok=True)
    rgb = np.full((size, size, 3), 120, np.uint8)
    depth = np.full((size, size), TABLE, np.float32)
    mask = np.zeros((size, size), np.uint8)
    for k, b in enumerate(boxes):
        pts = b.corners()
        rr, cc = polygon(pts[:, 0], pts[:, 1], (size, size))
        rgb[rr, cc] = COLOURS[k % len(COLOURS)]
        depth[rr, cc] = TOP
        mask[rr, cc] = 255
    ignore = np.zeros((size, size), np.uint8)
    for b in untried or []:
        pts = b.corners()
        rr, cc = polygon(pts[:, 0], pts[:, 1], (size, size))
        rgb[rr, cc] = COLOURS[-1]
        depth[rr, cc] = TOP
        ignore[rr, cc] = 255
    stereo = depth.copy()
    if holes:
        # Sensor dropouts: a column of holes at the left and a few isolated ones.
        stereo[:, 1] = 0.0
        stereo[size // 3, size // 2] = 0.0
    Image.fromarray(rgb).save(d / f"{id}_RGB.png")
    Image.fromarray(mask).save(d / f"{id}_mask.png")
    if untried is not None:
        Image.fromarray(ignore).save(d / f"{id}_ignore.png")
    tifffile.imwrite(d / f"{id}_perfect_depth.tiff", depth)
    tifffile.imwrite(d / f"{id}_stereo_depth.tiff", stereo)
    (d / f"{id}_grasps.txt").write_text(format_grasps([b.grasp() for b in boxes]))


def box_layout(rng: np.random.Generator, size: int, n: int) -> list[Box]:
    """n boxes away from the border (the metric ignores peaks within 20 px of it at 224)."""
    s = size / 224.0
    out = []
    for i in range(n):
        cx = size * (0.3 + 0.4 * (i % 2)) + rng.uniform(-4, 4) * s
        cy = size * (0.35 + 0.3 * (i // 2)) + rng.uniform(-4, 4) * s
        out.append(Box(cx, cy, float(rng.uniform(-80, 80)), 60 * s, 26 * s))
    return out


def make_dataset(root: Path, size: int = 64, n_train: int = 6, n_test: int = 3, n_objects: int = 2) -> Path:
    """Writes the dataset; the last test image has no object and so no grasp (an empty image)."""
    rng = np.random.default_rng(7)
    rows = []
    splits = ["train"] * n_train + ["test"] * n_test + ["objects"] * n_objects
    for i, split in enumerate(splits):
        group = f"scene{i // 3:02d}"
        id = f"{i:04d}"
        boxes = [] if (split == "test" and i == n_train + n_test - 1) else box_layout(rng, size, 1 + i % 2)
        write_image(root, group, id, size, boxes)
        rows.append(
            {
                "id": id,
                "group": group,
                "scene": "tiny",
                "seed": str(i),
                "objects": str(len(boxes)),
                "view": "home",
                "split": split,
                "candidates": str(len(boxes) * 4),
                "positives": str(len(boxes)),
                "size": str(size),
            }
        )
    with (root / "manifest.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return root
