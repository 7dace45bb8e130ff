#!/usr/bin/env python3
"""Copies a small, fixed part of a dataset's split into a folder of its own, as a dataset that
`pmsgp accuracy` and pmsgp_train read unchanged: the committed Table I test split
(assets/datasets/table-1-test) is the first IMAGES images, in id order, of the training dataset's
`test` split that have a positive rectangle (the images Acc scores).

    scripts/test-split.py --dataset out/dataset --out assets/datasets/table-1-test --images 40

The folder gets the images' files, manifest.csv (the source's header and rows), the source's
dataset.json (the request that made the images) and subset.json: the source manifest's sha256,
the split, the rule and the ids, so the subset can be checked against its source. Written into a
temporary folder beside --out and renamed, so an interrupted copy leaves nothing half-made.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import shutil
import sys
from pathlib import Path

SUFFIXES = ("_RGB.png", "_perfect_depth.tiff", "_stereo_depth.tiff", "_mask.png", "_grasps.txt")
# Written by datasets that leave untried objects out of the loss (issue 28), absent from older ones.
OPTIONAL = ("_ignore.png",)


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dataset", required=True, type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--images", required=True, type=int)
    p.add_argument("--split", default="test")
    a = p.parse_args(argv)
    manifest = a.dataset / "manifest.csv"
    try:
        with open(manifest, newline="") as f:
            reader = csv.DictReader(f)
            header = reader.fieldnames or []
            rows = sorted(reader, key=lambda r: r["id"])
    except OSError as e:
        print(f"{manifest}: {e.strerror}", file=sys.stderr)
        return 2
    chosen = [r for r in rows if r["split"] == a.split and int(r["positives"]) > 0][: a.images]
    if len(chosen) < a.images:
        print(f"{manifest}: only {len(chosen)} `{a.split}` images with a positive rectangle, {a.images} asked", file=sys.stderr)
        return 2
    tmp = a.out.with_name(a.out.name + ".part")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for r in chosen:
        (tmp / r["group"]).mkdir(exist_ok=True)
        for s in SUFFIXES + OPTIONAL:
            src = a.dataset / r["group"] / (r["id"] + s)
            if s in SUFFIXES or src.is_file():
                shutil.copyfile(src, tmp / r["group"] / (r["id"] + s))
    with open(tmp / "manifest.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=header, lineterminator="\n")
        w.writeheader()
        w.writerows(chosen)
    shutil.copyfile(a.dataset / "dataset.json", tmp / "dataset.json")
    subset = {
        "source_manifest_sha256": sha256(manifest),
        "split": a.split,
        "rule": f"the first {a.images} images of the split, in id order, with at least one positive rectangle",
        "ids": [r["id"] for r in chosen],
    }
    (tmp / "subset.json").write_text(json.dumps(subset, indent=2) + "\n")
    if a.out.exists():
        shutil.rmtree(a.out)
    os.replace(tmp, a.out)
    print(f"{a.out}: {len(chosen)} images of the `{a.split}` split of {a.dataset}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
