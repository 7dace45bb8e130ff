#!/usr/bin/env python3
"""Side by side on one machine: building and settling a pile of 50 random-shaped URDF objects
in PyBullet (what VGN and GIGA use) and with `pmsgp pile --mesh-dir`, cold (an empty store of
decompositions), warm (the store full) and with no store.

The objects are PyBullet's own `pybullet_data/random_urdfs/000..049` (each an OBJ of a few
convex parts). PyBullet loads each OBJ part as a convex hull; pmsgp reads the mesh, and
decomposes it with VHACD when it is not convex (the cost the store keeps off a warm run). pmsgp
draws its 50 objects from the folder with replacement (seeded), so a cold run decomposes the
distinct files it drew; PyBullet loads the 50 files once each.

    python3 -m venv .venv-bench && .venv-bench/bin/pip install pybullet==3.2.7
    .venv-bench/bin/python scripts/bench-pybullet.py [--repeats 3] [--out out/bench-pybullet]

Prints a Markdown table of medians (seconds) and writes it with the raw timings as JSON in
--out. Timings are wall clock: run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import json
import random
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def copy_objects(count: int, dest: Path) -> Path:
    import pybullet_data

    src = Path(pybullet_data.getDataPath()) / "random_urdfs"
    dest.mkdir(parents=True, exist_ok=True)
    for k in range(count):
        for f in (src / f"{k:03d}").iterdir():
            shutil.copy(f, dest / f.name)
    return dest


def pybullet_pile(folder: Path, count: int, seed: int) -> dict[str, float]:
    """Loads `count` URDFs over a 0.3 m square, drops them and steps until every body is slower
    than 1 cm/s and 0.1 rad/s (or 10 s simulated), as a clutter benchmark builds its pile."""
    import pybullet as p
    import pybullet_data

    rng = random.Random(seed)
    cid = p.connect(p.DIRECT)
    try:
        p.setAdditionalSearchPath(pybullet_data.getDataPath())
        p.setGravity(0, 0, -9.81)
        p.loadURDF("plane.urdf")
        t0 = time.perf_counter()
        bodies = [
            p.loadURDF(
                str(folder / f"{k:03d}.urdf"),
                [rng.uniform(-0.15, 0.15), rng.uniform(-0.15, 0.15), 0.1 + 0.03 * k],
                p.getQuaternionFromEuler([rng.uniform(0, 6.28) for _ in range(3)]),
            )
            for k in range(count)
        ]
        t1 = time.perf_counter()
        steps = 0
        while steps < 2400:
            p.stepSimulation()
            steps += 1
            if steps % 24 == 0:
                still = all(
                    max(abs(c) for c in v) < 0.01 and max(abs(c) for c in w) < 0.1
                    for v, w in (p.getBaseVelocity(b) for b in bodies)
                )
                if still:
                    break
        t2 = time.perf_counter()
    finally:
        p.disconnect(cid)
    return {"load_s": t1 - t0, "settle_s": t2 - t1, "total_s": t2 - t0, "steps": steps}


def pmsgp_pile(binary: Path, folder: Path, count: int, out: Path, cache: list[str]) -> float:
    cmd = [
        str(binary), "pile", "--scene", str(REPO / "scenes/high-clutter-household.toml"),
        "--mesh-dir", str(folder), "--objects", str(count), "--out", str(out), *cache,
    ]  # fmt: skip
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    t1 = time.perf_counter()
    if done.returncode != 0:
        sys.exit(f"bench-pybullet: {' '.join(cmd)} failed: {done.stderr.strip()}")
    return t1 - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--pmsgp", type=Path, default=REPO / "target/release/pmsgp")
    ap.add_argument("--out", type=Path, default=REPO / "out/bench-pybullet")
    a = ap.parse_args()
    if not a.pmsgp.is_file():
        sys.exit(f"bench-pybullet: {a.pmsgp} not found: cargo build --release")
    a.out.mkdir(parents=True, exist_ok=True)
    folder = copy_objects(a.objects, a.out / "objects")
    times: dict[str, list[float]] = {"pybullet": [], "pybullet_load": [], "cold": [], "warm": [], "no_store": []}
    steps: list[int] = []
    warm_store = a.out / "store"
    shutil.rmtree(warm_store, ignore_errors=True)
    pmsgp_pile(a.pmsgp, folder, a.objects, a.out / "pile", ["--cache-dir", str(warm_store)])
    for r in range(a.repeats):
        pb = pybullet_pile(folder, a.objects, seed=r)
        times["pybullet"].append(pb["total_s"])
        times["pybullet_load"].append(pb["load_s"])
        steps.append(int(pb["steps"]))
        with tempfile.TemporaryDirectory() as cold:
            times["cold"].append(pmsgp_pile(a.pmsgp, folder, a.objects, a.out / "pile", ["--cache-dir", cold]))
        times["warm"].append(pmsgp_pile(a.pmsgp, folder, a.objects, a.out / "pile", ["--cache-dir", str(warm_store)]))
        times["no_store"].append(pmsgp_pile(a.pmsgp, folder, a.objects, a.out / "pile", ["--no-cache"]))
    med = {k: statistics.median(v) for k, v in times.items()}
    rows = [
        ("PyBullet 3.2.7: load the URDFs, drop, settle", med["pybullet"]),
        ("  of which loading", med["pybullet_load"]),
        ("pmsgp pile, warm store", med["warm"]),
        ("pmsgp pile, cold store (decomposes and stores)", med["cold"]),
        ("pmsgp pile, no store (--no-cache)", med["no_store"]),
    ]
    table = "| what | median wall s |\n| --- | ---: |\n" + "".join(f"| {w} | {t:.2f} |\n" for w, t in rows)
    table += f"\nPyBullet stepped {statistics.median(steps):.0f} times at 240 Hz (at most 2400) to settle.\n"
    table += f"warm / PyBullet: {med['warm'] / med['pybullet']:.2f}; cold / PyBullet: {med['cold'] / med['pybullet']:.2f} ({a.repeats} repeats, {a.objects} objects)\n"
    print(table)
    (a.out / "bench.json").write_text(json.dumps({"median_s": med, "runs_s": times, "pybullet_steps": steps, "table": table}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
