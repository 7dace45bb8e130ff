"""Scenes, piles, views and single grasps."""

from __future__ import annotations

import numpy as np
import pytest

import pmsgp


def test_a_missing_scene_is_an_input_error_naming_the_file() -> None:
    with pytest.raises(pmsgp.InputError, match="no-such-scene.toml"):
        pmsgp.Scene("no-such-scene.toml")


def test_an_object_count_out_of_range_is_an_input_error() -> None:
    with pytest.raises(pmsgp.InputError, match="0 is out of range"):
        pmsgp.Scene("scenes/mid-clutter.toml", objects=0)


def test_overrides_reach_the_resolved_scene(scene: pmsgp.Scene) -> None:
    assert (scene.seed, scene.objects, scene.name) == (3, 4, "mid-clutter")
    assert "count = 4" in scene.resolved_toml()


def test_a_view_is_numpy_arrays_of_the_image_and_its_camera(scene: pmsgp.Scene) -> None:
    pile = pmsgp.Pile(scene, renderer="cpu")
    assert pile.ids == [1, 2, 3, 4]
    view = pile.observe()
    h, w = view.depth.shape
    assert view.rgb.shape == (h, w, 3) and view.rgb.dtype == np.uint8
    assert view.depth.dtype == np.float32
    assert view.region == (0, 0, w, h)
    k = view.intrinsics
    assert k.shape == (3, 3) and k[2, 2] == 1.0 and abs(k[0, 2] - w / 2) < 1
    t = view.world_from_camera
    assert t.shape == (4, 4)
    # Looking straight down from above the table: camera z is world -z.
    assert t[2, 2] == pytest.approx(-1.0) and t[2, 3] > 0.2
    # The table is in view: depths are about the camera's height.
    assert np.median(view.depth) == pytest.approx(t[2, 3], abs=0.05)


def test_the_sensor_model_adds_noise_and_exact_depth_does_not(scene: pmsgp.Scene) -> None:
    pile = pmsgp.Pile(scene, renderer="cpu")
    exact, noisy = pile.observe(exact=True), pile.observe()
    assert exact.exact and not noisy.exact
    assert not np.array_equal(exact.depth, noisy.depth)
    assert np.abs(exact.depth - noisy.depth).mean() < 0.01
    again = pile.observe(exact=True)
    np.testing.assert_array_equal(exact.depth, again.depth)


def _pixel_of(view: pmsgp.View, p: tuple[float, float, float]) -> tuple[float, float]:
    """World point p into view's image, through its intrinsics and pose."""
    camera_from_world = np.linalg.inv(view.world_from_camera)
    c = camera_from_world @ np.array([*p, 1.0])
    uv = view.intrinsics @ (c[:3] / c[2])
    return float(uv[0]), float(uv[1])


def test_a_grasp_at_an_objects_projected_centre_targets_that_object(scene: pmsgp.Scene) -> None:
    """The intrinsics and the pose are the ones the executor uses: an object's true centre,
    projected with them, is where the grasp lands (ground truth read by the test, not a policy)."""
    pile = pmsgp.Pile(scene, renderer="cpu")
    view = pile.observe(exact=True)
    ids_before = pile.ids
    # The highest object: nothing covers it.
    oid, centre = max(pile.true_positions(), key=lambda e: e[1][2])
    x, y = _pixel_of(view, centre)
    outcome = pile.execute(pmsgp.ImageGrasp(x, y, 120.0, 0.0), view)
    assert outcome.target == oid
    assert outcome.command is not None
    cx, cy = outcome.command[:2]
    assert (cx, cy) == pytest.approx(centre[:2], abs=0.01)
    # What came up is taken away; the rest is still on the table.
    assert set(outcome.objects_left) == set(ids_before) - set(outcome.lifted)
    assert pile.ids == outcome.objects_left
    if outcome.success:
        assert outcome.cause is None and oid in outcome.lifted
    else:
        assert outcome.cause is not None


def test_a_world_grasp_on_bare_table_finds_no_target(scene: pmsgp.Scene) -> None:
    pile = pmsgp.Pile(scene, renderer="cpu")
    outcome = pile.execute_world(0.4, 0.3, 0.01, 0.0, 0.05)
    assert outcome.target is None and not outcome.success and outcome.lifted == []


