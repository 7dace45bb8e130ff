"""A training run's record for git, so a training that spans sessions survives machines whose
files do not outlive a session (the dataset comes back from its label record; the run from
this one).

    python -m pmsgp_train.record save --run RUNS/ARCH --to RECORD/ARCH [--max-mb 20]
    python -m pmsgp_train.record restore --from RECORD/ARCH --run RUNS/ARCH

`save` keeps log.csv, recipe.json and curve.svg; best.pt without its optimiser state (what
export and accuracy read: the weights, arch, recipe and epoch) where those weights are at most
`max_mb` (not SE-ResUNet's 65 MB); and checkpoint.pt whole, so
that a resumed run continues exactly, when it is at most `max_mb` (GG-CNN's 0.8 MB, the
16-channel GR-ConvNet's 6 MB; not FCG-Net's 24 MB nor SE-ResUNet's 196 MB, whose records then
say that a new machine starts them again: the repository keeps no file over 20 MB, and a
resumable state is the weights and Adam's two moments, which no smaller form keeps exact), and likewise partial.pt, the epoch in progress (train.py),
so a new machine carries on within the epoch the last one was cut in. Every file is written whole under a temporary name and
renamed, and the record's RECORD.json lists what it holds. `restore` copies a record into a run
folder that has no checkpoint (it never overwrites a run in progress).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from pathlib import Path
from typing import Any, Sequence

import torch

PLAIN = ("log.csv", "recipe.json", "curve.svg")


def _write_atomic(src: Path | None, dest: Path, obj: Any = None) -> None:
    tmp = dest.with_name(dest.name + ".tmp")
    if src is not None:
        shutil.copyfile(src, tmp)
    else:
        with open(tmp, "wb") as f:
            torch.save(obj, f)
    os.replace(tmp, dest)


def save(run: Path, to: Path, max_mb: float = 20.0) -> dict[str, Any]:
    """Copies the record of the run in `run` into `to`; returns what RECORD.json says."""
    run, to = Path(run), Path(to)
    if not (run / "checkpoint.pt").is_file() and not (run / "partial.pt").is_file():
        raise FileNotFoundError(f"{run / 'checkpoint.pt'}: no training run to save")
    to.mkdir(parents=True, exist_ok=True)
    kept = []
    for name in PLAIN:
        if (run / name).is_file():
            _write_atomic(run / name, to / name)
            kept.append(name)
    if (run / "best.pt").is_file():
        best = torch.load(run / "best.pt", map_location="cpu", weights_only=False)
        best.pop("optimizer", None)
        # The weights alone are over the limit for SE-ResUNet (16.3 M parameters, 65 MB): its
        # best epoch reaches git as its exported model (assets/models, float16), not here.
        weights_mb = sum(t.numel() * t.element_size() for t in best["model"].values()) / 1e6
        if weights_mb <= max_mb:
            _write_atomic(None, to / "best.pt", best)
            kept.append("best.pt")
        elif (to / "best.pt").exists():
            (to / "best.pt").unlink()
    # The whole state (checkpoint.pt, and partial.pt of the epoch in progress) or none of it.
    state = [n for n in ("checkpoint.pt", "partial.pt") if (run / n).is_file()]
    size_mb = max((run / n).stat().st_size / 1e6 for n in state)
    resumable = size_mb <= max_mb
    for name in ("checkpoint.pt", "partial.pt"):
        if resumable and name in state:
            _write_atomic(run / name, to / name)
            kept.append(name)
        elif (to / name).exists():
            (to / name).unlink()
    ckpt = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=False) if "checkpoint.pt" in state else {}
    part = torch.load(run / "partial.pt", map_location="cpu", weights_only=False) if "partial.pt" in state else None
    info = {
        "files": kept,
        "epochs_done": int(ckpt.get("epoch", 0)),
        "batches_into_next": int(part["batches_done"]) if part is not None and part["epoch"] == ckpt.get("epoch", 0) else 0,
        "best_epoch": ckpt.get("best_epoch"),
        "checkpoint_mb": round(size_mb, 1),
        "resumable": resumable,
        "note": (
            f"{' and '.join(state)} kept: a new machine resumes this run exactly"
            if resumable
            else f"{' and '.join(state)} ({size_mb:.0f} MB) over {max_mb:.0f} MB and not kept: a new machine starts this network again"
        ),
    }
    tmp = to / "RECORD.json.tmp"
    tmp.write_text(json.dumps(info, indent=2) + "\n")
    os.replace(tmp, to / "RECORD.json")
    return info


def restore(record: Path, run: Path) -> list[str]:
    """Copies a record into `run` (which holds no checkpoint); returns the files copied."""
    record, run = Path(record), Path(run)
    for name in ("checkpoint.pt", "partial.pt"):
        if (run / name).exists():
            raise FileExistsError(f"{run / name} exists: a run is here, nothing restored")
    info = json.loads((record / "RECORD.json").read_text())
    if not info["resumable"]:
        return []
    run.mkdir(parents=True, exist_ok=True)
    for name in info["files"]:
        _write_atomic(record / name, run / name)
    return list(info["files"])


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pmsgp_train.record", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="verb", required=True)
    s = sub.add_parser("save")
    s.add_argument("--run", required=True, type=Path)
    s.add_argument("--to", required=True, type=Path)
    s.add_argument("--max-mb", type=float, default=20.0)
    r = sub.add_parser("restore")
    r.add_argument("--from", dest="record", required=True, type=Path)
    r.add_argument("--run", required=True, type=Path)
    a = p.parse_args(argv)
    try:
        if a.verb == "save":
            info = save(a.run, a.to, a.max_mb)
            print(f"{a.to}: {', '.join(info['files'])} (epoch {info['epochs_done']}; {info['note']})")
        else:
            files = restore(a.record, a.run)
            print(f"{a.run}: restored {', '.join(files) or 'nothing (the record is not resumable)'}")
    except (FileNotFoundError, FileExistsError, KeyError, json.JSONDecodeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
