"""A policy in a few lines of numpy, run by the paper's protocol beside the built-in PMSGP.

Run from the repository root after `pip install .`:
    python python/examples/numpy_policy.py [OUT]
"""

from __future__ import annotations

import sys

import numpy as np

import pmsgp


def highest_point(obs: pmsgp.Observation) -> pmsgp.ImageGrasp | None:
    """Close across the point nearest the camera (the top of the pile), along the image x axis."""
    view = obs.render()
    depth = np.where(view.depth > 0, view.depth, np.inf)
    y, x = np.unravel_index(np.argmin(depth), depth.shape)
    return pmsgp.ImageGrasp(float(x), float(y), width=80.0, angle=0.0)


def main(out: str = "out/python-example") -> None:
    scene = pmsgp.Scene("scenes/mid-clutter.toml", seed=0, objects=6)
    for policy in [pmsgp.Policy(highest_point, name="highest-point"), "pmsgp"]:
        m = pmsgp.run(scene, policy, trials=1, out=f"{out}/{m_name(policy)}", renderer="cpu")
        gsr = m["gsr_paper"]
        print(f"{m['policy']:>14}: GSR {gsr['value']:.1%} ({gsr['k']}/{gsr['n']}), files in {m['out']}")


def m_name(policy: pmsgp.Policy | str) -> str:
    return policy if isinstance(policy, str) else policy.name


if __name__ == "__main__":
    main(*sys.argv[1:])
