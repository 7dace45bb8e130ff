#!/usr/bin/env bash
# Trains the five Table I networks on the training dataset (scripts/dataset.sh's out/dataset)
# into out/runs/<arch>/, one after another, each resumable: run it again and every network
# carries on from its last epoch (pmsgp_train.train --resume continues exactly), a finished one
# is skipped. Then scripts/models.sh exports, scores and writes the model cards.
#
# DEVICE=cpu (default) trains the reduced CPU budgets below; DEVICE=cuda the paper's recipe
# (50 epochs x 1000 batches of 8) for all five. ARCHS="ggcnn grconvnet" trains only those.
#
# CPU budgets (samples = epochs x batches x 8), sized from the measured cost per sample on
# these 2 cores (scripts/train/README.md) to about 1 to 2 hours each:
#   ggcnn, ggcnn2   the `cpu` recipe: 20 x 500  (80,000 samples, about 1 h each)
#   grconvnet       10 x 250 (20,000 samples, about 2.2 h at 399 ms)
#   fcgnet           8 x 250 (16,000 samples, about 2.3 h at about 510 ms)
#   se-resunet       4 x 250  (8,000 samples, about 2 h at about 890 ms)
# The architectures never change; only the number of samples does (the model cards say which).
set -euo pipefail
cd "$(dirname "$0")/.."
data=${DATA_DIR:-out/dataset}
runs=${RUNS_DIR:-out/runs}
device=${DEVICE:-cpu}
archs=${ARCHS:-ggcnn grconvnet ggcnn2 fcgnet se-resunet}
py=.venv-train/bin/python
[ -x "$py" ] || bash scripts/train/setup.sh
budget() {
    if [ "$device" != cpu ]; then echo "--recipe paper --device $device"; return; fi
    case $1 in
        ggcnn | ggcnn2) echo "--recipe cpu" ;;
        grconvnet) echo "--recipe cpu --epochs 10 --batches-per-epoch 250" ;;
        fcgnet) echo "--recipe cpu --epochs 8 --batches-per-epoch 250" ;;
        se-resunet) echo "--recipe cpu --epochs 4 --batches-per-epoch 250" ;;
    esac
}
for arch in $archs; do
    out="$runs/$arch"
    resume=()
    [ -f "$out/checkpoint.pt" ] && resume=(--resume)
    # shellcheck disable=SC2046
    PYTHONPATH=scripts/train "$py" -m pmsgp_train.train --arch "$arch" --dataset "$data" --out "$out" \
        $(budget "$arch") --quiet "${resume[@]}"
done
