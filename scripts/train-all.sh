#!/usr/bin/env bash
# Trains the five Table I networks on the training dataset (scripts/dataset.sh's out/dataset)
# into out/runs/<arch>/, each resumable: run it again and every network carries on from its
# last epoch (pmsgp_train.train --resume continues exactly), a converged one is skipped. Then scripts/models.sh exports, scores and writes the model cards.
#
# DEVICE=cpu (default): each network is trained to convergence, not to a budget chosen in
# advance: the `cpu` recipe's epochs of 500 batches of 8 (4,000 samples, about one pass over the
# training images), until PATIENCE (default 5) epochs pass with neither a better selection key
# (train.selection_key: the planner's top grasp right and, on aligned views, through MGA, then
# Acc) nor a lower validation loss (train.stalled_for: the shares are over 200 views, noisy), at
# most EPOCHS (default 100); the first LR_CUTS (default 1) such plateaus cut the learning rate
# tenfold instead of stopping (train.plateau_step; at Adam's 1e-3 the validation shares swung
# 5-9 points epoch to epoch: scripts/train/README.md, "Deviations from the public code"). One
# background process per network, `nice`, THREADS (default 1) torch threads each, its output in
# RUNS/<arch>/train.log; JOBS of them at once (default: the machine's cores), taken in ARCHS order (default: PMSGP's GR-ConvNet first, then the cheap
# GG-CNNs, then the expensive FCG-Net and SE-ResUNet), the next started when one converges; the
# script waits for them all. A second queue may run beside the first (say ARCHS=ggcnn2 JOBS=1, to
# give a third network a share of the cores): a network another process is training is skipped. Interrupted, it loses at most the last two minutes of each network's
# training (train.py's partial.pt within an epoch): run it again.
# The CPU levers are chosen per network by measurement (python -m pmsgp_train.bench;
# scripts/train/README.md, "CPU levers"), and each is named on the model card:
#   grconvnet    the 16-channel published variant, channels-last (fp32)
#   ggcnn, ggcnn2    channels-last (fp32): 1.6x and 1.35x cheaper than contiguous on one thread
#   fcgnet, se-resunet   fp32, at a 112 input inside the 224 contract (--input-size 112: the
#                        input average-pooled 2x2, the maps upsampled back; a fifth of their 224
#                        step's cost, which put convergence days away: scripts/train/README.md,
#                        "Input resolution")
# The angle and width maps are taught only inside the positive rectangles (REGRESSION, default
# grasps; `all` is the public code's every pixel, which on these sparse labels taught a constant
# angle: scripts/train/README.md, "Where the angle and width are taught"); part of the recipe.
# bf16 autocast is not used: it pays only on a CPU with bf16 units (avx512_bf16 or AMX), and a
# machine here may have none (AVX2 only, 2026-12-22: GR-ConvNet-16 10x slower in bf16), while a
# run's precision cannot change when it is resumed on another machine.
# DEVICE=cuda: the paper's recipe (50 epochs x 1000 batches of 8) for all five, JOBS (default 5)
# at once on the one GPU, each with WORKERS (default 2) data-loading processes (a batch of 8 at
# 224 leaves a GPU mostly idle, so the five share it), in bf16 autocast with channels-last
# (native there; named on the cards as deviations). EPOCHS and BATCHES shorten it. ARCHS="ggcnn grconvnet" trains only those.
# PYTHON (default .venv-train/bin/python) names another interpreter with the training packages,
# e.g. a GPU machine's own python3 with PyTorch.
# Validation holds VAL_IMAGES (default 200) training images out.
# EXTRA_DATA (space-separated dataset folders, e.g. out/dataset-meshes) are trained on beside
# DATA_DIR, their train splits pooled (pmsgp_train.train --dataset, repeated). INIT_RUNS (a runs
# folder or a training record, e.g. assets/training) starts each network that has no checkpoint
# yet from INIT_RUNS/<arch>/best.pt (--init: fine-tuning, named on the card; a network with no
# best.pt there starts from its seed); a resumed run keeps the start it had.
# The fine-tuning of issue 28 on the imported-mesh training set (scripts/background.sh):
#   EXTRA_DATA=out/dataset-meshes INIT_RUNS=assets/training RUNS_DIR=out/runs-meshes \
#       TRAIN_RECORD=assets/training-meshes scripts/train-all.sh
#
# Across machines (a machine's files may not outlive its session): SAVE=1 copies each run's
# record (pmsgp_train.record: the log, curve, recipe, best.pt's weights, and checkpoint.pt,
# each where it is at most 20 MB: not SE-ResUNet's weights nor FCG-Net's or SE-ResUNet's state) to assets/training/<arch>/ for git, and trains nothing; a run folder
# without a checkpoint starts from its record when there is one, so the next machine resumes
# where the last one saved (the dataset it trains on comes back identical from its own label
# record, scripts/dataset.sh, so the manifest's sha256 the checkpoint names still matches).
set -euo pipefail
cd "$(dirname "$0")/.."
data=${DATA_DIR:-out/dataset}
runs=${RUNS_DIR:-out/runs}
device=${DEVICE:-cpu}
archs=${ARCHS:-grconvnet ggcnn ggcnn2 fcgnet se-resunet}
if [ "$device" = cpu ]; then jobs=${JOBS:-$(nproc)}; else jobs=${JOBS:-5}; fi
py=${PYTHON:-.venv-train/bin/python}
data_args=(--dataset "$data")
for d in ${EXTRA_DATA:-}; do data_args+=(--dataset "$d"); done
[ -n "${PYTHON:-}" ] || [ -x "$py" ] || bash scripts/train/setup.sh
val=${VAL_IMAGES:-200}
levers() {
    # On a GPU: bf16 autocast (native on Ampere and later) and channels-last for all five.
    [ "$device" = cpu ] || { echo "--precision bf16 --channels-last"; return; }
    case $1 in
        grconvnet) echo "--channels 16 --channels-last" ;;
        ggcnn | ggcnn2) echo "--channels-last" ;;
        fcgnet | se-resunet) echo "--input-size 112" ;;
        *) echo "" ;;
    esac
}
record=${TRAIN_RECORD:-assets/training}
if [ "${SAVE:-0}" = 1 ]; then
    for arch in $archs; do
        [ -f "$runs/$arch/checkpoint.pt" ] || [ -f "$runs/$arch/partial.pt" ] || continue
        PYTHONPATH=scripts/train "$py" -m pmsgp_train.record save --run "$runs/$arch" --to "$record/$arch"
    done
    exit 0
