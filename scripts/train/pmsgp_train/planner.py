"""What the harness's planner does with a network's maps on an aligned view, so checkpoints can
be chosen by it rather than by the field's Acc alone (issue 28: the top grasp at the planner's
own threshold, 0.3, and whether it survives MGA).

- The top grasp as `detect::candidates` (src/detect/mod.rs) makes it: quality smoothed with
  sigma 2; the angle from quality-weighted double-angle components smoothed with sigma 2; the
  width quality-weighted, sigma 1, times 150 px; the highest local maximum (8-neighbourhood) at
  or above 0.3; its rectangle `width` long and `width / 2` across.
- MGA as `msp::mask_test` and `msp::depth_test` (src/msp/mod.rs): the centre inside the mask
  (`_mask.png`, the aligned view's object, standing for M_r), no sample of the two short sides
  (where the fingers land) inside it, and every such sample that has depth more than 9 mm
  deeper than the centre, on the sensor's depth as the policy sees it.

The Gaussian is scipy's (`nearest` edges), the harness's is a separable kernel truncated at 3
sigma with clamped edges: peaks can differ by a pixel, which this selection tolerates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter, maximum_filter

from . import WIDTH_SCALE
from .data import Grasp
from .metric import Detection, is_correct

THRESHOLD = 0.3
DEPTH_THRESHOLD = 0.009


@dataclass(frozen=True)
class TopGrasp:
    """Centre (x, y) in continuous pixels, closing direction (radians from the image x axis
    towards y, as the harness's `ImageGrasp.theta`), opening and jaw in pixels, quality."""

    x: float
    y: float
    theta: float
    w: float
    h: float
    quality: float


def top_grasp(pos: np.ndarray, cos: np.ndarray, sin: np.ndarray, width: np.ndarray) -> TopGrasp | None:
    """The planner's best candidate from the four raw H x W outputs, or None under 0.3."""
    q_raw = pos.astype(np.float64)
    blur = lambda a, s: gaussian_filter(a, s, mode="nearest")  # noqa: E731
    q = blur(q_raw, 2.0)
    ang = np.arctan2(sin, cos) / 2.0
    c2 = blur(np.cos(2 * ang) * q_raw, 2.0)
    s2 = blur(np.sin(2 * ang) * q_raw, 2.0)
    qw = blur(q_raw, 1.0)
    w = np.where(qw > 1e-6, blur(width.astype(np.float64) * WIDTH_SCALE * q_raw, 1.0) / np.maximum(qw, 1e-12), 0.0)
    peaks = (q >= THRESHOLD) & (q >= maximum_filter(q, size=3, mode="nearest"))
    if not peaks.any():
        return None
    r, c = np.unravel_index(int(np.argmax(np.where(peaks, q, -np.inf))), q.shape)
    width_px = max(float(w[r, c]), 1.0)
    theta = math.atan2(float(s2[r, c]), float(c2[r, c])) / 2.0
    # GR-ConvNet's angle is anticlockwise as the image is seen (y up); the harness's theta runs
    # from x towards y pointing down, so it is the negative (`detect::grconvnet`).
    return TopGrasp(x=c + 0.5, y=r + 0.5, theta=-theta, w=width_px, h=width_px / 2.0, quality=float(q[r, c]))


def _finger_samples(g: TopGrasp) -> list[tuple[float, float]]:
    """`msp::finger_pixels`: the two short sides, one sample per pixel of the jaw."""
    u = (math.cos(g.theta), math.sin(g.theta))
    v = (-u[1], u[0])
    n = max(math.ceil(g.h), 1)
    out = []
    for side in (-1.0, 1.0):
        for k in range(n + 1):
            b = -g.h / 2.0 + g.h * k / n
            a = side * g.w / 2.0
            out.append((g.x + a * u[0] + b * v[0], g.y + a * u[1] + b * v[1]))
    return out


def _at(img: np.ndarray, p: tuple[float, float], outside: float | bool) -> float | bool:
    x, y = math.floor(p[0]), math.floor(p[1])
    if x < 0 or y < 0 or y >= img.shape[0] or x >= img.shape[1]:
        return outside
    return img[y, x]


def survives_mga(g: TopGrasp, mask: np.ndarray, depth: np.ndarray) -> bool:
    """MGA's mask and depth tests for one rectangle (mask H x W bool, depth H x W metres)."""
    fingers = _finger_samples(g)
    if not _at(mask, (g.x, g.y), False) or any(_at(mask, p, False) for p in fingers):
        return False
    d0 = float(_at(depth, (g.x, g.y), 0.0))
    if d0 <= 0.0:
        return False
    ds = [float(_at(depth, p, 0.0)) for p in fingers]
    return all(d > d0 + DEPTH_THRESHOLD for d in ds if d > 0.0)


def is_right(g: TopGrasp, truth: list[Grasp]) -> bool:
    """Whether the planner's top grasp is a correct grasp by the metric's rule (IoU over 25 %
    with a true rectangle within 30 degrees), its rectangle the planner's (`w` long, `w / 2`
    across, at the pixel its centre lies in)."""
    d = Detection(row=math.floor(g.y), col=math.floor(g.x), angle=-g.theta, length=g.w, jaw=g.h)
    return is_correct(d, truth)
