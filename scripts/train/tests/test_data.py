"""Reading the dataset, the angle convention, the input tensor and augmentation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pmsgp_train import SIZE
from pmsgp_train.data import (
    Augment,
    Grasp,
    GraspDataset,
    RawImage,
    apply_augment,
    draw_augment,
    draw_targets,
    input_tensor,
    load_raw,
    parse_grasps,
    read_manifest,
    rows_of_split,
)
from tinydata import COLOURS, Box, write_image


def test_manifest_is_read_by_column_name_with_extra_columns(tmp_path: Path) -> None:
    (tmp_path / "manifest.csv").write_text(
        "size,split,extra,id,group,scene,seed,objects,view,candidates,positives\n"
        "64,train,zzz,0001,g0,s,1,2,home,3,1\n"
        "224,objects,,0002,g1,s,2,2,home,3,0\n"
    )
    rows = read_manifest(tmp_path)
    assert [(r.id, r.group, r.split, r.size) for r in rows] == [("0001", "g0", "train", 64), ("0002", "g1", "objects", 224)]
    assert rows[0].fields["extra"] == "zzz"


def test_manifest_without_a_needed_column_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "manifest.csv").write_text("id,group,split\n0001,g0,train\n")
    with pytest.raises(ValueError, match="size"):
        read_manifest(tmp_path)


def test_grasps_file_parses_and_rejects_malformed_lines() -> None:
    assert parse_grasps("10;20;30;40;8\n\n1.5;2.5;-3;4;5\n") == [Grasp(10, 20, 30, 40, 8), Grasp(1.5, 2.5, -3, 4, 5)]
    with pytest.raises(ValueError):
        parse_grasps("1;2;3;4\n")


def test_theta_30_is_minus_30_in_grconvnet_and_its_polygon_runs_along_cos30_sin30() -> None:
    g = Grasp(x=112, y=100, theta_deg=30, opening=90, jaw=8)
    assert math.degrees(g.gr_angle) == pytest.approx(-30)
    t = draw_targets([g], SIZE)
    pos, cos2, sin2, width = t
    assert cos2[100, 112] == pytest.approx(math.cos(math.radians(-60)), abs=1e-6)
    assert sin2[100, 112] == pytest.approx(math.sin(math.radians(-60)), abs=1e-6)
    assert width[100, 112] == pytest.approx(90 / 150)
    # Outside every polygon: angle 0, so cos 1 and sin 0, and no quality or width.
    assert (pos[0, 0], cos2[0, 0], sin2[0, 0], width[0, 0]) == (0, 1, 0, 0)
    # The compact polygon (opening / 3 = 30 along, 8 across): its long axis is the closing axis.
    rows, cols = np.nonzero(pos)
    pts = np.stack([cols - cols.mean(), rows - rows.mean()])  # (x right, y down)
    evals, evecs = np.linalg.eigh(pts @ pts.T)
    axis = evecs[:, np.argmax(evals)]
    assert abs(axis @ np.array([math.cos(math.radians(30)), math.sin(math.radians(30))])) > 0.995
    extent = np.ptp(pts.T @ axis)
    assert extent == pytest.approx(30, abs=2)


def test_width_target_is_clipped_at_150_px() -> None:
    t = draw_targets([Grasp(112, 112, 0, 200, 10)], SIZE)
    assert t[3, 112, 112] == 1.0


def test_input_tensor_matches_a_hand_computed_example() -> None:
    # The Rust unit test's example (src/detect/grconvnet.rs), plus a NaN hole.
    rgb = np.array([[[255, 0, 0], [0, 0, 0]], [[0, 0, 0], [0, 255, 0]]], np.uint8)
    depth = np.array([[0.5, 0.3], [0.0, 0.5]], np.float32)
    x = input_tensor(rgb, depth)
    assert x.shape == (4, 2, 2) and x.dtype == np.float32
    # The hole takes the farthest depth, 0.5; mean 0.45.
    np.testing.assert_allclose(x[0], [[0.05, -0.15], [0.05, 0.05]], atol=1e-6)
    # Two channels at 1 of 12 values: mean 1/6.
    np.testing.assert_allclose(x[1], [[5 / 6, -1 / 6], [-1 / 6, -1 / 6]], atol=1e-6)
    np.testing.assert_allclose(x[2], [[-1 / 6, -1 / 6], [-1 / 6, 5 / 6]], atol=1e-6)
    np.testing.assert_allclose(x[3], np.full((2, 2), -1 / 6), atol=1e-6)
    nan = input_tensor(rgb, np.array([[0.5, 0.3], [np.nan, 0.5]], np.float32))
    np.testing.assert_array_equal(nan, x)


def test_depth_is_clipped_to_one_metre_from_the_mean() -> None:
    depth = np.array([[0.5, 0.5], [0.5, 4.5]], np.float32)
    x = input_tensor(np.zeros((2, 2, 3), np.uint8), depth)
    np.testing.assert_allclose(x[0], [[-1, -1], [-1, 1]])


def test_images_are_resized_to_224_and_grasps_scaled(tiny_dataset: Path) -> None:
    rows = read_manifest(tiny_dataset)
    row = rows_of_split(rows, "train")[0]
    assert row.size == 64
    raw64 = load_raw(tiny_dataset, row, side=64)
    raw = load_raw(tiny_dataset, row)
    assert raw.rgb.shape == (224, 224, 3) and raw.depth.shape == (224, 224)
    g64, g = raw64.grasps[0], raw.grasps[0]
    assert (g.x, g.y, g.opening, g.jaw) == pytest.approx((g64.x * 3.5, g64.y * 3.5, g64.opening * 3.5, g64.jaw * 3.5))
    assert g.theta_deg == g64.theta_deg
    s = GraspDataset(tiny_dataset, [row]).sample(0)
    assert s.x.shape == (4, 224, 224) and s.y.shape == (5, 224, 224)
    # The grasp centre lies on the box: raised depth there.
    assert s.x[0, round(g.y), round(g.x)] < 0


def test_stereo_is_the_default_depth_and_perfect_is_selectable(dataset224: Path) -> None:
    row = read_manifest(dataset224)[0]
    stereo = load_raw(dataset224, row)
    perfect = load_raw(dataset224, row, depth="perfect")
    assert (stereo.depth == 0).any() and not (perfect.depth == 0).any()
    # Filling the holes with the table makes the two inputs equal on this fixture.
    np.testing.assert_array_equal(input_tensor(stereo.rgb, stereo.depth), input_tensor(perfect.rgb, perfect.depth))


def test_white_background_paints_outside_the_mask(dataset224: Path) -> None:
    row = read_manifest(dataset224)[0]
    keep = load_raw(dataset224, row)
    white = load_raw(dataset224, row, background="white")
    g = keep.grasps[0]
    assert (white.rgb[0, 0] == 255).all() and (keep.rgb[0, 0] == 120).all()
    np.testing.assert_array_equal(white.rgb[round(g.y), round(g.x)], keep.rgb[round(g.y), round(g.x)])


def _one_box(tmp_path: Path, box: Box) -> RawImage:
    write_image(tmp_path, "g", "0000", SIZE, [box], holes=False)
    from pmsgp_train.data import ManifestRow

    return load_raw(tmp_path, ManifestRow("0000", "g", "train", SIZE))


def test_rotation_by_90_moves_the_grasp_with_its_object(tmp_path: Path) -> None:
    img = _one_box(tmp_path, Box(x=60, y=40, theta_deg=10, length=40, width=20))
    g = img.grasps[0]
    r = apply_augment(img, Augment(quarter_turns=1, zoom=1.0))
    h = r.grasps[0]
    # np.rot90 (anticlockwise as seen): (x, y) -> (y, 223 - x); Jacquard theta - 90.
    assert (h.x, h.y, h.theta_deg) == pytest.approx((40, 223 - 60, g.theta_deg - 90))
    assert tuple(r.rgb[round(h.y), round(h.x)]) == COLOURS[0]
    # The closing axis still crosses the box: the image 25 px out along it is table.
    t = math.radians(h.theta_deg)
    for s in (-1, 1):
        assert tuple(r.rgb[round(h.y + s * 25 * math.sin(t)), round(h.x + s * 25 * math.cos(t))]) == (120, 120, 120)
    # The same in the targets: the compact polygon is on the object after the turn.
    pos = draw_targets(r.grasps, SIZE)[0]
    assert (r.rgb[pos > 0] == COLOURS[0]).all()
    four = apply_augment(img, Augment(quarter_turns=4, zoom=1.0))
    np.testing.assert_array_equal(four.rgb, img.rgb)


@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("zoom", [1.0, 0.7, 0.5])
def test_augmented_grasps_stay_on_their_objects(tmp_path: Path, k: int, zoom: float) -> None:
    img = _one_box(tmp_path, Box(x=100, y=90, theta_deg=35, length=50, width=24))
    r = apply_augment(img, Augment(quarter_turns=k, zoom=zoom))
    h = r.grasps[0]
    assert tuple(r.rgb[round(h.y), round(h.x)]) == COLOURS[0]
    pos = draw_targets(r.grasps, SIZE)[0]
    on_box = np.all(r.rgb[pos > 0] == COLOURS[0], axis=-1)
    assert on_box.mean() > 0.97  # bilinear zoom blends the box's edge pixels
    assert h.opening == pytest.approx(img.grasps[0].opening / zoom, rel=0.03)


def test_augmentation_is_drawn_from_the_given_generator_only() -> None:
    a = [draw_augment(np.random.default_rng([3, 2, 0, i])) for i in range(20)]
    b = [draw_augment(np.random.default_rng([3, 2, 0, i])) for i in range(20)]
    assert a == b
    assert {x.quarter_turns for x in a} == {0, 1, 2, 3}
    assert all(0.5 <= x.zoom <= 1.0 for x in a)


def test_untried_objects_are_left_out_of_the_loss_and_turn_with_the_image(tmp_path: Path) -> None:
    import torch

    from pmsgp_train.data import ManifestRow
    from pmsgp_train.models import loss_fn

    tried, untried = Box(x=60, y=60, theta_deg=0, length=40, width=20), Box(x=160, y=150, theta_deg=0, length=30, width=30)
    write_image(tmp_path, "g", "0000", SIZE, [tried], holes=False, untried=[untried])
    row = ManifestRow("0000", "g", "train", SIZE)
    img = load_raw(tmp_path, row)
    assert img.ignore is not None and img.ignore[150, 160] and not img.ignore[60, 60] and not img.ignore[5, 5]
    r = apply_augment(img, Augment(quarter_turns=1, zoom=0.8))
    assert r.ignore is not None and r.ignore.shape == (SIZE, SIZE)
    # The untried box is still where the image shows it, and only there.
    box = np.all(r.rgb == COLOURS[-1], axis=-1)  # bilinear zoom blends its edge pixels
    assert r.ignore[box].mean() > 0.99 and box[r.ignore].mean() > 0.85
    s = GraspDataset(tmp_path, [row]).sample(0)
    assert s.y[4, 150, 160] == 0.0 and s.y[4, 60, 60] == 1.0
    # A prediction wrong only on the untried box costs nothing; wrong beside it, it does.
    y = torch.from_numpy(s.y[None])
    right = [y[:, i : i + 1].clone() for i in range(4)]
    wrong_there = [p.clone() for p in right]
    wrong_there[0][0, 0, 150, 160] = 1.0
    assert float(loss_fn("mse", right, y)) == 0.0
    assert float(loss_fn("mse", wrong_there, y)) == 0.0
    wrong_beside = [p.clone() for p in right]
    wrong_beside[0][0, 0, 5, 5] = 1.0
    assert float(loss_fn("mse", wrong_beside, y)) > 0.0


def test_an_image_without_an_ignore_file_weighs_every_pixel(tiny_dataset: Path) -> None:
    row = rows_of_split(read_manifest(tiny_dataset), "train")[0]
    s = GraspDataset(tiny_dataset, [row]).sample(0)
    assert (s.y[4] == 1.0).all()
