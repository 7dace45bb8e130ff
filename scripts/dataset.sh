#!/usr/bin/env bash
# Makes the training dataset of the Table I networks (issue 15) in DATA_DIR (default
# out/dataset), or with RESUME=1 carries it on. The binary that started it is kept beside the
# folder (DATA_DIR.pmsgp), and a resumed run uses it, so a dataset that spans sessions is made by
# one build even when the checkout has moved on (pmsgp dataset --resume refuses another build).
# IMAGES (default 400) images over the mid- and high-clutter scenes, 32 candidates each: about
# 35 minutes on 2 cores (12 images a minute), sized with scripts/train-all.sh's session budget
# so that making the data, training and exporting fit one working session (give more where the
# machine allows).
# OBJECTS=1 makes the imported-object test set instead (default out/dataset-objects): IMAGES
# (default 60) images of assets/objects' 32 URDF objects, none of them in the catalog the
# networks are trained on, all in the `objects` split.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${OBJECTS:-0}" = 1 ]; then
    dir=${DATA_DIR:-out/dataset-objects}
    count=(--images 0 --mesh-dir assets/objects --mesh-images "${IMAGES:-60}")
else
    dir=${DATA_DIR:-out/dataset}
    count=(--images "${IMAGES:-400}")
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
"$bin" dataset --scenes "$scenes" "${count[@]}" --seed 0 --candidates 32 --image-size 224 \
    "${resume[@]}" --out "$dir" 2>&1 | { grep -v XDG_RUNTIME_DIR || true; }
