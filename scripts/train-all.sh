#!/usr/bin/env bash
# Trains the five Table I networks on the training dataset (scripts/dataset.sh's out/dataset)
# into out/runs/<arch>/, one after another, each resumable: run it again and every network
# carries on from its last epoch (pmsgp_train.train --resume continues exactly), a finished one
# is skipped. Then scripts/models.sh exports, scores and writes the model cards.
#
# DEVICE=cpu (default) trains a CPU budget (BUDGET below); DEVICE=cuda the paper's recipe
# (50 epochs x 1000 batches of 8) for all five. ARCHS="ggcnn grconvnet" trains only those.
#
# CPU budgets (samples = epochs x batches x 8), from the measured cost per sample on these
# 2 cores (scripts/train/README.md: GG-CNN 42 ms, GR-ConvNet 399 ms, FCG-Net about 510 ms,
# SE-ResUNet about 890 ms):
#   BUDGET=session (default): all five in about 90 minutes, so the dataset, the training and the
#     export fit one 3-hour working session on a machine whose working files do not outlive it.
#     Measured in training (2026-12-17), a step costs about 3 times the table's figures (GG-CNN
#     135 ms per sample with data loading, the model's forward and backward 90 % of it;
#     GR-ConvNet about 1.1 s), so GR-ConvNet, which PMSGP runs, gets most of the time:
#       grconvnet       2 x 150 (2,400 samples, 0.6 % of the paper's 400,000)
#       ggcnn           2 x 300 (4,800 samples, 1.2 %)
#       ggcnn2          1 x 300 (2,400 samples)
#       fcgnet          1 x 40    (320 samples)
#       se-resunet      1 x 20    (160 samples)
#   BUDGET=long: about 9 hours, resumable across sessions where out/ survives:
#       ggcnn, ggcnn2   the `cpu` recipe, 20 x 500 (80,000)
#       grconvnet       10 x 250 (20,000)
#       fcgnet           8 x 250 (16,000)
#       se-resunet       4 x 250  (8,000)
# The architectures never change; only the number of samples does (the model cards say which).
# Validation holds VAL_IMAGES (default 40) training images out.
set -euo pipefail
cd "$(dirname "$0")/.."
data=${DATA_DIR:-out/dataset}
runs=${RUNS_DIR:-out/runs}
device=${DEVICE:-cpu}
archs=${ARCHS:-grconvnet ggcnn ggcnn2 fcgnet se-resunet}
py=.venv-train/bin/python
[ -x "$py" ] || bash scripts/train/setup.sh
budget=${BUDGET:-session}
val=${VAL_IMAGES:-40}
budget() {
    if [ "$device" != cpu ]; then echo "--recipe paper --device $device"; return; fi
    case $budget:$1 in
        session:ggcnn) echo "--recipe cpu --epochs 2 --batches-per-epoch 300" ;;
        session:ggcnn2) echo "--recipe cpu --epochs 1 --batches-per-epoch 300" ;;
        session:grconvnet) echo "--recipe cpu --epochs 2 --batches-per-epoch 150" ;;
        session:fcgnet) echo "--recipe cpu --epochs 1 --batches-per-epoch 40" ;;
        session:se-resunet) echo "--recipe cpu --epochs 1 --batches-per-epoch 20" ;;
        long:ggcnn | long:ggcnn2) echo "--recipe cpu" ;;
        long:grconvnet) echo "--recipe cpu --epochs 10 --batches-per-epoch 250" ;;
        long:fcgnet) echo "--recipe cpu --epochs 8 --batches-per-epoch 250" ;;
        long:se-resunet) echo "--recipe cpu --epochs 4 --batches-per-epoch 250" ;;
    esac
}
case $budget in session | long) ;; *) echo "train-all: BUDGET=$budget: session or long" >&2; exit 2 ;; esac
for arch in $archs; do
    out="$runs/$arch"
    resume=()
    [ -f "$out/checkpoint.pt" ] && resume=(--resume)
    # shellcheck disable=SC2046
    PYTHONPATH=scripts/train "$py" -m pmsgp_train.train --arch "$arch" --dataset "$data" --out "$out" \
        $(budget "$arch") --val-images "$val" --quiet "${resume[@]}"
done
