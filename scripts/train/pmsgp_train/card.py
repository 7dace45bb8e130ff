"""Writes assets/models/README.md, a model card per network, and models.json, from what the
training and scoring left behind: each run's recipe.json and log.csv, and the JSON files of
`pmsgp accuracy --json` (the harness's Acc, which Table I reports) for each model and split.

    python -m pmsgp_train.card --runs RUNS --models ../../assets/models --acc ACC_DIR \
        --dataset DATA [--objects-dataset DATA_OBJ] [--device-note TEXT]

RUNS/<arch>/ holds a training run; ACC_DIR/<arch>-<split>.json the accuracy of
assets/models/<arch>.onnx on `test` (DATA's whole test split), `objects` (the imported-object
split) and `small` (the committed assets/datasets/table-1-test). models.json keeps, per model,
its file's sha256 and the `small` result, which a Rust test re-scores on every run of the
test suite (tests/models.rs), so a model whose export broke cannot land, and `training`: how far
it was trained (epochs run, the epoch kept, samples seen, training images, and the convergence
rule's count), which the harness's report prints in each network row (`detect::card`).

A model with neither a run folder nor accuracy files keeps the card and record it already has,
as long as its file is still the one that card describes (same sha256): a checkout whose
working files (out/) are gone can retrain and re-card one network without erasing what the
others' cards say. A model with accuracy files but no run folder, its file unchanged, keeps its
card with the new Acc lines (scored again on new datasets without being trained again). A model
whose file changed without a run is written as "Not trained".
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import re
import sys
from pathlib import Path
from typing import Any, Sequence

from . import models

ORDER = ("ggcnn", "ggcnn2", "grconvnet", "se-resunet", "fcgnet")

SOURCES = {
    "ggcnn": ("GG-CNN", "Morrison, Corke, Leitner, RSS 2018", "dougsm/ggcnn `models/ggcnn.py`", 22.3),
    "ggcnn2": ("GG-CNN2", "Morrison, Corke, Leitner, IJRR 2020", "dougsm/ggcnn `models/ggcnn2.py`", 37.7),
    "grconvnet": (
        "GR-ConvNet",
        "Kumra, Joshi, Sahin, IROS 2020",
        "skumra/robotic-grasping `inference/models/grconvnet3.py` (GenerativeResnet, 32 channels)",
        52.0,
    ),
    "se-resunet": (
        "SE-ResUNet",
        "Yu et al., RA-L 2022",
        "BIT-robot-group/SE-ResUNet `inference/models/senetgrasp.py` (not checked against the paper)",
        45.0,
    ),
    "fcgnet": ("FCG-Net", "Shan et al., CPS-ResNet, 2022", "clee-jaist/QFAAP `inference/models/fcgnet.py`", 52.0),
}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def read_json(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.is_file() else None


def pct(rate: dict[str, Any]) -> str:
    lo, hi = rate["ci95"]
    return f"{100 * rate['value']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}] ({rate['k']} of {rate['n']})"


def best_epoch(log: Path) -> tuple[int, float] | None:
    """The epoch best.pt holds, as train.py chose it (`train.key_of_log`: by `val_plan`, or for a
    run logged before it by MGA survival on aligned views; then Acc, then the loss; logs without
    either share by Acc), and its Acc."""
    if not log.is_file():
        return None
    rows = list(csv.DictReader(log.open()))
    if not rows:
        return None
    from .train import key_of_log

    best = max(rows, key=key_of_log(rows))
    return int(best["epoch"]), float(best["val_acc"])


PAPER_SAMPLES = 50 * 1000 * 8


def stopping(recipe: dict[str, Any], log: Path) -> str:
    """How the run was stopped, from its command line (`--patience`) and its log: converged,
    or how far it got. Our rule, not the public code's (it trains a fixed count of epochs)."""
    patience = patience_of(recipe)
    rows = list(csv.DictReader(log.open())) if log.is_file() else []
    if patience is None:
        return f"a fixed {recipe['recipe']['epochs']} epochs (no `--patience`)"
    stalled = stalled_of(recipe["recipe"], rows, patience)
    state = (
        "converged" if stalled >= patience else
        f"not converged: {stalled} of {patience} epochs without a gain when this card was written"
    )
    from .train import lr_cuts_done

    cuts = int(recipe["recipe"].get("lr_cuts", 0))
    schedule = (f", each plateau but the last cutting the learning rate (`--lr-cuts`: {lr_cuts_done(rows, float(recipe['recipe']['lr']))} "
                f"of {cuts} made)") if cuts else ""
    return (f"until {patience} epochs pass with neither a better selection key nor a lower validation loss "
            f"(`train.stalled_for`, a deviation from the public code's fixed epoch count){schedule}; {state}")