def test_bad_grasps_are_input_errors(scene: pmsgp.Scene) -> None:
    pile = pmsgp.Pile(scene, renderer="cpu")
    with pytest.raises(pmsgp.InputError, match="opening"):
        pile.execute_world(0.0, 0.0, 0.0, 0.0, -1.0)
    with pytest.raises(pmsgp.InputError, match="positive width"):
        pmsgp.ImageGrasp(1.0, 2.0, float("nan"), 0.0)
    with pytest.raises(pmsgp.InputError, match="renderer"):
        pmsgp.Pile(scene, renderer="vulkan")


def test_a_pose_puts_the_camera_anywhere_and_bad_poses_are_refused(scene: pmsgp.Scene) -> None:
    pile = pmsgp.Pile(scene, renderer="cpu")
    home = pile.observe(exact=True)
    same = pile.observe(pose=home.world_from_camera, exact=True)
    np.testing.assert_allclose(same.depth, home.depth, atol=1e-5)
    lower = home.world_from_camera.copy()
    lower[2, 3] -= 0.1
    closer = pile.observe(pose=lower, exact=True)
    assert np.median(closer.depth) == pytest.approx(np.median(home.depth) - 0.1, abs=0.01)
    sheared = home.world_from_camera.copy()
    sheared[0, 1] = 0.5
    with pytest.raises(pmsgp.InputError, match="not a rigid transform"):
        pile.observe(pose=sheared)
    with pytest.raises(pmsgp.InputError, match="4 x 4"):
        pile.observe(pose=np.eye(3))


def test_a_trials_pile_is_seeded_as_runs_trial(scene: pmsgp.Scene) -> None:
    assert pmsgp.Pile(scene, trial=2, renderer="cpu").seed == pmsgp.trial_seed(3, 2)
    assert pmsgp.Pile(scene, renderer="cpu").seed == 3


def test_the_model_free_detector_finds_a_grasp_across_a_box() -> None:
    """A 40 px wide bar 3 cm tall on a table 40 cm away (too low a bar gives the fingers nothing
    to close on: no candidate at 1 cm): the antipodal detector's best candidate lies on it and
    closes across it (along image x)."""
    n = 224
    depth = np.full((n, n), 0.40, np.float32)
    depth[60:164, 92:132] = 0.37
    rgb = np.full((n, n, 3), 200, np.uint8)
    detector = pmsgp.Detector("antipodal")
    maps = detector.maps(rgb, depth, fx=645.0)
    assert set(maps) == {"quality", "angle", "width"} and maps["quality"].shape == (n, n)
    low = depth.copy()
    low[60:164, 92:132] = 0.39
    assert detector.candidates(rgb, low, fx=645.0) == []
    best = detector.candidates(rgb, depth, fx=645.0)[0]
    assert 92 <= best.x <= 132 and 60 <= best.y <= 164
    assert abs(np.cos(best.angle)) > 0.9
    with pytest.raises(pmsgp.InputError, match="square"):
        detector.maps(rgb[:, :100], depth, fx=645.0)
    with pytest.raises(pmsgp.InputError, match="grconvnet-onnx needs the model file: give `detector_model=`"):
        pmsgp.Detector("grconvnet-onnx")


def test_the_ort_provider_is_chosen_once_and_reported_after_a_network_loads() -> None:
    with pytest.raises(pmsgp.InputError, match="ort-provider"):
        pmsgp.use_ort_provider("tpu")
    pmsgp.Detector("grconvnet-onnx", model="assets/models/ggcnn.onnx")
    # No GPU runtime in CI: auto became the CPU, and asking for what it became is no change.
    assert pmsgp.ort_provider() in ("cpu", "cuda")
    pmsgp.use_ort_provider(pmsgp.ort_provider())
    other = "cuda" if pmsgp.ort_provider() == "cpu" else "cpu"
    with pytest.raises(pmsgp.InputError, match="once per process"):
        pmsgp.use_ort_provider(other)
