"""Trains one of the five networks on the dataset's train split, validating on its test split.

    python -m pmsgp_train.train --arch NAME --dataset DIR [--dataset DIR ...] --out DIR [--recipe paper|cpu]
        [--epochs N] [--batches-per-epoch N] [--batch-size N] [--images N] [--val-images N]
        [--channels C] [--precision fp32|bf16] [--channels-last]
        [--depth stereo|perfect] [--background keep|white] [--device cpu|cuda] [--seed S]
        [--workers N] [--threads N] [--resume] [--partial-seconds S] [--init CHECKPOINT]

Several `--dataset`s are trained on together: their train splits pooled (validation held out of
the pool), each image read from its own folder. `--init` starts the weights from another run's
checkpoint of the same network (fine-tuning, e.g. on a dataset grown since; named on the card).

Recipes: `paper` is the public code's defaults (Adam lr 1e-3, batch 8, 50 epochs of 1000
batches, rotation and zoom augmentation); `cpu` is the same with fewer samples (README table),
never a changed architecture. Flags override the recipe's values.

Reproducibility without global RNG state: the initial weights come from `seed`; the image
order of epoch e from (seed, e); each sample's augmentation from (seed, e, position in the
epoch); head dropout from a generator seeded with (seed, e). So the state to resume from is
(model, optimiser, epochs done), and a resumed run repeats a straight run exactly. Within an
epoch, partial.pt (every `--partial-seconds`, default 120, of training) adds the batches done,
their summed loss and the dropout generator's state, so an interrupted run loses at most that
much, not the epoch (FCG-Net's epoch is about 2 CPU-hours here): a run resumed from it repeats
a straight run exactly too.

Outputs in OUT: checkpoint.pt (after every epoch, written then renamed), best.pt (the best
validation so far, by `selection_key`), log.csv (epoch, train_loss, val_loss, val_acc, val_mga,
seconds, val_plan; val_mga: the share of aligned validation views whose top grasp at the
planner's 0.3 survives MGA, `planner`; val_plan: the share of validation views whose planner top
grasp is a correct grasp and, on an aligned view, survives MGA), curve.svg (the
learning curve, redrawn after every epoch), recipe.json. `--patience N` stops once N epochs
pass without a better validation: neither a better `selection_key` nor a lower validation loss
(`stalled_for`).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import fcntl
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset
from tqdm import tqdm

from . import models, planner
from .data import DatasetError, GraspDataset, ManifestRow, draw_augment, manifest_sha256, read_manifest, rows_of_split
from .curves import logged_rates, rate_changes, rate_text, write_curve
from .metric import evaluate_maps, summarise

CHECKPOINT_FORMAT = 2
# val_plan and lr came last, after runs had logs: an old log's rows have no such columns (an
# epoch without lr ran at the recipe's).
LOG_COLUMNS = ("epoch", "train_loss", "val_loss", "val_acc", "val_mga", "seconds", "val_plan", "lr")

# Stream tags keep the seeds of the different random draws apart.
_SUBSET, _ORDER, _AUGMENT, _DROPOUT, _VAL_SUBSET = 0, 1, 2, 3, 4


@dataclass(frozen=True)
class Recipe:
    """Everything that decides the trained weights (device and thread count aside)."""

    arch: str
    epochs: int
    batches_per_epoch: int
    batch_size: int
    lr: float
    augment: bool
    images: int | None  # training images used (a seeded subset); None = the whole train split
    val_images: int | None  # validation images; None = a tenth of the train split (or the whole test split)
    validation: str  # "train": held out of the train split (default); "test": the test split, as the public code
    depth: str
    background: str
    seed: int
    dropout: float  # head dropout during training (0 for the GG-CNNs)
    # CPU levers (scripts/train/README.md, "The training step on these 2 cores"): the channel
    # size of a network whose public code takes one (None: its default, 32 for GR-ConvNet),
    # bf16 autocast of the forward pass ("fp32" or "bf16"; the loss and the weights stay fp32),
    # and channels-last activations. Each changes the numbers an epoch computes, so each is part
    # of the recipe and named on the model card.
    channels: int | None = None
    # The side the network runs at inside the 224 contract (models.Downscaled): None, the
    # published 224, or 112, the input average-pooled 2x2 and the maps upsampled back.
    input_size: int | None = None
    precision: str = "fp32"
    channels_last: bool = False
    # Where the angle and width maps are taught (models.loss_fn): "all" pixels, as the public
    # code, or only inside the positive "grasps". A checkpoint written before the field existed
    # was trained with "all".
    regression: str = "all"
    # Learning-rate cuts at a plateau (ReduceLROnPlateau with the stop rule's patience): where
    # `--patience` would stop the run, the rate is multiplied by `lr_cut_factor` instead, up to
    # `lr_cuts` times, and the run stops at the plateau after the last cut. The public code keeps
    # Adam's 1e-3 throughout (0 cuts). A cut comes only where the run would otherwise have
    # stopped, so more cuts on a run continue it as a straight run with them would have gone.
    lr_cuts: int = 0
    lr_cut_factor: float = 0.1
    # The checkpoint the weights started from (another run's best.pt or checkpoint.pt of the same
    # network and channels), with its epoch; None: initialised from `seed`.
    init: str | None = None
    init_epoch: int | None = None


RECIPES: dict[str, dict[str, Any]] = {
    # The public code's defaults (ggcnn train_ggcnn.py, robotic-grasping train_network.py).
    "paper": dict(epochs=50, batches_per_epoch=1000, batch_size=8, lr=1e-3, augment=True, images=None, val_images=None, validation="train"),
    # A fifth of the paper's samples (80,000) and a 200-image validation: about an hour for the
    # GG-CNNs on 2 CPU cores (README table). Same optimiser, batch and augmentation.
    "cpu": dict(epochs=20, batches_per_epoch=500, batch_size=8, lr=1e-3, augment=True, images=None, val_images=200, validation="train"),
}

PRECISIONS = ("fp32", "bf16")

# Fields that may change between a run and its resumption: they do not change what an epoch
# computes, only how many epochs there are (fewer cuts than the log shows are refused).
_RESUMABLE_CHANGES = {"epochs", "lr_cuts"}


def cpu_has_bf16() -> bool:
    """Whether this CPU computes bf16 natively (avx512_bf16 or AMX tiles), where bf16 autocast
    can pay; elsewhere it is emulated and several times slower than fp32."""
    probes = ("_is_avx512_bf16_supported", "_is_amx_tile_supported")
    return any(bool(getattr(torch.cpu, p, lambda: False)()) for p in probes)


def _seed(*parts: int) -> np.random.Generator:
    return np.random.default_rng([int(p) for p in parts])


def _torch_seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(2, np.uint64)[0] >> 1)


def subset(n: int, k: int | None, seed: int, stream: int) -> list[int]:
    """A seeded subset of k of range(n) in ascending order (all of them for None)."""
    if k is None or k >= n:
        return list(range(n))
    return sorted(int(i) for i in _seed(seed, stream).choice(n, size=k, replace=False))


def split_rows(rows: Sequence[ManifestRow], recipe: Recipe) -> tuple[list[ManifestRow], list[ManifestRow]]:
    """(training, validation) images. Validation is held out of the train split by default, so
    that choosing best.pt by it leaves the test split unseen and its Acc unbiased; the public
    code validates (and keeps its best model) on the test split, `validation="test"`. Every
    image is its own pile, so images held out are scenes held out. The training images are then
    a seeded subset of what is left (`images`)."""
    train = rows_of_split(rows, "train")
    if recipe.validation == "test":
        val = rows_of_split(rows, "test")
        val = [val[i] for i in subset(len(val), recipe.val_images, recipe.seed, _VAL_SUBSET)]
    elif recipe.validation == "train":
        k = recipe.val_images if recipe.val_images is not None else len(train) // 10
        held = set(subset(len(train), min(k, max(len(train) - 1, 0)), recipe.seed, _VAL_SUBSET))
        val = [r for i, r in enumerate(train) if i in held]
        train = [r for i, r in enumerate(train) if i not in held]
    else:
        raise ValueError(f"validation {recipe.validation!r}: train or test")
    train = [train[i] for i in subset(len(train), recipe.images, recipe.seed, _SUBSET)]
    return train, val


def epoch_order(n: int, samples: int, seed: int, epoch: int) -> np.ndarray:
    """Image indices for one epoch: shuffled passes over the images, as many as needed (the
    public loop restarts its shuffled loader until it has run batches_per_epoch batches)."""
    rng = _seed(seed, _ORDER, epoch)
    passes = [rng.permutation(n) for _ in range(math.ceil(samples / max(n, 1)))]
    return np.concatenate(passes)[:samples]


class EpochSamples(Dataset):
    """Sample `i` of an epoch: image order[i], augmented from (seed, epoch, i)."""

    def __init__(
        self, data: GraspDataset, order: np.ndarray, seed: int, epoch: int, augment: bool, offset: int = 0
    ) -> None:
        # `offset`: the samples of the epoch already trained on (a run resumed within it).
        self.data, self.order, self.seed, self.epoch, self.augment = data, order, seed, epoch, augment
        self.offset = offset

    def __len__(self) -> int:
        return len(self.order) - self.offset

    def __getitem__(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        j = i + self.offset
        aug = draw_augment(_seed(self.seed, _AUGMENT, self.epoch, j)) if self.augment else None
        s = self.data.sample(int(self.order[j]), aug)
        return s.x, s.y


def _collate(batch: list[tuple[np.ndarray, np.ndarray]]) -> tuple[torch.Tensor, torch.Tensor]:
    return torch.from_numpy(np.stack([b[0] for b in batch])), torch.from_numpy(np.stack([b[1] for b in batch]))


def train_epoch(
    model: torch.nn.Module,
    optimiser: torch.optim.Optimizer,
    recipe: Recipe,
    data: GraspDataset,
    epoch: int,
    device: torch.device,
    workers: int = 0,
    progress: bool = True,
    resumed: dict[str, Any] | None = None,
    on_batch: Callable[[int, float, torch.Generator], None] | None = None,
) -> float:
    """One epoch of batches_per_epoch batches; returns the mean training loss. `resumed` (a
    partial.pt's batches_done, loss_total and dropout_rng) carries on an epoch where it was cut;
    `on_batch(batches done, their summed loss, dropout generator)` follows every step."""
    spec = models.ARCHS[recipe.arch]
    order = epoch_order(len(data), recipe.batches_per_epoch * recipe.batch_size, recipe.seed, epoch)
    done = int(resumed["batches_done"]) if resumed else 0
    loader = DataLoader(
        EpochSamples(data, order, recipe.seed, epoch, recipe.augment, offset=done * recipe.batch_size),
        batch_size=recipe.batch_size,
        shuffle=False,
        num_workers=workers,
        collate_fn=_collate,
    )
    gen = torch.Generator(device=device).manual_seed(_torch_seed(recipe.seed, _DROPOUT, epoch))
    if resumed:
        gen.set_state(resumed["dropout_rng"])
    models.set_dropout_generator(model, gen)
    model.train()
    total, count = (float(resumed["loss_total"]), done) if resumed else (0.0, 0)
    bar = tqdm(loader, total=len(loader), desc=f"epoch {epoch + 1}/{recipe.epochs}", disable=None if progress else True)
    layout = torch.channels_last if recipe.channels_last else torch.contiguous_format
    for x, y in bar:
        x, y = x.to(device, memory_format=layout), y.to(device)
        with torch.autocast(device.type, dtype=torch.bfloat16, enabled=recipe.precision == "bf16"):
            out = model(x)
        loss = models.loss_fn(spec.loss, tuple(o.float() for o in out), y, recipe.regression)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        total += float(loss.item())
        count += 1
        bar.set_postfix(loss=f"{total / count:.4f}")
        if on_batch is not None:
            on_batch(count, total, gen)
    models.set_dropout_generator(model, None)
    return total / max(count, 1)


@dataclass(frozen=True)
class Validation:
    """One validation pass on un-augmented images. `acc` leaves out images with no ground
    truth; `mga` is over the aligned views with ground truth; `plan` over every image with
    ground truth: its planner top grasp (`planner.top_grasp`, the 0.3 threshold) is a correct
    grasp and, on an aligned view, survives MGA, which is what a policy needs of the network (the
    quality-argmax baselines take that grasp on the home view, PMSGP on the aligned view after
    MGA). NaN where there is no such image."""

    loss: float
    acc: float
    mga: float
    plan: float


@torch.no_grad()
def validate(
    model: torch.nn.Module, recipe: Recipe, data: GraspDataset, device: torch.device, batch_size: int = 8
) -> Validation:
    spec = models.ARCHS[recipe.arch]
    model.eval()
    results, loss_sum = [], 0.0
    survived, aligned, planned, truths = 0, 0, 0, 0
    for start in range(0, len(data), batch_size):
        raws = [data.raw(i) for i in range(start, min(start + batch_size, len(data)))]
        samples = [data.sample_of(r) for r in raws]
        x = torch.from_numpy(np.stack([s.x for s in samples])).to(device)
        y = torch.from_numpy(np.stack([s.y for s in samples])).to(device)
        out = model(x)
        loss_sum += float(models.loss_fn(spec.loss, out, y, recipe.regression).item()) * len(samples)
        maps = [o[:, 0].float().cpu().numpy() for o in out]
        for j, s in enumerate(samples):
            results.append(evaluate_maps(tuple(m[j] for m in maps), s.grasps, s.id))  # type: ignore[arg-type]
            if not s.grasps:
                continue
            truths += 1
            g = planner.top_grasp(*(m[j] for m in maps))
            right = g is not None and planner.is_right(g, s.grasps)
            if data.rows[start + j].fields.get("view") == "aligned":
                aligned += 1
                kept = g is not None and planner.survives_mga(g, data.mask(start + j), raws[j].depth)
                survived += kept
                right = right and kept
            planned += right
    nan = float("nan")
    return Validation(
        loss=loss_sum / len(data) if len(data) else nan,
        acc=summarise(results).acc,
        mga=survived / aligned if aligned else nan,
        plan=planned / truths if truths else nan,
    )


def save_atomic(obj: Any, path: Path) -> None:
    """torch.save to a temporary file, fsync, rename: a crash leaves the old file or the new."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        torch.save(obj, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_json_atomic(obj: Any, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


def write_log(path: Path, history: Sequence[dict[str, Any]]) -> None:
    """Rewrites log.csv from the checkpoint's history, so after a resume it holds exactly the
    epochs the weights have seen, even if a crash came between a checkpoint and its log line."""
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=LOG_COLUMNS)
        w.writeheader()
        w.writerows(history)
    os.replace(tmp, path)


