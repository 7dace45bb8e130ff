#!/usr/bin/env bash
# Trains the five Table I networks on the training dataset (scripts/dataset.sh's out/dataset)
# into out/runs/<arch>/, each resumable: run it again and every network carries on from its
# last epoch (pmsgp_train.train --resume continues exactly), a converged one is skipped. Then scripts/models.sh exports, scores and writes the model cards.
#
# DEVICE=cpu (default): each network is trained to convergence, not to a budget chosen in
# advance: the `cpu` recipe's epochs of 500 batches of 8 (4,000 samples, about one pass over the
# training images), until PATIENCE (default 5) epochs pass without a better validation
# (train.selection_key: the top grasp's survival through MGA on aligned views, then Acc), at
# most EPOCHS (default 100). One background process per network, all at once, each `nice` with
# THREADS (default 1) torch threads, its output in RUNS/<arch>/train.log; the script waits for
# them all. Interrupted, it loses at most one epoch per network: run it again.
# The CPU levers are chosen per network by measurement (python -m pmsgp_train.bench;
# scripts/train/README.md, "CPU levers"), and each is named on the model card:
#   grconvnet    the 16-channel published variant, channels-last, bf16 autocast (5.3x cheaper
#                than the paper's 32-channel fp32 network on these cores)
#   ggcnn, ggcnn2, fcgnet, se-resunet   fp32 as published: bf16 autocast with channels-last
#                was measured 2.8x (GG-CNN), 7.5x (GG-CNN2) and 4.4x (FCG-Net) slower here
# DEVICE=cuda: the paper's recipe (50 epochs x 1000 batches of 8) for all five, one after
# another. ARCHS="ggcnn grconvnet" trains only those.
# Validation holds VAL_IMAGES (default 200) training images out.
#
# Across machines (a machine's files may not outlive its session): SAVE=1 copies each run's
# record (pmsgp_train.record: the log, curve, recipe, best.pt's weights, and checkpoint.pt where
# it is at most 32 MB) to assets/training/<arch>/ for git, and trains nothing; a run folder
# without a checkpoint starts from its record when there is one, so the next machine resumes
# where the last one saved (the dataset it trains on comes back identical from its own label
# record, scripts/dataset.sh, so the manifest's sha256 the checkpoint names still matches).
set -euo pipefail
cd "$(dirname "$0")/.."
data=${DATA_DIR:-out/dataset}
runs=${RUNS_DIR:-out/runs}
device=${DEVICE:-cpu}
archs=${ARCHS:-grconvnet ggcnn ggcnn2 fcgnet se-resunet}
py=.venv-train/bin/python
[ -x "$py" ] || bash scripts/train/setup.sh
val=${VAL_IMAGES:-200}
levers() {
    case $1 in
        grconvnet) echo "--channels 16 --channels-last --precision bf16" ;;
        *) echo "" ;;
    esac
}
record=${TRAIN_RECORD:-assets/training}
if [ "${SAVE:-0}" = 1 ]; then
    for arch in $archs; do
        [ -f "$runs/$arch/checkpoint.pt" ] || continue
        PYTHONPATH=scripts/train "$py" -m pmsgp_train.record save --run "$runs/$arch" --to "$record/$arch"
    done
    exit 0
fi
for arch in $archs; do
    out="$runs/$arch"
    mkdir -p "$out"
    if [ ! -f "$out/checkpoint.pt" ] && [ -f "$record/$arch/RECORD.json" ]; then
        PYTHONPATH=scripts/train "$py" -m pmsgp_train.record restore --from "$record/$arch" --run "$out"
    fi
    resume=()
    [ -f "$out/checkpoint.pt" ] && resume=(--resume)
    if [ "$device" = cpu ]; then
        # shellcheck disable=SC2046
        PYTHONPATH=scripts/train nohup nice "$py" -m pmsgp_train.train --arch "$arch" --dataset "$data" \
            --out "$out" --recipe cpu --epochs "${EPOCHS:-100}" --batches-per-epoch "${BATCHES:-500}" \
            --patience "${PATIENCE:-5}" \
            --threads "${THREADS:-1}" $(levers "$arch") --val-images "$val" --quiet "${resume[@]}" \
            >> "$out/train.log" 2>&1 &
    else
        PYTHONPATH=scripts/train "$py" -m pmsgp_train.train --arch "$arch" --dataset "$data" --out "$out" \
            --recipe paper --device "$device" --val-images "$val" --quiet "${resume[@]}"
    fi
done
wait
