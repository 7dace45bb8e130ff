#!/usr/bin/env python3
"""Where a reproduction's time went: every attempts.csv under RUN_DIR, the stages' total work
(render, plan, execution, settling after it), their shares, and the medians per attempt.

Usage: stage-times.py RUN_DIR   (e.g. out/reference-run). Standard library only.
"""

import csv
import statistics
import sys
from pathlib import Path

STAGES = ["render_ms", "plan_ms", "exec_ms", "settle_ms"]


def main(root):
    values = {s: [] for s in STAGES + ["wall_ms"]}
    for f in sorted(Path(root).rglob("attempts.csv")):
        with open(f, newline="") as fh:
            for r in csv.DictReader(fh):
                for s in values:
                    values[s].append(float(r[s] or 0))
    n = len(values["wall_ms"])
    if n == 0:
        sys.exit(f"no attempts.csv under {root}")
    work = sum(sum(values[s]) for s in STAGES)
    print(f"{n} attempts, {work / 1000:.0f} s of attempt work")
    for s in STAGES:
        total = sum(values[s])
        print(f"- {s[:-3]}: {total / 1000:.0f} s ({100 * total / work:.0f} %), median {statistics.median(values[s]):.1f} ms")
    print(f"- whole attempt: median {statistics.median(values['wall_ms']):.1f} ms")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