def append_log(path: Path, row: dict[str, Any]) -> None:
    with path.open("a", newline="") as f:
        csv.DictWriter(f, fieldnames=LOG_COLUMNS).writerow(row)


def selection_key(plan: float, acc: float, loss: float) -> tuple[float, float, float]:
    """What a checkpoint is chosen by: `val_plan` (the planner's top grasp right and, on aligned
    views, through MGA: what the policies use), then Acc, then the loss; a NaN (no validation
    truth, or an epoch logged before val_plan existed) ranks lowest.

    Why not MGA survival alone, as before: it counts about 100 aligned views and says nothing of
    whether the grasp that survives is a good one. GG-CNN's epochs 1 and 4 (2026-12-23) both had
    0.28 of them surviving, while epoch 4's Acc was 58.9 % against 37.0 % and its Table I row
    40.3 % GSR against 27.6 %."""
    nan_low = lambda v: -1.0 if math.isnan(v) else v  # noqa: E731
    return (nan_low(plan), nan_low(acc), -loss)


def _key_by(share: str) -> Callable[[dict[str, Any]], tuple[float, float, float]]:
    """`selection_key` of a log row with `share` first (NaN where the row has none)."""
    return lambda row: selection_key(float(row.get(share) or "nan"), float(row["val_acc"]), float(row["val_loss"]))


