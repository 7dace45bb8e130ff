"""The IoU/angle metric as the public code computes it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pmsgp_train import SIZE
from pmsgp_train.data import Grasp, draw_targets
from pmsgp_train.metric import (
    Detection,
    ImageResult,
    angle_close,
    evaluate_maps,
    grasp_iou,
    is_correct,
    per_image_rows,
    raster_iou,
    summarise,
    wilson_interval,
)

GT = Grasp(x=110, y=100, theta_deg=20, opening=40, jaw=20)


def detection_of(g: Grasp, dtheta_deg: float = 0.0, dx: float = 0.0) -> Detection:
    """A detection with the same rectangle as `g`, turned by dtheta (Jacquard sense) and moved
    dx along x. Detections carry GR-ConvNet's angle, minus Jacquard's."""
    return Detection(
        row=round(g.y), col=round(g.x + dx), angle=-math.radians(g.theta_deg + dtheta_deg), length=g.opening, jaw=g.jaw
    )


def test_a_rectangle_matches_itself() -> None:
    d = detection_of(GT)
    assert d.theta_deg == pytest.approx(20)
    assert grasp_iou(d, GT) == 1.0
    assert is_correct(d, [GT])


def test_29_degrees_off_passes_and_31_fails_on_angle_alone() -> None:
    at29, at31 = detection_of(GT, 29), detection_of(GT, 31)
    # Both overlap the truth well enough; only the angle test separates them.
    assert raster_iou(at29.corners(), GT.corners()) > 0.25
    assert raster_iou(at31.corners(), GT.corners()) > 0.25
    assert is_correct(at29, [GT])
    assert not is_correct(at31, [GT])
    assert is_correct(detection_of(GT, -29), [GT]) and not is_correct(detection_of(GT, -31), [GT])


def test_angles_compare_modulo_180() -> None:
    assert angle_close(math.radians(89), math.radians(-89))
    assert is_correct(detection_of(GT, 180), [GT])
    assert is_correct(detection_of(GT, 175 - 180), [GT])
    assert angle_close(0.0, math.pi / 6)  # exactly 30 degrees passes, as `> pi/6` fails


def test_a_shifted_rectangle_with_iou_0_2_fails() -> None:
    g = Grasp(x=110, y=100, theta_deg=0, opening=40, jaw=20)
    # IoU of two 40-long rectangles shifted by s along their length: (40 - s) / (40 + s).
    shifted = detection_of(g, dx=26.67)
    iou = grasp_iou(shifted, g)
    assert iou == pytest.approx(0.2, abs=0.02)
    assert not is_correct(shifted, [g])
    near = detection_of(g, dx=16)  # (40 - 16) / (40 + 16) = 0.43
    assert grasp_iou(near, g) > 0.25 and is_correct(near, [g])


def test_any_ground_truth_rectangle_may_match() -> None:
    other = Grasp(x=40, y=40, theta_deg=-70, opening=30, jaw=10)
    assert is_correct(detection_of(GT), [other, GT])
    assert not is_correct(detection_of(GT), [other])
    assert not is_correct(None, [GT])


def test_rectangles_past_the_image_origin_are_not_wrapped() -> None:
    g = Grasp(x=5, y=5, theta_deg=0, opening=40, jaw=20)
    assert grasp_iou(detection_of(g), g) == 1.0


def test_maps_drawn_from_the_truth_are_correct_and_report_its_grasp() -> None:
    pos, cos2, sin2, width = draw_targets([GT], SIZE)
    r = evaluate_maps((pos, cos2, sin2, width), [GT], "img")
    assert r.correct and not r.empty
    d = r.detection
    assert d is not None
    assert abs(d.row - GT.y) <= 2 and abs(d.col - GT.x) <= 3
    assert d.theta_deg == pytest.approx(20, abs=1)
    assert d.length == pytest.approx(40, rel=0.05) and d.jaw == pytest.approx(d.length / 2)


def test_no_peak_above_0_2_is_a_failure() -> None:
    flat = np.full((SIZE, SIZE), 0.15, np.float32)
    r = evaluate_maps((flat, np.ones_like(flat), np.zeros_like(flat), flat), [GT])
    assert r.detection is None and not r.correct
    assert per_image_rows([r])[0] == {"id": "", "correct": "0", "x": "", "y": "", "theta_deg": "", "length": "", "jaw": ""}


def test_peaks_within_20_px_of_the_border_are_ignored_as_in_skimage() -> None:
    g = Grasp(x=12, y=100, theta_deg=0, opening=30, jaw=20)
    r = evaluate_maps(tuple(draw_targets([g], SIZE)), [g])  # type: ignore[arg-type]
    assert r.detection is None or r.detection.col >= 20


def test_wilson_interval() -> None:
    lo, hi = wilson_interval(8, 10)
    assert (lo, hi) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0)


def test_images_without_truth_are_left_out_unless_asked() -> None:
    results = [
        ImageResult("a", True, False, None),
        ImageResult("b", False, False, None),
        ImageResult("c", False, True, None),
    ]
    default = summarise(results)
    assert (default.images, default.empty, default.evaluated, default.correct, default.acc) == (3, 1, 2, 1, 0.5)
    included = summarise(results, include_empty=True)
    assert (included.evaluated, included.acc) == (3, pytest.approx(1 / 3))
