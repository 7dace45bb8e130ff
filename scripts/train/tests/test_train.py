"""Training runs, writes what it promises, and resumes exactly."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from pmsgp_train import models
from pmsgp_train import train as T
from pmsgp_train.data import manifest_sha256, read_manifest, rows_of_split


def tiny_args(
    arch: str, dataset: Path, out: Path, epochs: int, *extra: str, batch: int = 2, steps: int = 2, val: int = 2
) -> list[str]:
    """A few optimiser steps: `steps` steps of `batch` samples an epoch, `val` validation images."""
    return [
        "--arch", arch, "--dataset", str(dataset), "--out", str(out), "--recipe", "cpu",
        "--epochs", str(epochs), "--batches-per-epoch", str(steps), "--batch-size", str(batch),
        "--images", "4", "--val-images", str(val), "--seed", "3", "--quiet", *extra,
    ]  # fmt: skip


def strip_seconds(rows):  # type: ignore[no-untyped-def]
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def assert_same_run(a_dir: Path, b_dir: Path, epochs: int) -> None:
    """Two runs' checkpoints hold the same weights, optimiser moments and history (all but
    the wall time), bit for bit."""
    a = torch.load(a_dir / "checkpoint.pt", weights_only=False)
    b = torch.load(b_dir / "checkpoint.pt", weights_only=False)
    assert a["epoch"] == b["epoch"] == epochs
    assert a["model"].keys() == b["model"].keys()
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    sa, sb = a["optimizer"]["state"], b["optimizer"]["state"]
    for i in sa:
        assert torch.equal(sa[i]["exp_avg"], sb[i]["exp_avg"]) and torch.equal(sa[i]["exp_avg_sq"], sb[i]["exp_avg_sq"])
    assert strip_seconds(a["history"]) == strip_seconds(b["history"])


def test_two_steps_run_and_write_checkpoint_best_log_and_recipe(tiny_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert T.main(tiny_args("ggcnn", tiny_dataset, out, 1)) == 0
    for name in ("checkpoint.pt", "best.pt", "log.csv", "recipe.json", "curve.svg"):
        assert (out / name).exists(), name
    assert not list(out.glob("*.tmp"))
    rows = list(csv.DictReader((out / "log.csv").open()))
    assert [r["epoch"] for r in rows] == ["1"] and list(rows[0]) == list(T.LOG_COLUMNS)
    assert float(rows[0]["train_loss"]) > 0
    recipe = json.loads((out / "recipe.json").read_text())
    assert recipe["manifest_sha256"] == manifest_sha256(tiny_dataset)
    assert recipe["recipe"]["batch_size"] == 2 and recipe["recipe"]["arch"] == "ggcnn"
    assert recipe["train_images"] == 4 and recipe["val_images"] == 2
    assert recipe["torch"] == torch.__version__ and recipe["device"] == "cpu" and recipe["epochs_done"] == 1
    ckpt = torch.load(out / "checkpoint.pt", weights_only=False)
    assert ckpt["epoch"] == 1 and ckpt["arch"] == "ggcnn" and "optimizer" in ckpt and ckpt["rng"]["seed"] == 3
    # An existing run is not overwritten without --resume.
    with pytest.raises(FileExistsError):
        T.main(tiny_args("ggcnn", tiny_dataset, out, 1))


# grconvnet adds batch norm and dropout; one step of one sample an epoch keeps it fast on two
# cores (two samples would be needed for batch norm's variance, but BN pools over 224 x 224).
# The CPU levers (a smaller channel size, bf16 autocast, channels-last) keep a resumed run
# exact: they are part of the recipe, not of the machine.
LEVERS = ("--channels", "8", "--precision", "bf16", "--channels-last")


@pytest.mark.parametrize(
    "arch,size,levers",
    [
        ("ggcnn", dict(batch=2, steps=2, val=2), ()),
        ("grconvnet", dict(batch=1, steps=1, val=1), ()),
        ("grconvnet", dict(batch=1, steps=1, val=1), LEVERS),
    ],
)
def test_resume_equals_a_straight_run(tiny_dataset: Path, tmp_path: Path, arch: str, size: dict, levers: tuple) -> None:
    straight, split = tmp_path / "straight", tmp_path / "split"
    T.main(tiny_args(arch, tiny_dataset, straight, 2, *levers, **size))
    T.main(tiny_args(arch, tiny_dataset, split, 1, *levers, **size))
    T.main(tiny_args(arch, tiny_dataset, split, 2, "--resume", *levers, **size))
    assert_same_run(straight, split, epochs=2)
    assert strip_seconds(csv.DictReader((split / "log.csv").open())) == strip_seconds(
        torch.load(straight / "checkpoint.pt", weights_only=False)["history"]
    )


def test_a_run_another_process_trains_is_refused_and_left_alone(
    tiny_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert T.main(tiny_args("ggcnn", tiny_dataset, out, 1)) == 0
    before = (out / "checkpoint.pt").read_bytes()
    # Another process holding the lock: a child, since flock is per open file description and
    # this process's own lock would be a different one anyway.
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl,sys,time; f=open(sys.argv[1],'a+'); fcntl.flock(f, fcntl.LOCK_EX); print('held', flush=True); time.sleep(60)", str(out / "train.lock")],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        assert T.main(tiny_args("ggcnn", tiny_dataset, out, 2, "--resume")) == 2
        assert "another process is training" in capsys.readouterr().err
        assert (out / "checkpoint.pt").read_bytes() == before
    finally:
        holder.kill()
        holder.wait()
    # Released with its process: the run carries on.
    assert T.main(tiny_args("ggcnn", tiny_dataset, out, 2, "--resume")) == 0


def test_resume_refuses_a_changed_recipe(tiny_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    T.main(tiny_args("ggcnn", tiny_dataset, out, 1))
    with pytest.raises(ValueError, match="batch_size"):
        T.main(tiny_args("ggcnn", tiny_dataset, out, 2, "--resume", "--batch-size", "4"))


def test_a_checkpoint_from_before_the_regression_field_resumes_as_all_and_refuses_grasps(
    tiny_dataset: Path, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    T.main(tiny_args("ggcnn", tiny_dataset, out, 1, "--regression", "all"))
    assert json.loads((out / "recipe.json").read_text())["recipe"]["regression"] == "all"
    # As the checkpoints written before the field existed (the committed training records).
    for name in ("checkpoint.pt", "best.pt"):
        ckpt = torch.load(out / name, weights_only=False)
        del ckpt["recipe"]["regression"]
        torch.save(ckpt, out / name)
    with pytest.raises(ValueError, match=r"regression \(all -> grasps\)"):
        T.main(tiny_args("ggcnn", tiny_dataset, out, 2, "--resume"))
    assert T.main(tiny_args("ggcnn", tiny_dataset, out, 2, "--resume", "--regression", "all")) == 0


def test_recipes_resolve_to_the_public_defaults() -> None:
    r = T.recipe_from_args(T.parse_args(["--arch", "grconvnet", "--dataset", "d", "--out", "o"]))
    assert (r.epochs, r.batches_per_epoch, r.batch_size, r.lr, r.augment, r.dropout) == (50, 1000, 8, 1e-3, True, 0.1)
    g = T.recipe_from_args(T.parse_args(["--arch", "ggcnn", "--dataset", "d", "--out", "o", "--recipe", "cpu"]))
    assert g.dropout == 0.0 and g.batch_size == 8 and g.lr == 1e-3 and g.augment


def test_epoch_order_cycles_through_shuffled_passes() -> None:
    order = T.epoch_order(5, 12, seed=1, epoch=0)
    assert len(order) == 12 and sorted(order[:5]) == list(range(5)) and sorted(order[5:10]) == list(range(5))
    assert (order == T.epoch_order(5, 12, seed=1, epoch=0)).all()
    assert not (order == T.epoch_order(5, 12, seed=1, epoch=1)).all()


def test_validation_is_held_out_of_the_train_split_and_never_trained_on(tiny_dataset: Path) -> None:
    rows = read_manifest(tiny_dataset)
    recipe = T.recipe_from_args(T.parse_args(["--arch", "ggcnn", "--dataset", "x", "--out", "y", "--val-images", "2"]))
    train, val = T.split_rows(rows, recipe)
    ids = lambda rs: {r.id for r in rs}  # noqa: E731
    assert len(val) == 2 and not ids(train) & ids(val)
    assert all(r.split == "train" for r in train + val) and len(train) + len(val) == len(rows_of_split(rows, "train"))
    # The public code's choice, by flag: validation on the test split, training on all of train.
    public = T.recipe_from_args(T.parse_args(["--arch", "ggcnn", "--dataset", "x", "--out", "y", "--validation", "test"]))
    train, val = T.split_rows(rows, public)
    assert ids(val) == ids(rows_of_split(rows, "test")) and ids(train) == ids(rows_of_split(rows, "train"))


def test_patience_stops_a_run_that_no_longer_improves(tiny_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Validation that never beats the first epoch: with patience 2 the run stops after epoch 3.
    scores = iter(T.Validation(v, 1.5 - v, 1.5 - v, 1.5 - v) for v in (1.0, 2.0, 3.0, 4.0, 5.0))
    monkeypatch.setattr(T, "validate", lambda *a, **k: next(scores))
    out = tmp_path / "run"
    assert T.main(tiny_args("ggcnn", tiny_dataset, out, 5, "--patience", "2")) == 0
    rows = list(csv.DictReader((out / "log.csv").open()))
    assert [r["epoch"] for r in rows] == ["1", "2", "3"]
    # Resuming a converged run trains nothing more.
    assert T.main(tiny_args("ggcnn", tiny_dataset, out, 5, "--patience", "2", "--resume")) == 0
    assert len(list(csv.DictReader((out / "log.csv").open()))) == 3


def never_better(monkeypatch: pytest.MonkeyPatch) -> None:
    """Validation that never beats the first epoch (each later loss higher, each share lower)."""
    scores = iter(T.Validation(v, 1.5 - v / 10, 1.5 - v / 10, 1.5 - v / 10) for v in range(1, 100))
    monkeypatch.setattr(T, "validate", lambda *a, **k: next(scores))


def lrs(out: Path) -> list[str]:
    return [r["lr"] for r in csv.DictReader((out / "log.csv").open())]


def test_a_plateau_cuts_the_rate_instead_of_stopping_until_the_cuts_are_spent(
    tiny_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Patience 2: the plateau after epoch 3 cuts the rate, the patience starts afresh at the new
    # rate, and the plateau after epoch 5 stops the run (one cut allowed).
    never_better(monkeypatch)
    out = tmp_path / "run"
    assert T.main(tiny_args("ggcnn", tiny_dataset, out, 9, "--patience", "2", "--lr-cuts", "1")) == 0
    assert lrs(out) == ["0.001"] * 3 + ["0.0001"] * 2
    ckpt = torch.load(out / "checkpoint.pt", weights_only=False)
    assert ckpt["optimizer"]["param_groups"][0]["lr"] == pytest.approx(1e-4, rel=1e-12)
    assert "lr 0.0001" in (out / "curve.svg").read_text()
    # A factor that would not change the rate, or a negative count, is refused before training.
    for bad in (("--lr-cut-factor", "1.0"), ("--lr-cuts", "-1")):
        with pytest.raises(ValueError, match="lr_cut"):
            T.main(tiny_args("ggcnn", tiny_dataset, tmp_path / "bad", 2, "--patience", "2", "--lr-cuts", "1", *bad))


def test_more_cuts_on_a_stopped_run_continue_it_as_a_straight_run_and_fewer_are_refused(
    tiny_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    straight, later = tmp_path / "straight", tmp_path / "later"
    never_better(monkeypatch)
    T.main(tiny_args("ggcnn", tiny_dataset, straight, 9, "--patience", "2", "--lr-cuts", "1"))
    never_better(monkeypatch)
    T.main(tiny_args("ggcnn", tiny_dataset, later, 9, "--patience", "2"))
    assert lrs(later) == ["0.001"] * 3  # converged without cuts
    never_better(monkeypatch)
    # The scores restart from the first: the resumed run's validations are epochs 4 and 5's.
    scores = iter(T.Validation(v, 1.5 - v / 10, 1.5 - v / 10, 1.5 - v / 10) for v in range(4, 100))
    monkeypatch.setattr(T, "validate", lambda *a, **k: next(scores))
    T.main(tiny_args("ggcnn", tiny_dataset, later, 9, "--patience", "2", "--lr-cuts", "1", "--resume"))
    assert_same_run(straight, later, epochs=5)
    with pytest.raises(ValueError, match="cannot undo"):
        T.main(tiny_args("ggcnn", tiny_dataset, later, 9, "--patience", "2", "--resume"))


def test_the_plateau_step_is_decided_from_the_log_alone() -> None:
    def row(loss: float, lr: str | None = None) -> dict[str, str]:
        r = {"val_loss": str(loss), "val_acc": "0.4", "val_mga": "0.1", "val_plan": "0.1"}
        return r if lr is None else {**r, "lr": lr}

    flat = [row(0.5), row(0.6), row(0.7)]
    assert T.plateau_step(flat, None, 1e-3, 1) == "train"
    assert T.plateau_step(flat, 3, 1e-3, 1) == "train"
    assert T.plateau_step(flat, 2, 1e-3, 1) == "cut"
    assert T.plateau_step(flat, 2, 1e-3, 0) == "stop"
    # Rows logged before the column ran at the base rate; a cut restarts the count.
    cut = flat + [row(0.8, "0.0001")]
    assert T.lr_cuts_done(cut, 1e-3) == 1 and T.stalled_at_rate(cut, 1e-3) == 1
    assert T.plateau_step(cut, 2, 1e-3, 1) == "train"
    assert T.plateau_step(cut + [row(0.9, "0.0001")], 2, 1e-3, 1) == "stop"
    # A gain at the lower rate counts as one.
    assert T.stalled_at_rate(cut + [row(0.4, "0.0001")], 1e-3) == 0


def test_a_lucky_mga_epoch_does_not_stop_a_run_whose_loss_still_falls() -> None:
    def row(loss: float, mga: float) -> dict[str, str]:
        return {"val_loss": str(loss), "val_acc": "0.4", "val_mga": str(mga)}

    # Epoch 2 measures 12/50 by luck; the loss keeps falling through epoch 6: not stalled.
    history = [row(0.20, 0.06), row(0.19, 0.24), row(0.18, 0.10), row(0.17, 0.12), row(0.16, 0.14), row(0.15, 0.16)]
    assert T.stalled_for(history) == 0
    # Neither a better key nor a lower loss for three epochs: stalled for three.
    history += [row(0.16, 0.20), row(0.155, 0.18), row(0.151, 0.22)]
    assert T.stalled_for(history) == 3
    # A new best by the key alone (the loss not lower) counts as a gain too.
    assert T.stalled_for(history + [row(0.2, 0.30)]) == 0
    # NaN validation (no aligned view) is no gain; an empty history has not stalled.
    assert T.stalled_for(history + [row(0.2, float("nan"))]) == 4
    assert T.stalled_for([]) == 0


def test_the_key_is_the_planned_share_and_an_older_log_keeps_its_own() -> None:
    def row(plan: str, mga: str, acc: str, loss: str = "0.2") -> dict[str, str]:
        return {"val_loss": loss, "val_acc": acc, "val_mga": mga, "val_plan": plan}

    # Equal MGA survival (GG-CNN's epochs 1 and 4): the grasps the planner gets right decide.
    rows = [row("0.20", "0.28", "0.37"), row("0.30", "0.27", "0.45"), row("0.41", "0.28", "0.59")]
    assert max(rows, key=T.key_of_log(rows))["val_acc"] == "0.59"
    assert max(rows[:2], key=T.key_of_log(rows[:2]))["val_acc"] == "0.45", "more planned beats more MGA"
    # A row logged before val_plan existed ranks below every measured one.
    assert T.row_key(row("", "0.9", "0.9")) < T.row_key(row("0.0", "0.0", "0.0"))
    # A log without val_plan at all was chosen by MGA survival, and a card says so.
    old = [{k: v for k, v in r.items() if k != "val_plan"} for r in rows[:2]]
    assert max(old, key=T.key_of_log(old))["val_mga"] == "0.28"


def test_a_run_logged_before_val_plan_resumes_with_it_measured_for_its_kept_epochs(
    tiny_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A few steps train no network to a peak over 0.3, so every real share would be 0: the share
    # is made a fingerprint of the weights validated, so measuring the wrong epoch's shows.
    real = T.validate

    def fingerprinted(model, *a, **k):  # type: ignore[no-untyped-def]
        v = real(model, *a, **k)
        return T.Validation(v.loss, v.acc, v.mga, float(sum(p.detach().double().abs().sum() for p in model.parameters())) % 1.0)

    monkeypatch.setattr(T, "validate", fingerprinted)
    straight, old = tmp_path / "straight", tmp_path / "old"
    T.main(tiny_args("ggcnn", tiny_dataset, straight, 3))
    T.main(tiny_args("ggcnn", tiny_dataset, old, 2))
    # As a run written before the column: no val_plan in its history, best.pt chosen by MGA.
    for name in ("checkpoint.pt", "best.pt"):
        ckpt = torch.load(old / name, weights_only=False)
        for r in ckpt["history"]:
            del r["val_plan"]
        torch.save(ckpt, old / name)
    assert T.main(tiny_args("ggcnn", tiny_dataset, old, 3, "--resume")) == 0
    want = {r["epoch"]: r["val_plan"] for r in csv.DictReader((straight / "log.csv").open())}
    got = {r["epoch"]: r["val_plan"] for r in csv.DictReader((old / "log.csv").open())}
    kept = {"2", str(torch.load(old / "best.pt", weights_only=False)["epoch"])}
    # The kept epochs measured as a straight run logged them, the others left blank.
    assert all(got[e] == want[e] for e in kept | {"3"}), (got, want)
    assert all(got[e] == "" for e in got if e not in kept | {"3"})
    # Measuring changed nothing the training computes.
    a, b = (torch.load(d / "checkpoint.pt", weights_only=False)["model"] for d in (old, straight))
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_the_learning_curve_draws_every_epoch_and_marks_the_best() -> None:
    import xml.etree.ElementTree as ET

    from pmsgp_train.curves import learning_curve_svg

    history = [
        {"epoch": str(e), "train_loss": str(1.0 / e), "val_loss": str(1.2 / e), "val_acc": "nan" if e == 1 else str(0.1 * e), "seconds": "1"}
        for e in range(1, 6)
    ]
    svg = ET.fromstring(learning_curve_svg(history, "ggcnn", best_epoch=4))
    ns = "{http://www.w3.org/2000/svg}"
    lines = [p.get("points", "").split() for p in svg.iter(ns + "polyline")]
    # Two losses of five epochs, and Acc without its NaN first epoch.
    assert sorted(len(p) for p in lines) == [4, 5, 5]
    assert any(el.get("stroke-dasharray") for el in svg.iter(ns + "line")), "the best epoch is marked"


def test_levers_are_recorded_and_the_checkpoint_rebuilds_its_network(tiny_dataset: Path, tmp_path: Path) -> None:
    from pmsgp_train.predict import load_checkpoint

    out = tmp_path / "run"
    T.main(tiny_args("grconvnet", tiny_dataset, out, 1, *LEVERS, batch=1, steps=1, val=1))
    r = json.loads((out / "recipe.json").read_text())["recipe"]
    assert (r["channels"], r["precision"], r["channels_last"]) == (8, "bf16", True)
    model, ckpt = load_checkpoint(out / "best.pt")
    assert model.stem.conv1.out_channels == 8 and ckpt["recipe"]["channels"] == 8
    with pytest.raises(ValueError, match="channels"):
        T.main(tiny_args("grconvnet", tiny_dataset, out, 2, "--resume", batch=1, steps=1, val=1))


def test_an_input_size_is_recorded_rebuilt_and_kept_on_resume(tiny_dataset: Path, tmp_path: Path) -> None:
    from pmsgp_train.card import deviations
    from pmsgp_train.predict import load_checkpoint

    out = tmp_path / "run"
    T.main(tiny_args("ggcnn", tiny_dataset, out, 1, "--input-size", "112"))
    r = json.loads((out / "recipe.json").read_text())["recipe"]
    assert r["input_size"] == 112
    model, _ = load_checkpoint(out / "best.pt")
    assert isinstance(model, models.Downscaled) and model.factor == 2
    assert any("112 x 112" in d for d in deviations(r))
    # The input size decides the weights an epoch computes: a resume must keep it.
    with pytest.raises(ValueError, match="input_size"):
        T.main(tiny_args("ggcnn", tiny_dataset, out, 2, "--resume"))
    assert T.main(tiny_args("ggcnn", tiny_dataset, out, 2, "--resume", "--input-size", "112")) == 0
    # 224 is the published input: recorded as no deviation at all.
    full = tmp_path / "full"
    T.main(tiny_args("ggcnn", tiny_dataset, full, 1, "--input-size", "224"))
    assert json.loads((full / "recipe.json").read_text())["recipe"]["input_size"] is None


class Cut(Exception):
    """Stands for the process being killed right after a partial.pt was written."""


@pytest.mark.parametrize(
    "arch,size,cut_at",
    [
        # Cut in the first epoch (no checkpoint.pt yet) and in the second (after one).
        ("ggcnn", dict(batch=2, steps=4, val=2), 2),
        ("ggcnn", dict(batch=2, steps=4, val=2), 6),
        # Dropout in the head: its generator's state is part of partial.pt.
        ("grconvnet", dict(batch=1, steps=3, val=1), 4),
    ],
)
def test_a_run_cut_within_an_epoch_resumes_from_partial_and_equals_a_straight_run(
    tiny_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, arch: str, size: dict, cut_at: int
) -> None:
    straight, cut = tmp_path / "straight", tmp_path / "cut"
    T.main(tiny_args(arch, tiny_dataset, straight, 2, **size))
    assert not (straight / "partial.pt").exists()

    real_save = T.save_atomic
    partials: list[int] = []

    def save_then_die(obj, path):  # type: ignore[no-untyped-def]
        real_save(obj, path)
        if path.name == "partial.pt":
            partials.append(obj["batches_done"])
            if len(partials) == cut_at:
                raise Cut

    monkeypatch.setattr(T, "save_atomic", save_then_die)
    with pytest.raises(Cut):
        # --partial-seconds 0.000001: a partial.pt after every step but an epoch's last.
        T.main(tiny_args(arch, tiny_dataset, cut, 2, "--partial-seconds", "0.000001", **size))
    monkeypatch.setattr(T, "save_atomic", real_save)
    part = torch.load(cut / "partial.pt", weights_only=False)
    steps = size["steps"]
    assert part["epoch"] == (cut_at - 1) // (steps - 1)
    assert part["batches_done"] == partials[-1] == (cut_at - 1) % (steps - 1) + 1
    # Without --resume the cut run is not overwritten.
    with pytest.raises(FileExistsError):
        T.main(tiny_args(arch, tiny_dataset, cut, 2, **size))
    T.main(tiny_args(arch, tiny_dataset, cut, 2, "--resume", **size))
    assert not (cut / "partial.pt").exists()
    assert_same_run(straight, cut, epochs=2)


def test_several_datasets_pool_their_train_splits_each_image_read_from_its_folder(
    tiny_dataset: Path, tmp_path: Path
) -> None:
    from tinydata import make_dataset

    # The same ids in another folder, another picture: a row must be read from its own folder.
    other = make_dataset(tmp_path / "meshes", size=64, n_train=4, n_test=2, n_objects=0)
    from PIL import Image

    first = next(r for r in read_manifest(other) if r.id == "0000")
    Image.new("RGB", (64, 64), (200, 30, 30)).save(f"{first.base(other)}_RGB.png")
    out = tmp_path / "run"
    args = [
        "--arch", "ggcnn", "--dataset", str(tiny_dataset), "--dataset", str(other), "--out", str(out),
        "--recipe", "cpu", "--epochs", "1", "--batches-per-epoch", "2", "--batch-size", "2",
        "--val-images", "3", "--seed", "3", "--quiet",
    ]  # fmt: skip
    assert T.main(args) == 0
    recipe = json.loads((out / "recipe.json").read_text())
    pooled = len(rows_of_split(read_manifest(tiny_dataset), "train")) + len(rows_of_split(read_manifest(other), "train"))
    assert recipe["train_images"] + recipe["val_images"] == pooled == 10
    assert recipe["dataset"] == [str(tiny_dataset.resolve()), str(other.resolve())]
    assert recipe["manifest_sha256"] == manifest_sha256([tiny_dataset, other]) != manifest_sha256(tiny_dataset)
    rows = [r for d in (tiny_dataset, other) for r in read_manifest(d)]
    train, val = T.split_rows(rows, T.recipe_from_args(T.parse_args(args)))
    assert {r.root for r in train + val} == {tiny_dataset, other}
    # Two rows of one id from the two folders are two images.
    from pmsgp_train.data import GraspDataset

    a, b = (next(r for r in read_manifest(d) if r.id == "0000") for d in (tiny_dataset, other))
    data = GraspDataset(tiny_dataset, [a, b])
    assert not np.array_equal(data.raw(0).rgb, data.raw(1).rgb)
    # The pool is the run's dataset: resumed on one of the folders, it is refused.
    with pytest.raises(ValueError, match="manifest changed"):
        T.main([*args[:2], "--dataset", str(tiny_dataset), *args[6:], "--resume"])


def test_init_starts_from_another_runs_weights_and_a_resumed_run_keeps_naming_them(
    tiny_dataset: Path, tmp_path: Path
) -> None:
    first, tuned = tmp_path / "first", tmp_path / "tuned"
    assert T.main(tiny_args("ggcnn", tiny_dataset, first, 1)) == 0
    # At a learning rate of 0 Adam moves nothing, so the weights after an epoch are the start's.
    frozen = ("--lr", "0", "--init", str(first / "checkpoint.pt"))
    assert T.main(tiny_args("ggcnn", tiny_dataset, tuned, 1, *frozen)) == 0
    a = torch.load(first / "checkpoint.pt", weights_only=False)["model"]
    b = torch.load(tuned / "checkpoint.pt", weights_only=False)["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    recipe = json.loads((tuned / "recipe.json").read_text())["recipe"]
    assert recipe["init"] == str((first / "checkpoint.pt").resolve()) and recipe["init_epoch"] == 1
    # Resumed without --init: the checkpoint's start is kept, on the record and the card.
    assert T.main(tiny_args("ggcnn", tiny_dataset, tuned, 2, "--lr", "0", "--resume")) == 0
    recipe = json.loads((tuned / "recipe.json").read_text())["recipe"]
    assert recipe["init_epoch"] == 1
    from pmsgp_train.card import deviations

    assert any("epoch 1 of an earlier run" in d for d in deviations(recipe))
    # Another network's weights, or no file, is exit 2 naming the file.
    other = tmp_path / "other"
    assert T.main(tiny_args("ggcnn2", tiny_dataset, other, 1, "--init", str(first / "checkpoint.pt"))) == 2
    assert T.main(tiny_args("ggcnn", tiny_dataset, other, 1, "--init", str(tmp_path / "none.pt"))) == 2
