#!/usr/bin/env bash
# Makes the training dataset of the Table I networks (issue 15) in DATA_DIR (default
# out/dataset), or with RESUME=1 carries it on. The binary that started it is kept beside the
# folder (DATA_DIR.pmsgp), and a resumed run uses it, so a dataset that spans sessions is made by
# one build even when the checkout has moved on (pmsgp dataset --resume refuses another build).
# IMAGES (default 5000, issue 28) images over the mid- and high-clutter scenes, labelled by the
# dataset's defaults (8 candidates on every labelled object: a lone object, an aligned view's
# target, the objects covering 90 % of a home view's object pixels, the rest in _ignore.png).
# Made in the background over sessions: `nohup nice scripts/dataset.sh &`, then RESUME=1 after
# an interruption (a finished image is never made again).
# OBJECTS=1 makes the imported-object test set instead (default out/dataset-objects): IMAGES
# (default 500) images of assets/objects' 32 URDF objects, none of them in the catalog the
# networks are trained on, all in the `objects` split.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${OBJECTS:-0}" = 1 ]; then
    dir=${DATA_DIR:-out/dataset-objects}
    count=(--images 0 --mesh-dir assets/objects --mesh-images "${IMAGES:-500}")
else
    dir=${DATA_DIR:-out/dataset}
    count=(--images "${IMAGES:-5000}")
fi
bin="$dir.pmsgp"
scenes=scenes/mid-clutter.toml,scenes/mid-clutter-household.toml,scenes/high-clutter-household.toml,scenes/high-clutter-snacks.toml,scenes/high-clutter-toys.toml,scenes/high-clutter-ragdolls.toml
resume=()
if [ "${RESUME:-0}" = 1 ] && [ -x "$bin" ]; then
    resume=(--resume)
else
    rm -rf "$dir" "$bin"
    cargo build --release --locked --quiet
    mkdir -p "$(dirname "$dir")"
    cp target/release/pmsgp "$bin"
fi
"$bin" dataset --scenes "$scenes" "${count[@]}" --seed 0 --image-size 224 \
    "${resume[@]}" --out "$dir" 2>&1 | { grep -v XDG_RUNTIME_DIR || true; }
