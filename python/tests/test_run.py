"""Whole runs with Python policies: the same files as `pmsgp run`, the same results from both
doors, errors as exceptions."""

from __future__ import annotations

import csv
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

import pmsgp

from conftest import ROOT, cli_binary

TIMING = {"plan_ms", "render_ms", "exec_ms", "settle_ms", "wall_ms"}


def rows(path: Path, drop: set[str] = TIMING) -> list[dict[str, str]]:
    with open(path / "attempts.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(f)]


def deepest_point(obs: pmsgp.Observation) -> pmsgp.ImageGrasp | None:
    """A numpy policy: close across the nearest point to the camera."""
    view = obs.render()
    y, x = np.unravel_index(np.argmin(np.where(view.depth > 0, view.depth, np.inf)), view.depth.shape)
    return pmsgp.ImageGrasp(float(x), float(y), 80.0, 0.0)


def test_a_numpy_policy_writes_what_pmsgp_run_writes(scene: pmsgp.Scene, tmp_path: Path) -> None:
    m = pmsgp.run(scene, deepest_point, trials=2, out=tmp_path, renderer="cpu")
    assert m["trials"] == 2 and m["policy"] == "python" and m["attempts"] >= 8
    for f in ["attempts.csv", "trials.csv", "summary.json", "scene.toml"]:
        assert (tmp_path / f).exists(), f
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["policy"]["name"] == "python"
    assert summary["policy"]["parameters"]["python_callable"] == "deepest_point"
    assert {r["policy"] for r in rows(tmp_path)} == {"python"}


def test_the_same_seed_gives_the_same_rows(scene: pmsgp.Scene, tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    pmsgp.run(scene, deepest_point, trials=2, out=a, renderer="cpu")
    pmsgp.run(scene, deepest_point, trials=2, out=b, renderer="cpu")
    assert rows(a) == rows(b)


def test_a_python_policy_calling_the_oracle_matches_the_cli_oracle(scene: pmsgp.Scene, tmp_path: Path) -> None:
    oracle = pmsgp.BuiltinPolicy("oracle")
    mine = pmsgp.Policy(lambda obs: oracle.plan(obs), name="py-oracle", oracle=True)
    pmsgp.run(scene, mine, trials=2, out=tmp_path / "py", renderer="cpu")
    cli = tmp_path / "cli"
    subprocess.run(
        [str(cli_binary()), "run", "--scene", str(scene.path), "--seed", "3", "--objects", "4",
         "--policy", "oracle", "--trials", "2", "--renderer", "cpu", "--out", str(cli)],
        check=True, cwd=ROOT, capture_output=True,
    )
    py_rows, cli_rows = rows(tmp_path / "py", TIMING | {"policy"}), rows(cli, TIMING | {"policy"})
    assert len(py_rows) >= 8
    assert py_rows == cli_rows


def test_a_built_in_runs_by_name_as_on_the_cli(scene: pmsgp.Scene, tmp_path: Path) -> None:
    m = pmsgp.run(scene, "oracle", trials=1, out=tmp_path, renderer="cpu")
    assert m["policy"] == "oracle" and m["gsr_paper"]["n"] >= 4


def test_a_debug_dir_gets_a_picture_of_every_pmsgp_plan(scene: pmsgp.Scene, tmp_path: Path) -> None:
    debug = tmp_path / "debug"
    pmsgp.run(scene, "pmsgp", trials=1, out=tmp_path / "run", renderer="cpu", debug_dir=debug)
    attempts = rows(tmp_path / "run", set())
    names = [p.name for p in debug.glob("*.png")]
    jaws = [n for n in names if n.endswith("-jaws.png")]
    plans = len(names) - len(jaws)
    # As `pmsgp run --debug-dir`: a plan picture per attempt that planned, and a cross-section
    # through the jaws per grasp executed.
    assert 1 <= plans <= len(attempts), (plans, len(attempts))
    assert len(jaws) == sum(1 for r in attempts if r["x"]), names


def test_a_run_another_build_made_resumes_only_when_asked_and_names_the_keyword(
    scene: pmsgp.Scene, tmp_path: Path
) -> None:
    pmsgp.run(scene, deepest_point, trials=1, out=tmp_path, renderer="cpu")
    run_json = tmp_path / "trials" / "run.json"
    record = json.loads(run_json.read_text())
    record["build"]["revision"] = "v0-elsewhere"
    run_json.write_text(json.dumps(record))
    # The library's message names Python's keyword, not the command line's flag.
    with pytest.raises(pmsgp.InputError, match="v0-elsewhere.*pass `resume_any_build=`") as e:
        pmsgp.run(scene, deepest_point, trials=2, out=tmp_path, renderer="cpu", resume=True)
    assert "--" not in str(e.value)
    m = pmsgp.run(scene, deepest_point, trials=2, out=tmp_path, renderer="cpu", resume=True, resume_any_build=True)
    assert m["resumed"] == 1 and m["trials"] == 2
    assert "v0-elsewhere" in json.dumps(json.loads(run_json.read_text())["earlier_builds"])


def test_a_raising_policy_ends_its_trial_with_the_traceback_and_resumes(scene: pmsgp.Scene, tmp_path: Path) -> None:
    failing = {pmsgp.trial_seed(scene.seed, 1)}

    def flaky(obs: pmsgp.Observation) -> pmsgp.ImageGrasp | None:
        if obs.seed in failing:
            raise ValueError("the detector fell over")
        return deepest_point(obs)

    with pytest.raises(pmsgp.PolicyError) as e:
        pmsgp.run(scene, flaky, trials=2, out=tmp_path, renderer="cpu")
    message = str(e.value)
    assert "ValueError: the detector fell over" in message
    assert "in flaky" in message and "Traceback" in message
    assert "trial 1" in message
    # Trial 0 is written (trials run in parallel; one still running when another fails
    # finishes); resuming with the fault gone runs trial 1 only.
    assert (tmp_path / "trials" / "trial-000.json").exists()
    failing.clear()
    m = pmsgp.run(scene, flaky, trials=2, out=tmp_path, renderer="cpu", resume=True)
    assert m["resumed"] == 1 and m["trials"] == 2


def test_a_policy_returning_something_else_is_a_policy_error(scene: pmsgp.Scene, tmp_path: Path) -> None:
    with pytest.raises(pmsgp.PolicyError, match="returned a tuple, not a pmsgp.ImageGrasp"):
        pmsgp.run(scene, lambda obs: (1, 2), trials=1, out=tmp_path, renderer="cpu")


def test_an_observation_kept_past_its_call_cannot_be_used(scene: pmsgp.Scene, tmp_path: Path) -> None:
    kept: list[pmsgp.Observation] = []

    def keeper(obs: pmsgp.Observation) -> None:
        kept.append(obs)
        return None

    pmsgp.run(scene, keeper, trials=1, out=tmp_path, renderer="cpu")
    with pytest.raises(pmsgp.PmsgpError, match="attempt that has ended"):
        kept[0].render()


def test_a_policy_that_names_its_pixel_and_finds_nothing_is_booked_against_the_object_there(
    scene: pmsgp.Scene, tmp_path: Path
) -> None:
    def stuck(obs: pmsgp.Observation) -> None:
        view = obs.render()
        y, x = np.unravel_index(np.argmin(np.where(view.depth > 0, view.depth, np.inf)), view.depth.shape)
        obs.aim_at(int(x), int(y))
        return None

    pmsgp.run(scene, stuck, trials=1, out=tmp_path, renderer="cpu")
    r = rows(tmp_path)
    # Each no_grasp names the object under the pixel, and the operator removes that object.
    assert r and all(a["outcome"] == "no_grasp" and a["aimed_id"] for a in r)
    removed = [a for a in r if a["manual_removal"]]
    assert removed and all(a["manual_removal"] == a["aimed_id"] for a in removed)


def test_ground_truth_is_for_oracles_only(scene: pmsgp.Scene, tmp_path: Path) -> None:
    def peeker(obs: pmsgp.Observation) -> None:
        obs.render()
        obs.ground_truth_ids()

    with pytest.raises(pmsgp.PolicyError, match="not an oracle asked for ground truth"):
        pmsgp.run(scene, peeker, trials=1, out=tmp_path / "a", renderer="cpu")
    oracle = pmsgp.BuiltinPolicy("oracle")
    with pytest.raises(pmsgp.PolicyError, match="ground truth"):
        pmsgp.run(scene, lambda obs: oracle.plan(obs), trials=1, out=tmp_path / "b", renderer="cpu")
    with pytest.raises(pmsgp.InputError, match="does not say `oracle`"):
        pmsgp.Policy(peeker, name="peeker", oracle=True)


def test_bad_policies_and_names_are_input_errors() -> None:
    with pytest.raises(pmsgp.InputError, match="unknown policy `gqcnn`"):
        pmsgp.BuiltinPolicy("gqcnn")
    with pytest.raises(pmsgp.InputError, match="registered policy"):
        pmsgp.Policy(deepest_point, name="pmsgp")
    with pytest.raises(pmsgp.InputError, match="lower-case"):
        pmsgp.Policy(deepest_point, name="My Policy")
    with pytest.raises(pmsgp.InputError, match="not callable"):
        pmsgp.Policy(42)  # type: ignore[arg-type]


def test_ctrl_c_stops_a_run_resumably(scene: pmsgp.Scene, tmp_path: Path) -> None:
    """An interrupt (SIGINT, as Ctrl-C sends) while trials run: no new trial starts, those
    running are written, KeyboardInterrupt is raised, and resuming finishes the run."""
    import os
    import signal

    # Python installs its KeyboardInterrupt handler only where SIGINT was not ignored when it
    # started, and a shell's background job (`nohup ... &`) starts with SIGINT ignored.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    sent: list[bool] = []

    def interrupting(obs: pmsgp.Observation) -> pmsgp.ImageGrasp | None:
        if not sent:
            sent.append(True)
            os.kill(os.getpid(), signal.SIGINT)
        return deepest_point(obs)

    try:
        # Twelve trials: on a loaded machine the two running when the interrupt is seen, and a few
        # more, may finish first; what matters is that not all of them start.
        with pytest.raises(KeyboardInterrupt):
            pmsgp.run(scene, interrupting, trials=12, out=tmp_path, renderer="cpu")
        written = sorted((tmp_path / "trials").glob("trial-*.json"))
        assert 1 <= len(written) < 12
        m = pmsgp.run(scene, interrupting, trials=12, out=tmp_path, renderer="cpu", resume=True)
        assert m["resumed"] == len(written) and m["trials"] == 12
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_python_policy_gives_the_same_rows_on_one_thread_as_on_two(tmp_path: Path) -> None:
    """Trials run in parallel (the interpreter let go during physics and rendering); the rows do
    not depend on how many threads ran them. The thread count is the process's, so each run is
    its own process."""
    script = (
        "import sys, numpy as np, pmsgp\n"
        "def deepest(obs):\n"
        "    v = obs.render()\n"
        "    d = np.where(v.depth > 0, v.depth, np.inf)\n"
        "    y, x = np.unravel_index(np.argmin(d), d.shape)\n"
        "    return pmsgp.ImageGrasp(float(x), float(y), 80.0, 0.0)\n"
        "pmsgp.run(pmsgp.Scene('scenes/mid-clutter.toml', seed=3, objects=4), deepest, trials=3,"
        " out=sys.argv[1], renderer='cpu')\n"
    )
    import os
    import sys

    for n in (1, 2):
        env = dict(os.environ, RAYON_NUM_THREADS=str(n))
        subprocess.run([sys.executable, "-c", script, str(tmp_path / str(n))], cwd=ROOT, env=env, check=True)
    assert len(rows(tmp_path / "1")) >= 12
    assert rows(tmp_path / "1") == rows(tmp_path / "2")
