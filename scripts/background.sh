#!/usr/bin/env bash
# Starts, or carries on, issue 28's long background work on this machine, in the order it needs:
# the training dataset's pictures (remade from its label record on a machine without them, by the
# build that labelled it), then the imported-object test split beside what follows; the
# imported-mesh training set (out/dataset-meshes, its own build); then the trainings, four at a
# time (TRAIN_JOBS) in train-all.sh's order (PMSGP's GR-ConvNet first, the next when one
# converges), on both training sets together, each network fine-tuned from its run on the
# procedural set (assets/training's best.pt; scripts/train/README.md, "Imported meshes to train
# on") into out/runs-meshes. Everything resumes where the last machine saved (the label records
# in assets/datasets, the training records in assets/training-meshes). Safe to run again: a finished image is not labelled again, a
# converged network is skipped; but do not start a second copy while one runs.
#   scripts/background.sh           start it; the log is out/background.log
#   SAVE=1 scripts/background.sh    before a session ends: save every record for git (commit them)
#   An unfinished reference rebuild in out/reference-run is resumed beside them (REFERENCE=0: not).
# The trainings run at niceness 10, the objects split at 15, so the trainings get the cores first.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${SAVE:-0}" = 1 ]; then
    [ ! -d out/runs ] || scripts/train-all.sh
    [ ! -d out/runs-meshes ] || RUNS_DIR=out/runs-meshes TRAIN_RECORD=assets/training-meshes scripts/train-all.sh
    [ ! -f out/dataset-objects/dataset.json ] || OBJECTS=1 scripts/dataset.sh
    [ ! -f out/dataset-meshes/dataset.json ] || MESHES=1 scripts/dataset.sh
    [ ! -f out/dataset-meshes2/dataset.json ] || MESHES=2 scripts/dataset.sh
    exit 0
fi
export SAVE=0
# Any dataset's kept binary (out/dataset*.pmsgp, scripts/dataset.sh) at work, or a training.
if pgrep -f 'pmsgp_train.train|/dataset[-a-z0-9]*\.pmsgp dataset' >/dev/null; then
    echo "background.sh: a training or dataset is already running (pgrep -af pmsgp)" >&2
    exit 2
fi
scripts/setup.sh
scripts/train/setup.sh
mkdir -p out
nohup nice -n 10 bash -c '
    set -e
    RESUME=1 scripts/dataset.sh
    # A new objects split (no record yet) is made by the binary of the training split, so both
    # hold the labels of one build; beside the trainings, below them.
    OBJECTS=1 RESUME=1 PMSGP_BIN=out/dataset.pmsgp nice -n 5 scripts/dataset.sh &
    # The imported-mesh training set, by the build that has --mesh-split (its own record).
    MESHES=1 RESUME=1 scripts/dataset.sh
    # The second imported-mesh training set (ten more families, mostly piles), by the build of
    # the first, beside the trainings at their priority: the networks fine-tune on it once it is
    # made (scripts/train/README.md, "New families"), so it goes first as data does.
    MESHES=2 RESUME=1 PMSGP_BIN=out/dataset-meshes.pmsgp scripts/dataset.sh &
    # One queue of four workers in train-all.sh order (GR-ConvNet, GG-CNN, GG-CNN2, then the
    # expensive two): when one network converges the next starts at once. Four on two cores
    # share them evenly, so the cheap GG-CNN2 learns beside the long GR-ConvNet-16 instead of
    # waiting sessions for a free core (scripts/train/README.md, "The cost of convergence"), and
    # the long epochs of FCG-Net and SE-ResUNet (35 and 65 minutes at their 112 input beside three
    # others) start without waiting for one of them to converge
    # (sessions 34-36 ran it in a second queue by hand for that). No apostrophes in this block:
    # it is one single-quoted string.
    EXTRA_DATA=out/dataset-meshes INIT_RUNS=assets/training RUNS_DIR=out/runs-meshes \
        TRAIN_RECORD=assets/training-meshes JOBS=${TRAIN_JOBS:-4} scripts/train-all.sh
    wait
' >> out/background.log 2>&1 &
echo "background.sh: started (pid $!); progress in out/background.log, out/runs-meshes/*/log.csv"
# A reference rebuild (scripts/reference.sh) cut short by the end of a session carries on too,
# with the binary it started with; REFERENCE=0 leaves it. It is done once its tables.md is there.
if [ "${REFERENCE:-1}" = 1 ] && [ -x out/reference-run/pmsgp ] && [ ! -f out/reference-run/tables.md ] \
    && ! pgrep -f 'reference-run/pmsgp reproduce' >/dev/null; then
    RESUME=1 nohup scripts/reference.sh >> out/reference.log 2>&1 &
    echo "background.sh: the reference rebuild resumed (pid $!); progress in out/reference.log"
fi
