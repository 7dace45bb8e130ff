#!/usr/bin/env bash
# After scripts/train-all.sh: exports each trained network's best.pt to assets/models/<arch>.onnx
# (SE-ResUNet with float16 weights, to stay near 33 MB), scores it with `pmsgp accuracy` on the
# training dataset's whole test split, on the imported-object dataset's `objects` split, on the
# imported-mesh training set's test split (when made) and on the committed
# assets/datasets/table-1-test, scores the model-free `antipodal` detector on the same
# three as the reference, and writes the model cards (assets/models/README.md) and models.json
# from those files. A network with a committed file but no training run here
# is scored again, its card kept otherwise. ARCHS limits it to some networks.
set -euo pipefail
cd "$(dirname "$0")/.."
data=${DATA_DIR:-out/dataset}
objects=${OBJECTS_DIR:-out/dataset-objects}
meshes=${MESHES_DIR:-out/dataset-meshes}
runs=${RUNS_DIR:-out/runs}
small=assets/datasets/table-1-test
archs=${ARCHS:-ggcnn ggcnn2 grconvnet se-resunet fcgnet}
py=.venv-train/bin/python
acc=$runs/acc
mkdir -p assets/models "$acc"
cargo build --release --locked --quiet
# The runs as they were when exported: a training still running writes epochs and a new best.pt
# after its export, and the card must describe the file exported (pmsgp_train.card refuses a
# run whose kept epoch is not the export's).
snap=$acc/runs
for arch in $archs; do
    if [ -f "$runs/$arch/best.pt" ]; then
        rm -rf "${snap:?}/$arch"
        mkdir -p "$snap/$arch"
        cp "$runs/$arch/best.pt" "$runs/$arch/log.csv" "$runs/$arch/recipe.json" "$runs/$arch/curve.svg" "$snap/$arch/"
        fp16=()
        [ "$arch" = se-resunet ] && fp16=(--fp16)
        PYTHONPATH=scripts/train "$py" -m pmsgp_train.export --checkpoint "$snap/$arch/best.pt" \
            --out "assets/models/$arch.onnx" "${fp16[@]}" > "$acc/$arch-export.json"
        # The validation curve of the run the file comes from, beside its card.
        cp "$snap/$arch/curve.svg" "assets/models/$arch-curve.svg"
        cp "$snap/$arch/log.csv" "assets/models/$arch-log.csv"
    elif [ -f "assets/models/$arch.onnx" ]; then
        # Not trained here (yet): the committed file is scored again on these datasets, and its
        # card keeps what it says of its training (pmsgp_train.card, "re-scored").
        echo "$arch: no $runs/$arch/best.pt; scoring the committed file again" >&2
    else
        echo "$arch: no $runs/$arch/best.pt and no committed file, skipped" >&2
        continue
    fi
    score() { target/release/pmsgp accuracy --model "assets/models/$arch.onnx" --dataset "$1" --split "$2" --json "$acc/$arch-$3.json"; }
    score "$data" test test
    [ -d "$objects" ] && score "$objects" objects objects
    [ -d "$meshes" ] && score "$meshes" test meshes
    score "$small" test small
done
# The model-free detector on the same splits: the reference each network's Acc is read against
# (the cards' README says it above the cards).
reference() { target/release/pmsgp accuracy --detector antipodal --dataset "$1" --split "$2" --json "$acc/antipodal-$3.json"; }
reference "$data" test test
[ -d "$objects" ] && reference "$objects" objects objects
[ -d "$meshes" ] && reference "$meshes" test meshes
reference "$small" test small
images=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["images"])' "$data/dataset.json")
header=()
[ -f assets/models/HEADER.md ] && header=(--header assets/models/HEADER.md)
PYTHONPATH=scripts/train "$py" -m pmsgp_train.card --runs "$snap" --models assets/models --acc "$acc" \
    --dataset-command "scripts/dataset.sh ($images images, seed 0; the request in $data/dataset.json)" "${header[@]}"
