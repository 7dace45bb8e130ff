#!/usr/bin/env bash
# The five Table I networks with the paper's recipe on one NVIDIA GPU, from the repository alone
# (issue 28, part 7): the machine this workplace lends (one H100, 16 cores, PyTorch in its
# python3, no network, no cargo) gets the checkout, and this script leaves OUT/<arch>.onnx to
# commit (`scripts/models.sh` then scores them and writes the cards, on any machine).
#
#   here:  scripts/gpu-train.sh --pack          writes .device/pmsgp.xz (3.8 MB): the binary of
#                                               the build that labelled the dataset, stripped
#   there: scripts/gpu-train.sh [OUT]           (default out/gpu); carry `.device`
#
# 1. The dataset's pictures, remade from the committed label record (assets/datasets/
#    train-labels: every image's labels, 13 MB) by that build (`scripts/dataset.sh` with
#    RESUME=1: each pile settles again and is seen again, no grasp is executed, and every view
#    is checked against its manifest row before its labels are trusted), on every core. The
#    build is the label record's because a resumed dataset refuses any other (its piles could
#    differ); no cargo is needed there.
# 2. The five trainings at once on the GPU (`DEVICE=cuda scripts/train-all.sh`: the paper's 50
#    epochs of 1,000 batches of 8, bf16 autocast and channels-last, WORKERS loaders each).
#    EPOCHS and BATCHES shorten them (a smoke run: EPOCHS=1 BATCHES=20).
# 3. Each best.pt exported to OUT/<arch>.onnx (fp32; SE-ResUNet fp16, to stay under 16 MiB as
#    the issue asks of every file where it can).
# The wall time of each step goes to OUT/times.txt, and everything the steps print to
# OUT/log.txt. DATA_DIR skips step 1 for a dataset already made. DEVICE=cpu runs the same steps
# on the CPU: the plumbing's own test (tests/test_gpu_script.py, on a 12-image dataset), nothing else.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = --pack ]; then
    [ -x out/dataset.pmsgp ] || { echo "gpu-train.sh: out/dataset.pmsgp missing: run RESUME=1 scripts/dataset.sh once here" >&2; exit 2; }
    mkdir -p .device
    grep -qx '/.device/' .git/info/exclude 2>/dev/null || echo /.device/ >> .git/info/exclude
    strip -o .device/pmsgp out/dataset.pmsgp
    xz -9 -f .device/pmsgp
    ls -l .device/pmsgp.xz
    exit 0
fi
out=${1:-out/gpu}
device=${DEVICE:-cuda}
py=${PYTHON:-python3}
mkdir -p "$out"
log="$out/log.txt"
times="$out/times.txt"
: > "$times"
step() {
    local name=$1 t0
    shift
    t0=$(date +%s)
    "$@" >> "$log" 2>&1
    echo "$name $(($(date +%s) - t0)) s" | tee -a "$times"
}
if [ "$device" != cpu ]; then
    "$py" -c 'import torch, sys; sys.exit(0 if torch.cuda.is_available() else 1)' \
        || { echo "gpu-train.sh: $py's torch sees no GPU; DEVICE=cpu runs the plumbing on the CPU" >&2; exit 2; }
fi
"$py" -c 'import skimage, tifffile, PIL, tqdm, onnx, onnxruntime' \
    || { echo "gpu-train.sh: $py lacks a training package (scripts/train/pyproject.toml)" >&2; exit 2; }
if [ -n "${DATA_DIR:-}" ]; then
    data=$DATA_DIR # a dataset made elsewhere (carried, or a small one for the plumbing's test)
else
    data="$out/dataset"
    if [ ! -x "$data.pmsgp" ]; then
        if [ -f .device/pmsgp.xz ]; then
            xz -d -c .device/pmsgp.xz > "$data.pmsgp"
            chmod +x "$data.pmsgp"
        elif [ -x out/dataset.pmsgp ]; then
            cp out/dataset.pmsgp "$data.pmsgp"
        fi
    fi
    step dataset env DATA_DIR="$data" RESUME=1 scripts/dataset.sh
fi
runs="$out/runs"
step train env DEVICE="$device" PYTHON="$py" DATA_DIR="$data" RUNS_DIR="$runs" TRAIN_RECORD="$out/none" \
    scripts/train-all.sh
for arch in ${ARCHS:-grconvnet ggcnn ggcnn2 fcgnet se-resunet}; do
    [ -f "$runs/$arch/best.pt" ] || { echo "$arch: no best.pt" | tee -a "$times"; continue; }
    fp16=()
    [ "$arch" = se-resunet ] && fp16=(--fp16)
    step "export-$arch" env PYTHONPATH=scripts/train "$py" -m pmsgp_train.export \
        --checkpoint "$runs/$arch/best.pt" --out "$out/$arch.onnx" "${fp16[@]}"
done
ls -l "$out"/*.onnx 2>/dev/null | tee -a "$times" || true