def stalled_of(r: dict[str, Any], rows: Sequence[dict[str, Any]], patience: int | None) -> int:
    """Epochs without a gain at the current learning rate; a plateau with a cut still to come is
    not convergence (the run goes on at the lower rate), so it counts one short of `patience`."""
    from .train import plateau_step, stalled_at_rate

    lr, cuts = float(r["lr"]), int(r.get("lr_cuts", 0))
    stalled = stalled_at_rate(rows, lr)
    if patience is not None and plateau_step(rows, patience, lr, cuts) == "cut":
        stalled = patience - 1
    return stalled


def patience_of(recipe: dict[str, Any]) -> int | None:
    argv = recipe.get("argv") or []
    return int(argv[argv.index("--patience") + 1]) if "--patience" in argv[:-1] else None


def training_record(recipe: dict[str, Any], log: Path) -> dict[str, Any]:
    """models.json's `training` of a run: what the report says in the network's row. `patience`
    is None for a fixed epoch count; the run converged when `stalled` >= `patience`. A fine-tune
    (`--init`) has a `start`: what the weights it began from had seen, so a row does not read
    as a network trained on the fine-tune's samples alone."""
    r = recipe["recipe"]
    rows = list(csv.DictReader(log.open())) if log.is_file() else []
    best = best_epoch(log)
    epochs = int(recipe["epochs_done"])
    out = {
        "epochs": epochs,
        "kept_epoch": best[0] if best is not None else None,
        "samples": samples_of(epochs, r),
        "images": int(recipe["train_images"]),
        "patience": patience_of(recipe),
        "stalled": stalled_of(r, rows, patience_of(recipe)),
    }
    start = start_record(r)
    if start is not None:
        out["start"] = start
    return out


def samples_of(epochs: int, r: dict[str, Any]) -> int:
    """Training samples in `epochs` epochs of recipe `r`."""
    return epochs * int(r["batches_per_epoch"]) * int(r["batch_size"])


def start_record(r: dict[str, Any]) -> dict[str, Any] | None:
    """The training a fine-tune's weights had before it: the epoch `--init` took them from and
    the samples and images of that run up to it, read from the recipe.json beside the init
    checkpoint (a run folder or its record). Without that file the epochs are taken to be the
    fine-tune's own size and the images unknown (None). None for a run from its seed."""
    if not r.get("init") or r.get("init_epoch") is None:
        return None
    epoch = int(r["init_epoch"])
    source = Path(r["init"]).parent / "recipe.json"
    earlier = json.loads(source.read_text()) if source.is_file() else None
    er = earlier["recipe"] if earlier is not None else r
    return {
        "epoch": epoch,
        "samples": samples_of(epoch, er),
        "images": int(earlier["train_images"]) if earlier is not None else None,
    }


# The lines of a card this module wrote that `training` is read back from, for a record written
# before models.json had it (a file kept or re-scored without its run folder).
RECIPE_LINE = re.compile(r"^- Recipe: (\d+) of \d+ epochs x (\d+) batches of (\d+) .*?; (\d+) training images", re.M)
KEPT_LINE = re.compile(r"^- Kept: epoch (\d+)", re.M)
STOPPING_LINE = re.compile(r"^- Stopping: until (\d+) epochs pass.*?; (?:converged|not converged: (\d+) of)", re.M)


