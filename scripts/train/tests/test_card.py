"""Model cards from a run folder and accuracy files."""

from __future__ import annotations

import json
from pathlib import Path

from pmsgp_train import card as C


def acc(k: int, n: int) -> dict:
    return {"acc": {"k": k, "n": n, "value": k / n, "ci95": [0.1, 0.9]}}


def folders(tmp_path: Path, run: str | None = None, dataset_command: str = "d") -> tuple[Path, Path, Path, list[str]]:
    """The runs, models and accuracy folders of a card test (with `run`'s run folder), and the
    card's arguments for them."""
    runs, models, accs = tmp_path / "runs", tmp_path / "models", tmp_path / "acc"
    for d in (runs / run if run else runs, models, accs):
        d.mkdir(parents=True)
    return runs, models, accs, ["--runs", str(runs), "--models", str(models), "--acc", str(accs), "--dataset-command", dataset_command]


def recipe(epochs_done: int, patience: int, wall_s: float) -> str:
    """A run's recipe.json of 20 planned epochs of 500 batches of 8."""
    return json.dumps({
        "recipe": {"epochs": 20, "batches_per_epoch": 500, "batch_size": 8, "lr": 0.001, "augment": True,
                   "dropout": 0.0, "depth": "stereo", "seed": 0, "validation": "train"},
        "epochs_done": epochs_done, "train_images": 2430, "val_images": 200, "device": "cpu", "threads": 2,
        "torch": "2.15.0", "wall_s": wall_s, "manifest_sha256": "ab" * 32,
        "argv": ["--arch", "ggcnn", "--patience", str(patience)],
    })  # fmt: skip


def test_a_card_lists_recipe_best_epoch_and_every_accuracy_and_models_json_keeps_the_small_split(tmp_path: Path) -> None:
    runs, models, accs, args = folders(tmp_path, "ggcnn", "scripts/dataset.sh")
    (models / "ggcnn.onnx").write_bytes(b"not really a model")
    (runs / "ggcnn" / "recipe.json").write_text(recipe(20, 2, 3600.0))
    (runs / "ggcnn" / "log.csv").write_text(
        "epoch,train_loss,val_loss,val_acc,seconds\n1,1,0.5,0.30,1\n2,1,0.4,0.45,1\n3,1,0.3,0.45,1\n4,1,0.2,0.40,1\n"
    )
    for split, (k, n) in {"test": (120, 300), "objects": (10, 40), "small": (17, 40)}.items():
        (accs / f"ggcnn-{split}.json").write_text(json.dumps(acc(k, n)))
    (models / "ggcnn-curve.svg").write_text("<svg/>")
    assert C.main(args) == 0
    text = (models / "README.md").read_text()
    assert "- Learning curve: `ggcnn-curve.svg`, per epoch in `ggcnn-log.csv`" in text
    assert "## GG-CNN (`ggcnn.onnx`)" in text and "70,196" in text
    assert "20 of 20 epochs x 500 batches of 8 (80,000 samples planned)" in text
    assert "Kept: epoch 3 (validation Acc 45.0 %)" in text, "ties go to the lower validation loss"
    assert "40.0 % [10.0, 90.0] (120 of 300)" in text and "(10 of 40)" in text and "(17 of 40)" in text
    assert "1.00 h" in text and "ab" * 32 in text
    assert "until 2 epochs pass with neither a better selection key nor a lower validation loss" in text
    assert "not converged: 0 of 2 epochs without a gain" in text, "epoch 4's loss is the lowest"
    assert "Deviations from the paper's recipe: at most 80,000 samples, 20 % of the public code's 400,000." in text
    record = json.loads((models / "models.json").read_text())
    assert record["ggcnn"]["small"] == {"k": 17, "n": 40} and len(record["ggcnn"]["sha256"]) == 64
    assert "ggcnn2" not in record, "only the models that are there"
    assert record["ggcnn"]["training"] == {
        "epochs": 20, "kept_epoch": 3, "samples": 80_000, "images": 2430, "patience": 2, "stalled": 0,
    }  # fmt: skip