# A log row's key; and the key before val_plan existed: MGA survival, then Acc, then the loss.
row_key, _mga_key = _key_by("val_plan"), _key_by("val_mga")


def key_of_log(rows: Sequence[dict[str, Any]]) -> Callable[[dict[str, Any]], tuple[float, float, float]]:
    """The key a run's best.pt was chosen by, from its log: `row_key` once any row has val_plan,
    else the key of runs written before it (MGA survival, then Acc), so a card describes an
    older file's choice as it was made."""
    return row_key if any(r.get("val_plan") for r in rows) else _mga_key


def stalled_for(history: Sequence[dict[str, Any]]) -> int:
    """Epochs since the last one that set a new best by `selection_key` or a new lowest
    validation loss: the convergence test `--patience` applies. Why both: the key's shares count a
    few hundred validation views at most (a binomial standard error of a few points), so one
    lucky epoch could otherwise set a best that later, truly better epochs do not measure above,
    and stop the run on noise; the loss, over every validation image, keeps it going while the
    network still learns. The checkpoint kept (best.pt) is still chosen by `selection_key` alone."""
    key_fn = key_of_log(history)
    best_key: tuple[float, float, float] | None = None
    best_loss = math.inf
    last = 0
    for i, row in enumerate(history, start=1):
        loss = float(row["val_loss"])
        key = key_fn(row)
        gained = False
        if _better(key, best_key):
            best_key, gained = key, True
        if loss < best_loss:
            best_loss, gained = loss, True
        if gained:
            last = i
    return len(history) - last


