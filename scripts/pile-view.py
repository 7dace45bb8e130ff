#!/usr/bin/env python3
"""Share of a settled pile's objects outside the camera's home view (issue 27, part 3).

Usage: scripts/pile-view.py DIR...  where each DIR holds a `pmsgp pile` output (pile.json and
scene.toml). An object is outside when its centre does not project into the home image, the
test the protocol uses to put objects back (trial::protocol::strays). Prints one row per scene:
piles, objects, outside, share.
"""
import json
import sys
import tomllib
from collections import defaultdict
from pathlib import Path


def outside(pile_dir: Path) -> tuple[str, int, int]:
    pile = json.loads((pile_dir / "pile.json").read_text())
    scene = tomllib.loads((pile_dir / "scene.toml").read_text())
    cam = scene.get("camera", {})
    fx, fy = cam.get("fx", 645.0), cam.get("fy", 645.0)
    cx, cy = cam.get("cx", 640.0), cam.get("cy", 360.0)
    w, h = cam.get("width", 1280), cam.get("height", 720)
    hx, hy, hz = cam.get("home", [0.0, 0.0, 0.40])
    out = 0
    for o in pile["objects"]:
        x, y, z = o["translation"]
        d = hz - z
        # Looking straight down: image x is world x, image y is world -y (camera::looking_down).
        u = cx + fx * (x - hx) / d
        v = cy - fy * (y - hy) / d
        if d <= 0 or not (0 <= u <= w and 0 <= v <= h):
            out += 1
    return pile["scene"], len(pile["objects"]), out


def main() -> int:
    rows = defaultdict(lambda: [0, 0, 0])
    for arg in sys.argv[1:]:
        name, n, out = outside(Path(arg))
        r = rows[name]
        r[0] += 1
        r[1] += n
        r[2] += out
    print("| scene | piles | objects | outside the home view | share |")
    print("|---|---|---|---|---|")
    for name, (piles, n, out) in sorted(rows.items()):
        print(f"| {name} | {piles} | {n} | {out} | {100.0 * out / max(n, 1):.1f} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
