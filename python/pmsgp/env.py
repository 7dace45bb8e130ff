"""A thin Gymnasium-style environment over :class:`pmsgp.Pile`: one episode clears one pile.

``reset(seed=s, options={"trial": t})`` builds the pile of trial ``t`` (default 0) of a run of
the scene at experiment seed ``s``: the same pile, sensor noise and calibration as
``pmsgp.run``'s trial ``t``. The observation is the home view (:class:`pmsgp.View`); an action
is an :class:`pmsgp.ImageGrasp` in it. ``step`` executes it, takes away what came up, settles
the pile and puts strays back as the protocol does; the reward is 1 for a success, else 0. The
episode terminates when the table is clear and is truncated at the protocol's attempt cap.
The protocol's manual removals (after repeated failures) are left to the caller; ``pmsgp.run``
applies the whole protocol. It follows Gymnasium's API without depending on it.
"""

from __future__ import annotations

import os
from typing import Any, Optional, Union

from ._pmsgp import ImageGrasp, Pile, Scene, View

PathLike = Union[str, "os.PathLike[str]"]


class ClutterEnv:
    def __init__(
        self,
        scene: PathLike,
        *,
        objects: Optional[int] = None,
        mesh_dir: Optional[PathLike] = None,
        renderer: str = "auto",
        exact_depth: bool = False,
    ) -> None:
        self._scene = (scene, objects, mesh_dir)
        self._renderer = renderer
        self._exact = exact_depth
        self.pile: Optional[Pile] = None
        self._view: Optional[View] = None
        self._steps = 0

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None) -> tuple[View, dict[str, Any]]:
        path, objects, mesh_dir = self._scene
        scene = Scene(path, seed=seed, objects=objects, mesh_dir=mesh_dir)
        trial = int((options or {}).get("trial", 0))
        self.pile = Pile(scene, trial=trial, renderer=self._renderer)
        self._steps = 0
        self._view = self.pile.observe(exact=self._exact)
        return self._view, {"seed": self.pile.seed, "ids": self.pile.ids, "attempt_cap": self.pile.attempt_cap}

    def step(self, action: ImageGrasp) -> tuple[View, float, bool, bool, dict[str, Any]]:
        if self.pile is None or self._view is None:
            raise RuntimeError("ClutterEnv.step before reset")
        outcome = self.pile.execute(action, self._view)
        self._steps += 1
        terminated = not self.pile.ids
        truncated = not terminated and self._steps >= self.pile.attempt_cap
        self._view = self.pile.observe(exact=self._exact)
        return self._view, float(outcome.success), terminated, truncated, {"outcome": outcome}