def test_a_run_that_moved_on_after_the_export_is_refused_and_nothing_is_written(tmp_path: Path) -> None:
    runs, models, accs, args = folders(tmp_path, "ggcnn")
    (models / "ggcnn.onnx").write_bytes(b"exported at epoch 2")
    (runs / "ggcnn" / "recipe.json").write_text(recipe(3, 5, 3.0))
    # The training went on after the export: epoch 3 is better, the file holds epoch 2.
    (runs / "ggcnn" / "log.csv").write_text(
        "epoch,train_loss,val_loss,val_acc,seconds\n1,1,0.5,0.30,1\n2,1,0.4,0.45,1\n3,1,0.3,0.50,1\n"
    )
    (accs / "ggcnn-export.json").write_text(json.dumps({"epoch": 2}))
    assert C.main(args) == 2
    assert not (models / "README.md").exists() and not (models / "models.json").exists()
    # The snapshot taken with the export agrees, and is carded.
    (runs / "ggcnn" / "log.csv").write_text("epoch,train_loss,val_loss,val_acc,seconds\n1,1,0.5,0.30,1\n2,1,0.4,0.45,1\n")
    assert C.main(args) == 0
    assert "Kept: epoch 2 " in (models / "README.md").read_text()


def test_training_is_read_back_from_a_card_written_before_models_json_kept_it(tmp_path: Path) -> None:
    runs, models, accs, args = folders(tmp_path)
    (models / "ggcnn.onnx").write_bytes(b"model one")
    (models / "grconvnet.onnx").write_bytes(b"model two")
    fixed = ("## GG-CNN (`ggcnn.onnx`)\n\n- Recipe: 1 of 1 epochs x 300 batches of 8 (2,400 samples planned), Adam lr "
             "0.001, augmentation on, head dropout 0.0, depth `stereo`, seed 0; 317 training images, 40 validation "
             "images held out of the train split (`validation = train`).\n- Kept: epoch 1 (validation Acc 10.5 %).\n")
    patient = ("## GR-ConvNet (`grconvnet.onnx`)\n\n- Recipe: 4 of 100 epochs x 500 batches of 8 (400,000 samples "
               "planned), Adam lr 0.001; 4297 training images, 200 validation images.\n- Kept: epoch 3 (validation "
               "Acc 43.2 %).\n- Stopping: until 5 epochs pass with neither a better selection key nor a lower "
               "validation loss (`train.stalled_for`); not converged: 1 of 5 epochs without a gain when this card "
               "was written.\n")
    (models / "README.md").write_text("# Trained grasp networks\n\n" + fixed + "\n" + patient)
    (models / "models.json").write_text(json.dumps({
        "ggcnn": {"file": "ggcnn.onnx", "sha256": C.sha256(models / "ggcnn.onnx")},
        "grconvnet": {"file": "grconvnet.onnx", "sha256": C.sha256(models / "grconvnet.onnx")},
    }))  # fmt: skip
    # GG-CNN is scored again (the re-scored path), GR-ConvNet kept as it is.
    (accs / "ggcnn-small.json").write_text(json.dumps(acc(9, 40)))
    assert C.main(args) == 0
    record = json.loads((models / "models.json").read_text())
    assert record["ggcnn"]["training"] == {
        "epochs": 1, "kept_epoch": 1, "samples": 2400, "images": 317, "patience": None, "stalled": 0,
    }, "a fixed epoch count has no patience"  # fmt: skip
    assert record["grconvnet"]["training"] == {
        "epochs": 4, "kept_epoch": 3, "samples": 16_000, "images": 4297, "patience": 5, "stalled": 1,
    }  # fmt: skip
    assert C.training_from_card(patient.replace("not converged: 1 of", "converged"))["stalled"] == 5
    assert C.training_from_card("## GG-CNN\n\n- Not trained: no run folder.\n") is None


