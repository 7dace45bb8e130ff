"""The Gymnasium-style environment: reset's pile is run's trial, steps clear it."""

from __future__ import annotations

import numpy as np

import pmsgp
from pmsgp.env import ClutterEnv


def test_reset_builds_the_pile_of_runs_trial() -> None:
    env = ClutterEnv("scenes/mid-clutter.toml", objects=4, renderer="cpu")
    view, info = env.reset(seed=3, options={"trial": 1})
    assert info["seed"] == pmsgp.trial_seed(3, 1)
    assert info["ids"] == [1, 2, 3, 4] and info["attempt_cap"] == 4 * 4 + 10
    again, _ = ClutterEnv("scenes/mid-clutter.toml", objects=4, renderer="cpu").reset(seed=3, options={"trial": 1})
    np.testing.assert_array_equal(view.depth, again.depth)
    other, _ = env.reset(seed=3, options={"trial": 0})
    assert not np.array_equal(view.depth, other.depth)


def test_steps_end_in_termination_or_truncation() -> None:
    env = ClutterEnv("scenes/mid-clutter.toml", objects=2, renderer="cpu")
    view, info = env.reset(seed=0)
    done, steps, rewards = False, 0, 0.0
    while not done:
        h, w = view.depth.shape
        depth = np.where(view.depth > 0, view.depth, np.inf)
        y, x = np.unravel_index(np.argmin(depth), depth.shape)
        view, reward, terminated, truncated, step_info = env.step(pmsgp.ImageGrasp(float(x), float(y), 80.0, 0.0))
        assert reward == float(step_info["outcome"].success)
        rewards += reward
        steps += 1
        done = terminated or truncated
        assert steps <= info["attempt_cap"]
    assert terminated == (env.pile is not None and env.pile.ids == [])
    assert rewards <= 2