def training_from_card(text: str) -> dict[str, Any] | None:
    """`training` as a card's Recipe, Kept and Stopping lines give it; None without a Recipe line.
    A card without a Stopping line was trained a fixed count of epochs (patience None)."""
    recipe = RECIPE_LINE.search(text)
    if recipe is None:
        return None
    epochs, batches, batch, images = (int(g) for g in recipe.groups())
    kept, stop = KEPT_LINE.search(text), STOPPING_LINE.search(text)
    patience = int(stop.group(1)) if stop is not None else None
    stalled = (int(stop.group(2)) if stop.group(2) is not None else patience) if stop is not None else 0
    return {
        "epochs": epochs,
        "kept_epoch": int(kept.group(1)) if kept is not None else None,
        "samples": epochs * batches * batch,
        "images": images,
        "patience": patience,
        "stalled": stalled,
    }


def deviations(r: dict[str, Any]) -> list[str]:
    """How a run's recipe departs from the public code's (`train.RECIPES["paper"]`), each said."""
    out = []
    samples = r["epochs"] * r["batches_per_epoch"] * r["batch_size"]
    if samples != PAPER_SAMPLES:
        out.append(f"at most {samples:,} samples, {100 * samples / PAPER_SAMPLES:.0f} % of the public code's {PAPER_SAMPLES:,}")
    if r.get("channels") is not None:
        out.append(f"channel size {r['channels']} (a published variant of the public code's `--channel-size`)")
    if r.get("input_size") not in (None, 224):
        k = 224 // r["input_size"]
        out.append(f"trained and run at {r['input_size']} x {r['input_size']} inside the 224 contract (the input "
                   f"average-pooled {k}x{k}, the maps upsampled bilinearly back to 224; scripts/train/README.md, "
                   "\"Input resolution\")")
    if r.get("precision", "fp32") != "fp32":
        out.append(f"{r['precision']} autocast in training (weights and loss fp32; validated and exported in fp32)")
    if r.get("channels_last"):
        out.append("channels-last activations (the same arithmetic, another memory order)")
    if r.get("regression", "all") == "grasps":
        out.append("angle and width taught only inside the positive rectangles (the public code teaches them on every "
                   "pixel, angle 0 and width 0 outside, which these sparse labels turn into a constant)")
    if r.get("lr_cuts", 0):
        out.append(f"the learning rate cut x{r.get('lr_cut_factor', 0.1):g} at a plateau, up to {r['lr_cuts']} times "
                   "(the public code keeps Adam's rate fixed)")
    if r.get("init"):
        init = Path(r["init"])
        out.append(f"fine-tuned: the weights started from epoch {r.get('init_epoch')} of an earlier run "
                   f"(`--init {init.parent.name}/{init.name}`), not from the seed's initialisation")
    if not r["augment"]:
        out.append("no augmentation")
    return out or ["none"]