fi
# Each training at niceness 10 (background work), not 10 more than this script's own: run as
# `nohup nice scripts/train-all.sh` it would otherwise sit at 19, starved by any other
# background job (measured: 8 % of a core beside a niced dataset).
here=$(nice)
lower=$((here < 10 ? 10 - here : 0))
for arch in $archs; do
    # At most JOBS trainings at once: wait for one to end before starting the next. Before the
    # checks below, so they see the run folder as it is when this training starts (a second
    # queue may have started this network, or saved epochs into it, while this one waited).
    while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || true; done
    out="$runs/$arch"
    mkdir -p "$out"
    # A network another queue is training (train.py holds its run's train.lock) is skipped,
    # so two queues can share the machine's cores without resuming one run twice.
    if ! flock -n "$out/train.lock" true; then
        echo "train-all.sh: $arch is being trained by another process ($out/train.lock); skipped"
        continue
    fi
    if [ ! -f "$out/checkpoint.pt" ] && [ ! -f "$out/partial.pt" ] && [ -f "$record/$arch/RECORD.json" ]; then
        PYTHONPATH=scripts/train "$py" -m pmsgp_train.record restore --from "$record/$arch" --run "$out"
    fi
    resume=()
    { [ -f "$out/checkpoint.pt" ] || [ -f "$out/partial.pt" ]; } && resume=(--resume)
    init=()
    if [ -n "${INIT_RUNS:-}" ] && [ ${#resume[@]} = 0 ]; then
        if [ -f "$INIT_RUNS/$arch/best.pt" ]; then
            init=(--init "$INIT_RUNS/$arch/best.pt")
        else
            echo "train-all.sh: no $INIT_RUNS/$arch/best.pt: $arch starts from its seed"
        fi
    fi
    if [ "$device" = cpu ]; then
        # shellcheck disable=SC2046
        PYTHONPATH=scripts/train nice -n "$lower" "$py" -m pmsgp_train.train --arch "$arch" "${data_args[@]}" \
            --out "$out" --recipe cpu --epochs "${EPOCHS:-100}" --batches-per-epoch "${BATCHES:-500}" \
            --patience "${PATIENCE:-5}" --lr-cuts "${LR_CUTS:-1}" --regression "${REGRESSION:-grasps}" \
            --threads "${THREADS:-1}" $(levers "$arch") --val-images "$val" --quiet "${resume[@]}" "${init[@]}" \
            >> "$out/train.log" 2>&1 &
    else
        # shellcheck disable=SC2046
        epochs=()
        [ -n "${EPOCHS:-}" ] && epochs=(--epochs "$EPOCHS" --batches-per-epoch "${BATCHES:-1000}")
        PYTHONPATH=scripts/train "$py" -m pmsgp_train.train --arch "$arch" "${data_args[@]}" --out "$out" \
            --recipe paper --device "$device" --workers "${WORKERS:-2}" "${epochs[@]}" $(levers "$arch") \
            --regression "${REGRESSION:-grasps}" \
            --val-images "$val" --quiet "${resume[@]}" "${init[@]}" >> "$out/train.log" 2>&1 &
    fi
done
wait