def test_a_model_without_a_run_keeps_its_card_while_its_file_is_unchanged(tmp_path: Path) -> None:
    runs, models, accs, args = folders(tmp_path)
    (models / "ggcnn.onnx").write_bytes(b"model one")
    (models / "grconvnet.onnx").write_bytes(b"model two")
    (accs / "ggcnn-small.json").write_text(json.dumps(acc(8, 40)))
    (accs / "grconvnet-small.json").write_text(json.dumps(acc(7, 40)))
    assert C.main(args) == 0
    first = (models / "README.md").read_text()
    assert "(7 of 40)" in first
    # The working files of grconvnet are gone; ggcnn is scored again with a new result.
    (accs / "grconvnet-small.json").unlink()
    (accs / "ggcnn-small.json").write_text(json.dumps(acc(9, 40)))
    assert C.main(args) == 0
    text = (models / "README.md").read_text()
    record = json.loads((models / "models.json").read_text())
    assert "(9 of 40)" in text and "(8 of 40)" not in text, "a model with new results gets a new card"
    assert "(7 of 40)" in text and record["grconvnet"]["small"] == {"k": 7, "n": 40}, "the other card is kept"
    assert text.index("## GG-CNN (") < text.index("## GR-ConvNet ("), "cards stay in Table I's order"
    # Scored again on a new committed split without a run: the card keeps its other lines and
    # says so, its Acc line and record are the new ones; doing it twice adds nothing twice.
    (accs / "grconvnet-small.json").write_text(json.dumps(acc(11, 40)))
    for _ in range(2):
        assert C.main(args) == 0
        text = (models / "README.md").read_text()
        section = text[text.index("## GR-ConvNet ("):]
        assert "(11 of 40)" in section and "(7 of 40)" not in section
        assert section.count(C.RESCORED) == 1 and section.count("- Acc,") == 1
        assert "Not trained: no run folder" in section, "the earlier card's lines are kept"
        assert section.index("(11 of 40)") < section.index("The paper's Acc")
        assert json.loads((models / "models.json").read_text())["grconvnet"]["small"] == {"k": 11, "n": 40}
    (accs / "grconvnet-small.json").unlink()
    # A changed file without a run must not keep a card that describes another file.
    (models / "grconvnet.onnx").write_bytes(b"another model")
    assert C.main(args) == 0
    text = (models / "README.md").read_text()
    record = json.loads((models / "models.json").read_text())
    assert "(7 of 40)" not in text and "Not trained: no run folder" in text
    assert "small" not in record["grconvnet"]


def test_a_bare_run_folder_waiting_its_turn_keeps_the_card_it_would_erase(tmp_path: Path) -> None:
    runs, models, accs, args = folders(tmp_path)
    (models / "ggcnn2.onnx").write_bytes(b"an earlier model")
    (accs / "ggcnn2-small.json").write_text(json.dumps(acc(5, 40)))
    assert C.main(args) == 0
    # train-all.sh made ggcnn2's folder before its training began; the file is scored again.
    (runs / "ggcnn2").mkdir()
    (accs / "ggcnn2-small.json").write_text(json.dumps(acc(6, 40)))
    assert C.main(args) == 0
    section = (models / "README.md").read_text().split("## GG-CNN2 (")[1]
    assert section.count(C.RESCORED) == 1, "scored again, as without the folder"
    assert "(6 of 40)" in section and "(5 of 40)" not in section


def test_deviations_name_every_lever() -> None:
    r = {"epochs": 50, "batches_per_epoch": 1000, "batch_size": 8, "augment": True}
    assert C.deviations(r) == ["none"]
    d = C.deviations({**r, "epochs": 100, "batches_per_epoch": 250, "channels": 16, "precision": "bf16", "channels_last": True})
    assert d[0].startswith("at most 200,000 samples, 50 %")
    assert any("channel size 16" in x for x in d) and any("bf16" in x for x in d) and any("channels-last" in x for x in d)
    # Where the angle and width are taught: "all" is the public code's, "grasps" a deviation.
    assert C.deviations({**r, "regression": "all"}) == ["none"]
    assert any("only inside the positive rectangles" in x for x in C.deviations({**r, "regression": "grasps"}))