def card(
    arch: str, runs: Path, model_dir: Path, acc: Path, dataset_cmd: str, device_note: str
) -> tuple[str, dict[str, Any]]:
    name, paper, code, paper_acc = SOURCES[arch]
    onnx = model_dir / f"{arch}.onnx"
    recipe = read_json(runs / arch / "recipe.json")
    results = acc_results(arch, acc)
    lines = [f"## {name} (`{arch}.onnx`)", ""]
    lines.append(f"- Architecture: {paper}; layers from {code}, as `scripts/train/pmsgp_train/models.py` writes them "
                 "(deviations: scripts/train/README.md, \"Deviations from the public code\").")
    channels = recipe["recipe"].get("channels") if recipe is not None else None
    # The input size adds no weights (models.Downscaled), so only the channel size moves the count.
    params = models.ARCHS[arch].params if channels is None else models.count_parameters(models.build(arch, channels=channels))
    lines.append(f"- Parameters: {params:,}" + (f" (channel size {channels}; the paper's {models.ARCHS[arch].channels})." if channels is not None else "."))
    if onnx.is_file():
        lines.append(f"- File: {onnx.stat().st_size / 1e6:.1f} MB, sha256 `{sha256(onnx)}`.")
    if recipe is not None:
        r = recipe["recipe"]
        samples = r["epochs"] * r["batches_per_epoch"] * r["batch_size"]
        best = best_epoch(runs / arch / "log.csv")
        lines.append(
            f"- Recipe: {recipe['epochs_done']} of {r['epochs']} epochs x {r['batches_per_epoch']} batches of "
            f"{r['batch_size']} ({samples:,} samples planned), Adam lr {r['lr']}, augmentation "
            f"{'on' if r['augment'] else 'off'}, head dropout {r['dropout']}, depth `{r['depth']}`, seed {r['seed']}; "
            f"{recipe['train_images']} training images, {recipe['val_images']} validation images held out of the "
            f"train split (`validation = {r.get('validation', 'test')}`)."
        )
        lines.append(f"- Deviations from the paper's recipe: {'; '.join(deviations(r))}.")
        lines.append(
            f"- Trained on {recipe['device']} ({recipe['threads']} threads), torch {recipe['torch']}, "
            f"{recipe['wall_s'] / 3600:.2f} h of training wall time{device_note}."
        )
        if best is not None:
            lines.append(f"- Kept: epoch {best[0]} (validation Acc {100 * best[1]:.1f} %).")
        lines.append(f"- Stopping: {stopping(recipe, runs / arch / 'log.csv')}.")
        if (model_dir / f"{arch}-curve.svg").is_file():
            lines.append(f"- Learning curve: `{arch}-curve.svg`, per epoch in `{arch}-log.csv` (beside this file).")
        if isinstance(recipe.get("dataset"), list):
            names = " + ".join(f"`{Path(d).name}`" for d in recipe["dataset"])
            lines.append(f"- Datasets: {names}, trained on together; their manifests' sha256 `{recipe['manifest_sha256']}`, made by `{dataset_cmd}`.")
        else:
            lines.append(f"- Dataset: manifest sha256 `{recipe['manifest_sha256']}`, made by `{dataset_cmd}`.")
    else:
        lines.append("- Not trained: no run folder.")
    lines += acc_lines(results)
    lines.append(f"- The paper's Acc (Cornell + OCID, its own training): {paper_acc:.1f} %.")
    record = acc_record(arch, onnx, results)
    if recipe is not None:
        record["training"] = training_record(recipe, runs / arch / "log.csv")
    return "\n".join(lines) + "\n", record


ACC_LABELS = {
    "test": "Acc, the dataset's whole test split",
    "objects": "Acc, imported objects never trained on (`objects` split)",
    "meshes": "Acc, the imported-mesh training set's test split (families trained on, piles not)",
    "small": "Acc, the committed split (assets/datasets/table-1-test; tests/models.rs checks it)",
}


def acc_results(arch: str, acc: Path) -> dict[str, dict[str, Any] | None]:
    return {s: read_json(acc / f"{arch}-{s}.json") for s in ACC_LABELS}


def acc_lines(results: dict[str, dict[str, Any] | None]) -> list[str]:
    return [f"- {ACC_LABELS[split]}: {pct(res['acc'])}." for split, res in results.items() if res is not None]


def acc_record(arch: str, onnx: Path, results: dict[str, dict[str, Any] | None]) -> dict[str, Any]:
    record: dict[str, Any] = {"file": f"{arch}.onnx", "sha256": sha256(onnx) if onnx.is_file() else None}
    small = results.get("small")
    if small is not None:
        record["small"] = {"k": small["acc"]["k"], "n": small["acc"]["n"]}
    return record


