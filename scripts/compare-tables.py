#!/usr/bin/env python3
"""Before/after of two reproductions' tables.csv (pmsgp reproduce): a Markdown table with a row
per (table, scene, policy row), the pooled paper GSR (objects / (objects + failures)) of each
and the change, the failures by cause of each, and whether the paper's orderings hold: for
every table and scene, the rows ranked by GSR before and after.

Usage: compare-tables.py BEFORE.csv AFTER.csv   (e.g. `git show REV:results/reference/tables.csv`)
Standard library only.
"""

import csv
import sys
from collections import OrderedDict

CAUSES = ["no_grasp", "empty", "slipped", "collision", "wrong_object", "unreachable", "physics_error"]


def pooled(path):
    rows = OrderedDict()
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            key = (r["table"], r["scene"], r["id"])
            agg = rows.setdefault(key, {"label": r["label"], "objects": 0, "failures": 0, "trials": 0,
                                         **{c: 0 for c in CAUSES}})
            agg["objects"] += int(r["objects"])
            agg["failures"] += int(r["failures"])
            agg["trials"] += 1
            for c in CAUSES:
                agg[c] += int(r.get(c) or 0)
    return rows


def gsr(a):
    n = a["objects"] + a["failures"]
    return 100.0 * a["objects"] / n if n else float("nan")


def causes(a):
    return ", ".join(f"{c} {a[c]}" for c in CAUSES if a[c]) or "none"


def main(before_path, after_path):
    before, after = pooled(before_path), pooled(after_path)
    print("| table | scene | row | GSR before % | GSR after % | change | failures before | failures after |")
    print("| --- | --- | --- | ---: | ---: | ---: | --- | --- |")
    for key in list(after) + [k for k in before if k not in after]:
        b, a = before.get(key), after.get(key)
        gb = f"{gsr(b):.1f}" if b else "not run"
        ga = f"{gsr(a):.1f}" if a else "not run"
        change = f"{gsr(a) - gsr(b):+.1f}" if a and b else ""
        label = (a or b)["label"]
        print(f"| {key[0]} | {key[1]} | {label} | {gb} | {ga} | {change} | "
              f"{causes(b) if b else ''} | {causes(a) if a else ''} |")
    print()
    print("Orderings (rows by GSR, best first):")
    print()
    groups = OrderedDict()
    for key in after:
        groups.setdefault(key[:2], []).append(key)
    for (table, scene), keys in groups.items():
        rank = lambda d: " > ".join(k[2] for k in sorted((k for k in keys if k in d), key=lambda k: -gsr(d[k])))
        same = rank(before) == rank(after)
        print(f"- Table {table}, {scene}: before {rank(before) or '-'}; after {rank(after)}"
              f"{'' if same else ' (changed)'}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