def test_a_plateau_with_a_cut_left_is_not_convergence_and_the_card_says_the_cuts_made(tmp_path: Path) -> None:
    r = {"epochs": 100, "batches_per_epoch": 500, "batch_size": 8, "lr": 0.001, "augment": True, "lr_cuts": 1}
    recipe = {"recipe": r, "epochs_done": 4, "train_images": 10, "argv": ["--patience", "2"]}
    log = tmp_path / "log.csv"
    head = "epoch,train_loss,val_loss,val_acc,val_mga,seconds,val_plan,lr\n"
    # Two epochs past the best at the base rate: a plain run would stop, this one cuts next.
    log.write_text(head + "1,1,0.5,0.4,0.1,1,0.2,0.001\n2,1,0.6,0.3,0.1,1,0.1,0.001\n3,1,0.7,0.3,0.1,1,0.1,0.001\n")
    text = C.stopping(recipe, log)
    assert "(`--lr-cuts`: 0 of 1 made)" in text and "not converged: 1 of 2 epochs" in text
    assert C.training_record(recipe, log)["stalled"] == 1
    # After the cut the patience counts afresh; two more epochs without a gain end the run.
    log.write_text(log.read_text() + "4,1,0.8,0.3,0.1,1,0.1,0.0001\n")
    assert "not converged: 1 of 2 epochs" in C.stopping(recipe, log) and "1 of 1 made" in C.stopping(recipe, log)
    log.write_text(log.read_text() + "5,1,0.9,0.3,0.1,1,0.1,0.0001\n")
    assert C.stopping(recipe, log).endswith("; converged")
    # Without cuts the same first three epochs are a converged run.
    plain = tmp_path / "plain.csv"
    plain.write_text("".join(log.read_text().splitlines(keepends=True)[:4]))
    assert C.stopping({**recipe, "recipe": {**r, "lr_cuts": 0}}, plain).endswith("; converged")
    assert any("cut x0.1 at a plateau, up to 1 times" in x for x in C.deviations(r))


def test_the_model_free_reference_is_written_from_its_scores_and_kept_without_them(tmp_path: Path) -> None:
    runs, models, accs, args = folders(tmp_path)
    (models / "ggcnn.onnx").write_bytes(b"model one")
    (accs / "ggcnn-small.json").write_text(json.dumps(acc(8, 40)))
    (accs / "antipodal-test.json").write_text(json.dumps(acc(241, 466)))
    (accs / "antipodal-small.json").write_text(json.dumps(acc(17, 40)))
    assert C.main(args) == 0
    text = (models / "README.md").read_text()
    ref = text[text.index(C.REFERENCE):text.index("## GG-CNN (")]
    assert "(241 of 466)" in ref and "(17 of 40)" in ref and "objects" not in ref
    assert "(8 of 40)" not in ref, "the network's own Acc is on its card"
    # Scored again without the reference's files: the section stays, once.
    for f in accs.glob("antipodal-*.json"):
        f.unlink()
    assert C.main(args) == 0
    again = (models / "README.md").read_text()
    assert again.count(C.REFERENCE) == 1 and "(241 of 466)" in again
    assert again.index(C.REFERENCE) < again.index("## GG-CNN (")


def test_a_fine_tune_records_the_training_its_weights_started_from(tmp_path: Path) -> None:
    earlier = tmp_path / "procedural" / "grconvnet"
    earlier.mkdir(parents=True)
    (earlier / "recipe.json").write_text(json.dumps(
        {"recipe": {"batches_per_epoch": 250, "batch_size": 8}, "train_images": 4297, "epochs_done": 16}))
    r = {"epochs": 100, "batches_per_epoch": 500, "batch_size": 8, "lr": 0.001, "augment": True,
         "init": str(earlier / "best.pt"), "init_epoch": 10}
    recipe = {"recipe": r, "epochs_done": 1, "train_images": 4829, "argv": ["--patience", "5"]}
    log = tmp_path / "log.csv"
    log.write_text("epoch,train_loss,val_loss,val_acc,val_mga,seconds,val_plan,lr\n1,1,0.5,0.4,0.1,1,0.2,0.001\n")
    record = C.training_record(recipe, log)
    # The earlier run's own batches (250 of 8), not the fine-tune's 500, and its images.
    assert record["start"] == {"epoch": 10, "samples": 20_000, "images": 4297}
    assert record["samples"] == 4000 and record["images"] == 4829
    # The earlier run's recipe gone: its epochs sized as the fine-tune's, its images unknown.
    (earlier / "recipe.json").unlink()
    assert C.training_record(recipe, log)["start"] == {"epoch": 10, "samples": 40_000, "images": None}
    # A run from its seed has no start at all (the report's cell stays as it was).
    seeded = {**recipe, "recipe": {k: v for k, v in r.items() if k not in ("init", "init_epoch")}}
    assert "start" not in C.training_record(seeded, log)