RESCORED = "- Re-scored, not trained again:"


def rescored_line(dataset_cmd: str) -> str:
    return (f"{RESCORED} the Acc lines are on the current datasets (`{dataset_cmd}`, its objects split and the "
            "committed split); the file and its training are the earlier run's, as above.")


def trained_here(runs: Path, arch: str) -> bool:
    """Whether `runs` holds a training run of `arch`: its recipe, which train.py writes first. A
    bare folder (train-all.sh makes one for a network still waiting its turn) is no run, so the
    card and record of the file already there are kept or re-scored, not erased."""
    return (runs / arch / "recipe.json").is_file()


def rescored(
    arch: str, runs: Path, model_dir: Path, acc: Path, cards: dict[str, str], records: dict[str, Any], dataset_cmd: str
) -> tuple[str, dict[str, Any]] | None:
    """A model scored again without being trained again (new datasets, a new committed split):
    its previous card with the Acc lines replaced by the new ones, when there is no run folder,
    there are new accuracy files, and the file is the one the card describes; None otherwise."""
    results = acc_results(arch, acc)
    onnx = model_dir / f"{arch}.onnx"
    record = described(arch, model_dir, cards, records)
    if trained_here(runs, arch) or all(r is None for r in results.values()) or record is None:
        return None
    old = [ln for ln in cards[arch].rstrip("\n").split("\n") if not ln.startswith(("- Acc,", RESCORED))]
    paper = next((i for i, ln in enumerate(old) if ln.startswith("- The paper's Acc")), len(old))
    lines = old[:paper] + acc_lines(results) + [rescored_line(dataset_cmd)] + old[paper:]
    return "\n".join(lines) + "\n", with_training(acc_record(arch, onnx, results), record, cards[arch])


def with_training(new: dict[str, Any], old: dict[str, Any], card_text: str) -> dict[str, Any]:
    """`new` with the `training` of the record it replaces, or, for a record from before it was
    kept, as the card says (none for a card without a Recipe line: not trained)."""
    training = old.get("training") or training_from_card(card_text)
    return {**new, "training": training} if training is not None else new


def previous_cards(model_dir: Path) -> tuple[dict[str, str], dict[str, Any]]:
    """The cards of README.md by architecture (each from its `## ` heading to the next) and the
    records of models.json, as the last run of this module wrote them."""
    readme, record_file = model_dir / "README.md", model_dir / "models.json"
    cards: dict[str, str] = {}
    if readme.is_file():
        sections = readme.read_text().split("\n## ")[1:]
        for section in sections:
            for arch in ORDER:
                if section.startswith(f"{SOURCES[arch][0]} (`{arch}.onnx`)"):
                    cards[arch] = "## " + section.rstrip("\n") + "\n"
    records = read_json(record_file) or {}
    return cards, records


def kept(arch: str, runs: Path, model_dir: Path, acc: Path, cards: dict[str, str], records: dict[str, Any]) -> tuple[str, dict[str, Any]] | None:
    """The previous card and record of `arch` when nothing new was made for it and its file is
    the one they describe; None otherwise."""
    fresh = trained_here(runs, arch) or any((acc / f"{arch}-{s}.json").is_file() for s in ACC_LABELS)
    record = described(arch, model_dir, cards, records)
    if fresh or record is None:
        return None
    return cards[arch], with_training(record, record, cards[arch])


def described(arch: str, model_dir: Path, cards: dict[str, str], records: dict[str, Any]) -> dict[str, Any] | None:
    """The previous record of `arch` when it and a card describe the file there now (same
    sha256): what a card may be kept or re-scored from; None otherwise."""
    record = records.get(arch)
    if arch not in cards or record is None or record.get("sha256") != sha256(model_dir / f"{arch}.onnx"):
        return None
    return record


REFERENCE = "## The model-free reference (`antipodal`)"