def lr_cuts_done(history: Sequence[dict[str, Any]], base_lr: float) -> int:
    """How many times the logged learning rate changed (a row without one ran at `base_lr`)."""
    return len(rate_changes(history, base_lr))


def stalled_at_rate(history: Sequence[dict[str, Any]], base_lr: float) -> int:
    """`stalled_for`, counted from the first epoch at the current learning rate at the earliest:
    a cut starts the patience afresh."""
    rates = logged_rates(history, base_lr)
    at_rate = next((k for k, r in enumerate(reversed(rates)) if r != rates[-1]), len(rates))
    return min(stalled_for(history), at_rate)


def plateau_step(history: Sequence[dict[str, Any]], patience: int | None, lr: float, cuts: int) -> str:
    """What the next epoch does, from the log alone (so a resumed run decides as a straight one):
    "train" on, "cut" the rate first (a plateau with cuts left), or "stop" (converged)."""
    if patience is None or stalled_at_rate(history, lr) < patience:
        return "train"
    return "cut" if lr_cuts_done(history, lr) < cuts else "stop"


def _better(key: tuple[float, float, float], best: Sequence[float] | None) -> bool:
    return best is None or key > tuple(best)


@dataclass
class TrainResult:
    out: Path
    epochs_done: int
    history: list[dict[str, Any]]
    best_epoch: int | None


