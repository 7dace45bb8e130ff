"""The rectangle metric (the paper's Acc) as the public GR-ConvNet/GG-CNN code computes it.

- Post-processing (`post_process_output`): angle = atan2(sin, cos) / 2, width = map x 150, then
  skimage `gaussian` with sigma 2.0 on quality, 2.0 on the angle map and 1.0 on width
  (mode 'nearest', truncate 4, skimage's defaults).
- Detection (`detect_grasps`): `peak_local_max(q, min_distance=20, threshold_abs=0.2,
  num_peaks=1)`, with skimage's default `exclude_border=True`, so no peak lies within 20 px of
  the border. At the peak: angle and length from the maps, jaw width = length / 2.
- Match (`calculate_iou_match`, `GraspRectangle.iou`): correct when some ground-truth rectangle
  has IoU > 0.25 (strict); IoU is 0 when the angles differ by more than 30 degrees modulo 180
  (exactly 30 passes); otherwise both rectangles are rasterised with `skimage.draw.polygon`
  and IoU = shared pixels / covered pixels. No peak = incorrect.

One deviation: the public IoU canvas starts at pixel 0, so polygon pixels at negative
coordinates wrap around (numpy negative indexing). Here the canvas is shifted to cover them,
which equals the public result whenever both rectangles lie at non-negative coordinates.

Images without any ground-truth rectangle can never be correct; they are counted and, by
default, left out of Acc (`include_empty=True` counts them as failures).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Iterable, Sequence

import numpy as np
from skimage.draw import polygon
from skimage.feature import peak_local_max
from skimage.filters import gaussian

from . import WIDTH_SCALE
from .data import Grasp, rectangle_corners

IOU_THRESHOLD = 0.25
ANGLE_THRESHOLD = math.pi / 6
WILSON_Z = 1.959963984540054  # two-sided 95 %


@dataclass(frozen=True)
class Detection:
    """The top predicted grasp: pixel (row, col), GR-ConvNet's angle (radians, anticlockwise),
    length (opening, px) and jaw width (length / 2)."""

    row: int
    col: int
    angle: float
    length: float
    jaw: float

    @property
    def theta_deg(self) -> float:
        """The angle in Jacquard's convention (grasps.txt), for comparison with the harness."""
        return -math.degrees(self.angle)

    def corners(self) -> np.ndarray:
        return rectangle_corners(self.col, self.row, self.angle, self.length, self.jaw)


def post_process(
    pos: np.ndarray, cos: np.ndarray, sin: np.ndarray, width: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(quality, angle, width in px) from the four raw H x W outputs, smoothed as the public code."""
    ang = np.arctan2(sin, cos) / 2.0
    w = width * WIDTH_SCALE
    q = gaussian(pos.astype(np.float64), 2.0, preserve_range=True)
    ang = gaussian(ang.astype(np.float64), 2.0, preserve_range=True)
    w = gaussian(w.astype(np.float64), 1.0, preserve_range=True)
    return q, ang, w


def detect_top(q: np.ndarray, ang: np.ndarray, w: np.ndarray) -> Detection | None:
    """The one grasp the public metric evaluates, or None when no peak exceeds 0.2."""
    peaks = peak_local_max(q, min_distance=20, threshold_abs=0.2, num_peaks=1)
    if len(peaks) == 0:
        return None
    r, c = (int(v) for v in peaks[0])
    length = float(w[r, c])
    return Detection(row=r, col=c, angle=float(ang[r, c]), length=length, jaw=length / 2.0)


def angle_close(a: float, b: float, threshold: float = ANGLE_THRESHOLD) -> bool:
    """Within `threshold` modulo pi, the public test `|((a - b + pi/2) mod pi) - pi/2| <= t`."""
    return abs((a - b + math.pi / 2) % math.pi - math.pi / 2) <= threshold


def raster_iou(p: np.ndarray, g: np.ndarray) -> float:
    """IoU of two polygons (corner arrays of (row, col)) by skimage's pixel rasterisation."""
    rr1, cc1 = polygon(p[:, 0], p[:, 1])
    rr2, cc2 = polygon(g[:, 0], g[:, 1])
    if len(rr1) == 0 and len(rr2) == 0:
        return 0.0
    rr, cc = np.concatenate([rr1, rr2]), np.concatenate([cc1, cc2])
    r0, c0 = min(int(rr.min()), 0), min(int(cc.min()), 0)
    canvas = np.zeros((int(rr.max()) - r0 + 1, int(cc.max()) - c0 + 1), np.uint8)
    canvas[rr1 - r0, cc1 - c0] += 1
    canvas[rr2 - r0, cc2 - c0] += 1
    union = int(np.count_nonzero(canvas))
    return 0.0 if union == 0 else int(np.count_nonzero(canvas == 2)) / union


def grasp_iou(d: Detection, g: Grasp) -> float:
    """The public `GraspRectangle.iou`: 0 past the angle threshold, else the raster IoU."""
    if not angle_close(d.angle, g.gr_angle):
        return 0.0
    return raster_iou(d.corners(), g.corners())


def is_correct(d: Detection | None, truth: Sequence[Grasp], threshold: float = IOU_THRESHOLD) -> bool:
    if d is None:
        return False
    return any(grasp_iou(d, g) > threshold for g in truth)


def wilson_interval(k: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """Wilson score interval for k successes in n: honest at small n and at 0 or n successes,
    where the normal approximation collapses to a point."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class ImageResult:
    id: str
    correct: bool
    empty: bool  # no ground-truth rectangle
    detection: Detection | None


@dataclass(frozen=True)
class AccResult:
    images: int
    empty: int
    include_empty: bool
    evaluated: int
    correct: int
    acc: float
    wilson95: tuple[float, float]

    def as_dict(self) -> dict:
        """JSON-ready: a NaN Acc (nothing evaluated) becomes None, which JSON can hold."""
        d = asdict(self)
        d["acc"] = None if math.isnan(self.acc) else self.acc
        d["wilson95"] = list(self.wilson95)
        return d


def evaluate_maps(
    maps: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], truth: Sequence[Grasp], id: str = ""
) -> ImageResult:
    """One image: raw network outputs (each H x W) against its ground truth."""
    d = detect_top(*post_process(*maps))
    return ImageResult(id=id, correct=is_correct(d, truth), empty=len(truth) == 0, detection=d)


def summarise(results: Iterable[ImageResult], include_empty: bool = False) -> AccResult:
    results = list(results)
    empty = sum(r.empty for r in results)
    counted = [r for r in results if include_empty or not r.empty]
    k = sum(r.correct for r in counted)
    n = len(counted)
    return AccResult(
        images=len(results),
        empty=empty,
        include_empty=include_empty,
        evaluated=n,
        correct=k,
        acc=k / n if n else float("nan"),
        wilson95=wilson_interval(k, n),
    )


def per_image_rows(results: Sequence[ImageResult]) -> list[dict[str, str]]:
    """`id,correct,x,y,theta_deg,length,jaw` rows (empty fields where no peak), the top grasp in
    the harness's terms (x = column, y = row, theta in Jacquard's convention)."""
    out = []
    for r in results:
        d = r.detection
        row = {"id": r.id, "correct": str(int(r.correct))}
        if d is None:
            row.update({k: "" for k in ("x", "y", "theta_deg", "length", "jaw")})
        else:
            row.update(
                {
                    "x": str(d.col),
                    "y": str(d.row),
                    "theta_deg": f"{d.theta_deg:.4f}",
                    "length": f"{d.length:.4f}",
                    "jaw": f"{d.jaw:.4f}",
                }
            )
        out.append(row)
    return out