def reference(acc: Path, model_dir: Path) -> str | None:
    """The section giving the model-free `antipodal` detector's Acc on the same splits (ACC_DIR's
    antipodal-<split>.json, which scripts/models.sh writes), so that each network's Acc can be
    read against what the geometry alone gives on these images; without such files, the section
    README.md already has (the datasets have not changed), or none."""
    results = acc_results("antipodal", acc)
    if all(r is None for r in results.values()):
        readme = model_dir / "README.md"
        text = readme.read_text() if readme.is_file() else ""
        start = text.find(REFERENCE)
        if start < 0:
            return None
        end = text.find("\n## ", start + len(REFERENCE))
        return text[start:end + 1 if end >= 0 else len(text)].rstrip("\n") + "\n"
    lines = [REFERENCE, "",
             "No training: the harness's model-free detector (`pmsgp accuracy --detector antipodal`), scored on "
             "the same splits as the networks, so that each network's Acc can be read against what the geometry "
             "alone gives on these images.", ""]  # fmt: skip
    # The committed split's label names tests/models.rs, which re-scores the networks, not this.
    labels = {**ACC_LABELS, "small": "Acc, the committed split (assets/datasets/table-1-test)"}
    lines += [f"- {labels[split]}: {pct(res['acc'])}." for split, res in results.items() if res is not None]
    return "\n".join(lines) + "\n"


def export_clash(arch: str, runs: Path, acc: Path) -> str | None:
    """Why the run folder cannot describe the exported file, or None: the export's record
    (`<acc>/<arch>-export.json`, pmsgp_train.export's output, which names the checkpoint's epoch)
    names another epoch than the one the run's log says best.pt holds. A training still running
    after the export would otherwise be carded as the file (scripts/models.sh cards a snapshot
    of the run taken with the export)."""
    export = read_json(acc / f"{arch}-export.json")
    best = best_epoch(runs / arch / "log.csv")
    if export is None or best is None or "epoch" not in export or int(export["epoch"]) == best[0]:
        return None
    return (f"{acc / f'{arch}-export.json'}: `epoch` {export['epoch']}, but {runs / arch / 'log.csv'} keeps "
            f"epoch {best[0]}: the run moved on after the export; export and card one snapshot of it")


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pmsgp_train.card", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", required=True, type=Path)
    p.add_argument("--models", required=True, type=Path)
    p.add_argument("--acc", required=True, type=Path)
    p.add_argument("--dataset-command", required=True, help="the command that made the training dataset")
    p.add_argument("--device-note", default="", help="appended to each card's training line")
    p.add_argument("--header", type=Path, help="Markdown put before the cards")
    a = p.parse_args(argv)
    head = a.header.read_text() if a.header else "# Trained grasp networks\n\n"
    ref = reference(a.acc, a.models)
    if ref is not None:
        head = head.rstrip("\n") + "\n\n" + ref + "\n"
    old_cards, old_records = previous_cards(a.models)
    cards, records = [], {}
    for arch in ORDER:
        if not (a.models / f"{arch}.onnx").is_file():
            continue
        old = kept(arch, a.runs, a.models, a.acc, old_cards, old_records) or rescored(
            arch, a.runs, a.models, a.acc, old_cards, old_records, a.dataset_command
        )
        if old is None and (clash := export_clash(arch, a.runs, a.acc)) is not None:
            print(f"python -m pmsgp_train.card: {clash}", file=sys.stderr)
            return 2
        text, record = old if old is not None else card(arch, a.runs, a.models, a.acc, a.dataset_command, a.device_note)
        cards.append(text)
        records[arch] = record
    (a.models / "README.md").write_text(head + "\n".join(cards))
    (a.models / "models.json").write_text(json.dumps(records, indent=2) + "\n")
    print(f"{a.models}: {len(cards)} model cards")
    return 0


if __name__ == "__main__":
    sys.exit(main())