def train(
    recipe: Recipe,
    dataset: Path | Sequence[Path],
    out: Path,
    device: str = "cpu",
    resume: bool = False,
    workers: int = 0,
    progress: bool = True,
    argv: Sequence[str] | None = None,
    patience: int | None = None,
    partial_seconds: float = 120.0,
) -> TrainResult:
    """Runs (or resumes) training to `recipe.epochs` epochs, or until `patience` epochs have
    passed without a better validation (training run to convergence rather than to a budget
    chosen in advance); see the module docstring."""
    if recipe.arch not in models.ARCHS:
        raise ValueError(f"unknown arch {recipe.arch!r}; one of {', '.join(models.ARCHS)}")
    datasets = [Path(dataset).resolve()] if isinstance(dataset, (str, Path)) else [Path(d).resolve() for d in dataset]
    if not datasets:
        raise ValueError("no dataset given")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with run_lock(out):
        return _train(recipe, datasets, out, device, resume, workers, progress, argv, patience, partial_seconds)


class RunBusy(RuntimeError):
    """Another process is training into the same run folder."""


@contextlib.contextmanager
def run_lock(out: Path) -> Iterator[None]:
    """Holds `out/train.lock` (flock, released by the kernel when the process ends, even on
    kill -9) for the whole training: two processes resuming one run would write the same
    checkpoint from diverging states. `scripts/train-all.sh` tests the same lock to skip a
    network another queue is training."""
    path = out / "train.lock"
    with open(path, "a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunBusy(f"{path}: another process is training into {out}") from None
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _train(
    recipe: Recipe,
    datasets: list[Path],
    out: Path,
    device: str,
    resume: bool,
    workers: int,
    progress: bool,
    argv: Sequence[str] | None,
    patience: int | None,
    partial_seconds: float,
) -> TrainResult:
    dev = torch.device(device)
    rows = [r for d in datasets for r in read_manifest(d)]
    sha = manifest_sha256(datasets)
    dataset = datasets[0]
    name = " + ".join(d.name for d in datasets)
    train_rows, val_rows = split_rows(rows, recipe)
    if not train_rows:
        raise ValueError(f"{name}: no image in the train split")
    train_data = GraspDataset(dataset, train_rows, recipe.depth, recipe.background)  # type: ignore[arg-type]
    val_data = GraspDataset(dataset, val_rows, recipe.depth, recipe.background)  # type: ignore[arg-type]

    if recipe.precision not in PRECISIONS:
        raise ValueError(f"precision {recipe.precision!r}: one of {', '.join(PRECISIONS)}")
    if recipe.precision == "bf16" and dev.type == "cpu" and not cpu_has_bf16():
        print(
            "warning: --precision bf16 on a CPU without bf16 units (no avx512_bf16 or AMX): "
            "autocast emulates it, measured 10x slower than fp32 here (scripts/train/README.md)",
            file=sys.stderr,
        )
    model = _network(recipe, dev)
    optimiser = torch.optim.Adam(model.parameters(), lr=recipe.lr)
    ckpt_path, best_path, log_path = out / "checkpoint.pt", out / "best.pt", out / "log.csv"
    partial_path = out / "partial.pt"
    start, history, best, best_epoch, wall = 0, [], None, None, 0.0

    if not resume and partial_path.exists() and not ckpt_path.exists():
        raise FileExistsError(f"{partial_path} exists: pass --resume to continue it, or choose another --out")
    if resume and ckpt_path.exists():
        ckpt = torch.load(ckpt_path, map_location=dev, weights_only=False)
        recipe = _check_resumable(ckpt, recipe, sha)
        model.load_state_dict(ckpt["model"])
        optimiser.load_state_dict(ckpt["optimizer"])
        start, history, wall = ckpt["epoch"], list(ckpt["history"]), float(ckpt["wall_s"])
        best, best_epoch = ckpt["best_key"], ckpt["best_epoch"]
        if best is not None:
            best = tuple(best)
        if any("val_plan" not in r for r in history):
            best, best_epoch = _fill_val_plan(ckpt, model, recipe, val_data, dev, best_path)
            history = list(ckpt["history"])
        write_log(log_path, history)
    elif ckpt_path.exists():
        raise FileExistsError(f"{ckpt_path} exists: pass --resume to continue it, or choose another --out")
    else:
        if recipe.init is not None:
            weights, epoch = initial_weights(recipe, dev)
            model.load_state_dict(weights)
            recipe = dataclasses.replace(recipe, init_epoch=epoch)
        write_log(log_path, [])
    # An epoch cut short: carried on from its partial.pt when that is of the next epoch (one of
    # an epoch the checkpoint already holds is stale and dropped).
    partial: dict[str, Any] | None = None
    if resume and partial_path.exists():
        p = torch.load(partial_path, map_location=dev, weights_only=False)
        recipe = _check_resumable(p, recipe, sha)
        if int(p["epoch"]) == start:
            model.load_state_dict(p["model"])
            optimiser.load_state_dict(p["optimizer"])
            partial = p
        else:
            partial_path.unlink()

    def record() -> None:
        write_json_atomic(
            {
                "recipe": dataclasses.asdict(recipe),
                "dataset": str(dataset) if len(datasets) == 1 else [str(d) for d in datasets],
                "manifest_sha256": sha,
                "train_images": len(train_rows),
                "val_images": len(val_rows),
                "torch": torch.__version__,
                "device": str(dev),
                "threads": torch.get_num_threads(),
                "workers": workers,
                "epochs_done": len(history),
                "wall_s": round(wall, 3),
                "argv": list(argv) if argv is not None else None,
            },
            out / "recipe.json",
        )

    record()
    curve = out / "curve.svg"

    if recipe.lr_cuts < 0 or not 0.0 < recipe.lr_cut_factor <= 0.9:
        raise ValueError(f"lr_cuts {recipe.lr_cuts}, lr_cut_factor {recipe.lr_cut_factor}: cuts >= 0 and a factor in (0, 0.9]")
    if (done := lr_cuts_done(history, recipe.lr)) > recipe.lr_cuts:
        raise ValueError(f"the log shows {done} learning-rate cuts; lr_cuts {recipe.lr_cuts} cannot undo them")

    for epoch in range(start, recipe.epochs):
        step = plateau_step(history, patience, recipe.lr, recipe.lr_cuts)
        if step == "stop":
            break
        # The rate from the base and the cuts (never parsed back from the log, so a resumed run
        # sets the same float a straight one does).
        cuts = lr_cuts_done(history, recipe.lr) + (step == "cut")
        lr = recipe.lr * recipe.lr_cut_factor**cuts
        for group in optimiser.param_groups:
            group["lr"] = lr
        t0 = time.perf_counter()
        resumed, partial = partial, None
        before = float(resumed["epoch_seconds"]) if resumed else 0.0
        saved = [t0]

        def save_partial(done: int, total: float, gen: torch.Generator, epoch: int = epoch) -> None:
            now = time.perf_counter()
            if partial_seconds <= 0 or now - saved[0] < partial_seconds or done >= recipe.batches_per_epoch:
                return
            save_atomic(
                {
                    "format": CHECKPOINT_FORMAT,
                    "kind": "partial",
                    "arch": recipe.arch,
                    "recipe": dataclasses.asdict(recipe),
                    "manifest_sha256": sha,
                    "epoch": epoch,
                    "batches_done": done,
                    "loss_total": total,
                    "dropout_rng": gen.get_state(),
                    "model": model.state_dict(),
                    "optimizer": optimiser.state_dict(),
                    "epoch_seconds": before + now - t0,
                },
                partial_path,
            )
            saved[0] = now

        train_loss = train_epoch(
            model, optimiser, recipe, train_data, epoch, dev, workers, progress, resumed, save_partial
        )
        v = validate(model, recipe, val_data, dev, recipe.batch_size)
        seconds = before + time.perf_counter() - t0
        wall += seconds
        row = {
            "epoch": str(epoch + 1),
            "train_loss": f"{train_loss:.6f}",
            "val_loss": f"{v.loss:.6f}",
            "val_acc": f"{v.acc:.6f}",
            "val_mga": f"{v.mga:.6f}",
            "seconds": f"{seconds:.3f}",
            "val_plan": f"{v.plan:.6f}",
            "lr": rate_text(lr),
        }
        history.append(row)
        key = row_key(row)
        improved = _better(key, best)
        if improved:
            best, best_epoch = key, epoch + 1
        ckpt = {
            "format": CHECKPOINT_FORMAT,
            "arch": recipe.arch,
            "recipe": dataclasses.asdict(recipe),
            "model": model.state_dict(),
            "optimizer": optimiser.state_dict(),
            "epoch": epoch + 1,
            # Every random draw derives from (seed, epoch, position), so this is the RNG state.
            "rng": {"seed": recipe.seed, "next_epoch": epoch + 1},
            "manifest_sha256": sha,
            "history": history,
            "best_key": best,
            "best_epoch": best_epoch,
            "wall_s": wall,
            "torch": torch.__version__,
        }
        if improved:
            save_atomic(ckpt, best_path)
        save_atomic(ckpt, ckpt_path)
        partial_path.unlink(missing_ok=True)
        append_log(log_path, row)
        write_curve(curve, history, f"{recipe.arch} ({name})", best_epoch, recipe.lr)
        record()
        if progress:
            print(
                f"epoch {epoch + 1}: train loss {train_loss:.4f}, val loss {v.loss:.4f}, "
                f"val Acc {v.acc:.4f}, MGA {v.mga:.4f}, planned {v.plan:.4f}, lr {lr:.3g}, {seconds:.1f} s"
                + (" (best)" if improved else ""),
                file=sys.stderr,
            )
    return TrainResult(out=out, epochs_done=len(history), history=history, best_epoch=best_epoch)


def _fill_val_plan(
    ckpt: dict[str, Any], model: torch.nn.Module, recipe: Recipe, val_data: GraspDataset, dev: torch.device, best_path: Path
) -> tuple[tuple[float, float, float] | None, int | None]:
    """A run logged before val_plan existed, resumed: val_plan is measured for the two epochs
    whose weights are kept, the checkpoint's (`model` holds them) and best.pt's, written into
    their rows of `ckpt["history"]` (the others stay without it and rank below them), and best.pt
    chosen again between the two by the new key. Returns the best key and epoch to go on with.
    Validation draws nothing at random, so the figures are what those epochs would have logged."""
    history = ckpt["history"]
    measured = {int(ckpt["epoch"]): validate(model, recipe, val_data, dev, recipe.batch_size).plan}
    best_ckpt = torch.load(best_path, map_location=dev, weights_only=False) if best_path.exists() else None
    if best_ckpt is not None and int(best_ckpt["epoch"]) not in measured:
        other = _network(recipe, dev)
        other.load_state_dict(best_ckpt["model"])
        measured[int(best_ckpt["epoch"])] = validate(other, recipe, val_data, dev, recipe.batch_size).plan
    for row in history:
        row.setdefault("val_plan", f"{measured[int(row['epoch'])]:.6f}" if int(row["epoch"]) in measured else "")
    kept = [r for r in history if int(r["epoch"]) in measured]
    top = max(kept, key=row_key)
    best_key, best_epoch = row_key(top), int(top["epoch"])
    ckpt["best_key"], ckpt["best_epoch"] = best_key, best_epoch
    if best_ckpt is None or int(best_ckpt["epoch"]) != best_epoch:
        save_atomic(ckpt, best_path)
    return best_key, best_epoch


def initial_weights(recipe: Recipe, dev: torch.device) -> tuple[dict[str, Any], int]:
    """The weights of `recipe.init` and their epoch (which the recipe then records), checked to
    be this network's at this channel size and, where the recipe names an epoch, of that one."""
    path = Path(str(recipe.init))
    if not path.is_file():
        raise DatasetError(f"{path}: --init: no such checkpoint")
    ckpt = torch.load(path, map_location=dev, weights_only=False)
    theirs = ckpt.get("recipe", {})
    for key in ("arch", "channels", "input_size"):
        if theirs.get(key) != getattr(recipe, key):
            raise DatasetError(f"{path}: --init: a checkpoint of {key} {theirs.get(key)!r}, this run's is {getattr(recipe, key)!r}")
    if recipe.init_epoch is not None and int(ckpt.get("epoch", -1)) != recipe.init_epoch:
        raise DatasetError(f"{path}: --init: epoch {ckpt.get('epoch')}, the recipe names {recipe.init_epoch}")
    return ckpt["model"], int(ckpt["epoch"])


def _network(recipe: Recipe, dev: torch.device) -> torch.nn.Module:
    """The recipe's network, freshly initialised from its seed, on `dev` in its memory layout."""
    model = models.build_from_recipe(dataclasses.asdict(recipe), seed=recipe.seed).to(dev)
    return model.to(memory_format=torch.channels_last) if recipe.channels_last else model


def _check_resumable(ckpt: dict[str, Any], recipe: Recipe, sha: str) -> Recipe:
    """The recipe to go on with: `recipe`, checked to be the checkpoint's. The weights a run
    started from (`init`) matter only at its start, so a resumed run need not name them again:
    without `--init` it takes the checkpoint's."""
    saved = ckpt["recipe"]
    if recipe.init in (None, saved.get("init")) and saved.get("init") is not None:
        recipe = dataclasses.replace(recipe, init=saved["init"], init_epoch=saved.get("init_epoch"))
    if ckpt.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"checkpoint format {ckpt.get('format')} is not {CHECKPOINT_FORMAT}")
    if ckpt["manifest_sha256"] != sha:
        raise ValueError("the dataset's manifest changed since the checkpoint was written")
    # A field added to the recipe after the checkpoint was written has its default there.
    defaults = {f.name: f.default for f in dataclasses.fields(Recipe) if f.default is not dataclasses.MISSING}
    old, new = {**defaults, **ckpt["recipe"]}, dataclasses.asdict(recipe)
    diff = [k for k in new if k not in _RESUMABLE_CHANGES and old.get(k) != new[k]]
    if diff:
        raise ValueError("the recipe differs from the checkpoint's in: " + ", ".join(f"{k} ({old.get(k)} -> {new[k]})" for k in diff))
    return recipe


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m pmsgp_train.train", description=__doc__.split("\n\n")[0])
    p.add_argument("--arch", required=True, choices=sorted(models.ARCHS))
    p.add_argument("--dataset", required=True, type=Path, action="append", help="a `pmsgp dataset` folder; repeat to train on several together")
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--recipe", choices=sorted(RECIPES), default="paper")
    p.add_argument("--epochs", type=int)
    p.add_argument("--batches-per-epoch", type=int)
    p.add_argument("--batch-size", type=int)
    p.add_argument("--lr", type=float)
    p.add_argument("--images", type=int, help="train on a seeded subset of this many images")
    p.add_argument("--val-images", type=int, help="validate on a seeded subset of this many images")
    p.add_argument(
        "--validation",
        choices=["train", "test"],
        help="where validation images come from: held out of the train split (default) or the test split (the public code's)",
    )
    p.add_argument("--no-augment", action="store_true", help="turn off rotation and zoom")
    p.add_argument("--dropout", type=float, help="head dropout (default: the public code's, 0.1 or 0)")
    p.add_argument("--channels", type=int, help="channel size, for a network whose public code takes one (GR-ConvNet: 32)")
    p.add_argument(
        "--input-size",
        type=int,
        choices=models.INPUT_SIZES,
        help="the side the network runs at inside the 224 contract (112: the input average-pooled 2x2, the maps "
        "upsampled back; about a fifth of FCG-Net's and SE-ResUNet's training step)",
    )
    p.add_argument("--precision", choices=PRECISIONS, default="fp32", help="bf16: autocast the forward pass (CPU with bf16 units)")
    p.add_argument("--channels-last", action="store_true", help="channels-last activations (faster convolutions on CPU)")
    p.add_argument(
        "--regression",
        choices=models.REGRESSIONS,
        default="grasps",
        help="where the angle and width maps are taught: inside the positive rectangles (grasps, the default: "
        "what learns on sparse labels) or on every pixel with 0 outside (all, the public code)",
    )
    p.add_argument("--depth", choices=("stereo", "perfect"), default="stereo")
    p.add_argument("--background", choices=("keep", "white"), default="keep", help="RGB outside the mask")
    p.add_argument("--device", default="cpu", help="cpu or cuda (or cuda:N)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=0, help="data-loading worker processes")
    p.add_argument("--threads", type=int, help="torch CPU threads")
    p.add_argument("--resume", action="store_true", help="continue OUT/checkpoint.pt and partial.pt (or start if none)")
    p.add_argument(
        "--partial-seconds",
        type=float,
        default=120.0,
        help="write partial.pt after this many seconds of an epoch's training, and again each time (0: never)",
    )
    p.add_argument(
        "--patience",
        type=int,
        help="stop once this many epochs pass without a better validation (at most --epochs)",
    )
    p.add_argument(
        "--lr-cuts",
        type=int,
        default=0,
        help="with --patience: at a plateau cut the learning rate by --lr-cut-factor instead of stopping, up to this many "
        "times (0, the public code: never)",
    )
    p.add_argument("--lr-cut-factor", type=float, default=0.1, help="what a cut multiplies the learning rate by")
    p.add_argument("--quiet", action="store_true", help="no progress bar or epoch lines")
    p.add_argument("--init", type=Path, help="start the weights from this checkpoint of the same network (fine-tuning)")
    return p.parse_args(argv)


def recipe_from_args(a: argparse.Namespace) -> Recipe:
    base = dict(RECIPES[a.recipe])
    for key in ("epochs", "batches_per_epoch", "batch_size", "lr", "images", "val_images", "validation"):
        if getattr(a, key) is not None:
            base[key] = getattr(a, key)
    if a.no_augment:
        base["augment"] = False
    dropout = models.ARCHS[a.arch].dropout if a.dropout is None else a.dropout
    return Recipe(
        arch=a.arch,
        depth=a.depth,
        background=a.background,
        seed=a.seed,
        dropout=dropout,
        channels=a.channels,
        input_size=None if a.input_size in (None, 224) else a.input_size,
        precision=a.precision,
        channels_last=a.channels_last,
        regression=a.regression,
        lr_cuts=a.lr_cuts,
        lr_cut_factor=a.lr_cut_factor,
        # Its epoch is read with its weights, when the run starts (train.initial_weights).
        init=str(a.init.resolve()) if a.init is not None else None,
        **base,
    )


def main(argv: Sequence[str] | None = None) -> int:
    a = parse_args(argv)
    if a.threads:
        torch.set_num_threads(a.threads)
    try:
        result = _train_from(a, argv)
    except (DatasetError, RunBusy) as e:
        # A missing or malformed dataset file, or a run another process trains, named; the last
        # checkpoint stays as it was.
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{result.epochs_done} epochs in {result.out}; best epoch {result.best_epoch}", file=sys.stderr)
    return 0


def _train_from(a: argparse.Namespace, argv: Sequence[str] | None) -> TrainResult:
    return train(
        recipe_from_args(a),
        a.dataset,
        a.out,
        device=a.device,
        resume=a.resume,
        workers=a.workers,
        progress=not a.quiet,
        argv=list(argv) if argv is not None else sys.argv[1:],
        patience=a.patience,
        partial_seconds=a.partial_seconds,
    )


if __name__ == "__main__":
    sys.exit(main())
