"""The planner's view of a network's maps: the top grasp at 0.3 and MGA, as the harness runs them."""

from __future__ import annotations

import math

import numpy as np

from pmsgp_train import WIDTH_SCALE
from pmsgp_train.planner import THRESHOLD, survives_mga, top_grasp


def maps(side: int = 224, peak: tuple[int, int] = (100, 120), q: float = 0.8, gr_angle: float = 0.0, width_px: float = 60.0):
    """A quality blob at (row, col) `peak`, a uniform angle and width."""
    rr, cc = np.mgrid[0:side, 0:side]
    pos = q * np.exp(-((rr - peak[0]) ** 2 + (cc - peak[1]) ** 2) / (2 * 6.0**2))
    cos = np.full((side, side), math.cos(2 * gr_angle))
    sin = np.full((side, side), math.sin(2 * gr_angle))
    width = np.full((side, side), width_px / WIDTH_SCALE)
    return pos, cos, sin, width


def test_the_top_grasp_is_the_quality_peak_with_the_harness_angle_and_width() -> None:
    g = top_grasp(*maps(gr_angle=math.radians(30)))
    assert g is not None
    assert (g.x, g.y) == (120.5, 100.5)
    # GR-ConvNet's anticlockwise 30 degrees is the harness's -30 (x towards y pointing down).
    assert math.isclose(g.theta, -math.radians(30), abs_tol=1e-6)
    assert math.isclose(g.w, 60.0, rel_tol=1e-6) and math.isclose(g.h, 30.0, rel_tol=1e-6)


def test_under_the_planners_threshold_there_is_no_grasp() -> None:
    assert top_grasp(*maps(q=THRESHOLD * 0.9)) is None
    assert top_grasp(*maps(q=0.5)) is not None


def test_mga_wants_the_centre_on_the_object_and_the_fingers_off_it_and_lower() -> None:
    side = 224
    mask = np.zeros((side, side), bool)
    mask[90:111, 100:141] = True  # a 40 x 20 px box, closing across its 20 px along y
    depth = np.full((side, side), 0.40, np.float32)
    depth[mask] = 0.37
    across = top_grasp(*maps(peak=(100, 120), gr_angle=-math.pi / 2, width_px=40.0))  # closing along y
    assert across is not None and survives_mga(across, mask, depth)
    # Too narrow: the fingers would land on the box.
    narrow = top_grasp(*maps(peak=(100, 120), gr_angle=-math.pi / 2, width_px=14.0))
    assert narrow is not None and not survives_mga(narrow, mask, depth)
    # Wide enough, but a neighbour as high as the box where a finger lands.
    depth[76:86, 110:130] = 0.37
    assert not survives_mga(across, mask, depth)
    # A centre off the object.
    off = top_grasp(*maps(peak=(150, 120), gr_angle=-math.pi / 2, width_px=40.0))
    assert off is not None and not survives_mga(off, mask, depth)


def test_a_top_grasp_is_right_where_the_metric_matches_it_to_a_true_rectangle() -> None:
    from pmsgp_train.data import Grasp
    from pmsgp_train.planner import TopGrasp, is_right

    # A true rectangle closing at 30 degrees in the harness's convention (x towards y down).
    truth = [Grasp(x=120.0, y=100.0, theta_deg=30.0, opening=60.0, jaw=30.0)]
    at = lambda theta_deg, x=120.5, w=60.0: TopGrasp(x=x, y=100.5, theta=math.radians(theta_deg), w=w, h=w / 2, quality=0.9)  # noqa: E731
    assert is_right(at(30.0), truth)
    assert is_right(at(55.0), truth), "within the metric's 30 degrees"
    # The mirrored angle is 60 degrees off: a sign slip between the conventions would pass it.
    assert not is_right(at(-30.0), truth)
    assert not is_right(at(30.0, x=180.5), truth), "beside the rectangle"
    assert not is_right(at(30.0, w=15.0), truth), "a quarter of its size: IoU under 25 %"
