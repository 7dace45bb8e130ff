#!/usr/bin/env bash
# Makes the training dataset of the Table I networks (issue 15) in DATA_DIR (default
# out/dataset), or with RESUME=1 carries it on. The binary that started it is kept beside the
# folder (DATA_DIR.pmsgp), and a resumed run uses it, so a dataset that spans sessions is made by
# one build even when the checkout has moved on (pmsgp dataset --resume refuses another build).
# IMAGES (default 5000, issue 28) images over the mid- and high-clutter scenes, labelled by the
# dataset's defaults (8 candidates on every labelled object: a lone object, an aligned view's
# target, the objects covering 90 % of a home view's object pixels, the rest in _ignore.png).
# OBJECTS=1 makes the imported-object test set instead (default out/dataset-objects): IMAGES
# (default 500) images of assets/objects' 32 URDF objects, none of them in the catalog the
# networks are trained on, all in the `objects` split.
# MESHES=1 makes the imported-mesh training set (default out/dataset-meshes): IMAGES (default
# 600) images of assets/objects-train's 60 URDF objects (scripts/make-objects.py --set train:
# ten families none of which is in assets/objects), in the train and test splits by scene seed
# (--mesh-split train), which the trainer takes beside out/dataset (issue 28: the networks had
# seen only the procedural catalog's objects, so the objects split measured meshes as such).
# MESHES=2 makes the second one (default out/dataset-meshes2): IMAGES (default 600) images of
# assets/objects-train2's 60 objects (make-objects.py --set train2: ten more families, none of
# the objects split's), three in four of them piles, at dataset seed 2; background.sh starts it
# with PMSGP_BIN=out/dataset-meshes.pmsgp, so both mesh sets hold one build's labels.
#
# Across machines: the labels' physics is nearly all of a dataset's cost (about 4.4 hours for
# 5,000 images on 2 cores), its pictures are about 200 KB an image, and a machine's files may
# not outlive its session. So what is kept in git is the dataset's label record (RECORD, default
# assets/datasets/train-labels or objects-labels: dataset.json, manifest.csv and every image's
# _grasps.txt, about 1 KB an image):
#   SAVE=1 scripts/dataset.sh     copies DATA_DIR's record into RECORD (to commit)
#   RESUME=1 scripts/dataset.sh   on a machine without DATA_DIR, starts from RECORD; without the
#                                 binary, builds the revision dataset.json names (in a worktree,
#                                 its target .cache/dataset-build) so the dataset stays one build's
# and --resume makes the missing pictures of labelled images again without their physics (each
# checked against its manifest row, to the pixel), then labels the images not yet made.
# Made in the background: `nohup nice scripts/dataset.sh &`, then RESUME=1 after an
# interruption (a finished image is never labelled again). PMSGP_BIN starts a new dataset with
# that binary instead of this checkout's build: `OBJECTS=1 PMSGP_BIN=out/dataset.pmsgp` makes the
# objects split with the build that labelled the training split.
set -euo pipefail
cd "$(dirname "$0")/.."
seed=(--seed 0)
if [ "${MESHES:-0}" = 1 ]; then
    dir=${DATA_DIR:-out/dataset-meshes}
    record=${RECORD:-assets/datasets/meshes-labels}
    count=(--images 0 --mesh-dir assets/objects-train --mesh-images "${IMAGES:-600}" --mesh-split train)
elif [ "${MESHES:-0}" = 2 ]; then
    # The second imported-mesh training set: ten more families, three in four images piles (the
    # new families' piles are where the networks fall short, not their lone objects), its own
    # seed so its scenes are not the first set's again.
    dir=${DATA_DIR:-out/dataset-meshes2}
    record=${RECORD:-assets/datasets/meshes2-labels}
    count=(--images 0 --mesh-dir assets/objects-train2 --mesh-images "${IMAGES:-600}" --mesh-split train --lone-fraction 0.25)
    seed=(--seed 2)
elif [ "${OBJECTS:-0}" = 1 ]; then
    dir=${DATA_DIR:-out/dataset-objects}
    record=${RECORD:-assets/datasets/objects-labels}
    count=(--images 0 --mesh-dir assets/objects --mesh-images "${IMAGES:-500}")
else
    dir=${DATA_DIR:-out/dataset}
    record=${RECORD:-assets/datasets/train-labels}
    count=(--images "${IMAGES:-5000}")
fi
bin="$dir.pmsgp"

if [ "${SAVE:-0}" = 1 ]; then
    [ -f "$dir/dataset.json" ] || { echo "dataset.sh: $dir/dataset.json: no dataset to save" >&2; exit 2; }
    case "$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["build"]["revision"])' "$dir/dataset.json")" in
        *-dirty | unknown) echo "dataset.sh: $dir/dataset.json: made by an uncommitted build, which no machine can build again" >&2; exit 2 ;;
    esac
    tmp="$record.part"
    rm -rf "$tmp"
    mkdir -p "$tmp"
    cp "$dir/dataset.json" "$dir/manifest.csv" "$tmp/"
    (cd "$dir" && find . -name '*_grasps.txt' -print0 | tar -c --null -T - -f -) | tar -x -C "$tmp" -f -
    cat > "$tmp/README.md" <<EOF
# The label record of \`$dir\`

Written by \`SAVE=1 scripts/dataset.sh\`: the dataset's request and build (dataset.json), its
manifest and every finished image's \`_grasps.txt\`: the physics' outcome, which is nearly all
of the dataset's cost. The pictures are not kept (about 200 KB an image); on a machine without
the dataset, \`RESUME=1 scripts/dataset.sh\` builds the revision dataset.json names, makes
them again without their physics (each checked against its manifest row), and labels the
images not yet made. Manifest rows here: $(($(wc -l < "$tmp/manifest.csv") - 1)) (a row cut
short at the manifest's end does not count; its image is made again).
EOF
    rm -rf "$record"
    mv "$tmp" "$record"
    echo "dataset.sh: $(find "$record" -name '*_grasps.txt' | wc -l) labelled images' record in $record ($(du -sh "$record" | cut -f1))"
    exit 0
fi

# The binary for revision $1: this checkout's when it is that revision, clean; else built in a
# worktree of it.
build_revision() {
    local rev=$1 here
    here=$(git describe --always --dirty --abbrev=12)
    if [ "$here" = "$rev" ]; then
        cargo build --release --locked --quiet
        cp target/release/pmsgp "$bin"
        return
    fi
    case "$rev" in *-dirty | unknown) echo "dataset.sh: $dir/dataset.json: made by build $rev, which cannot be built again; start afresh without RESUME" >&2; exit 2 ;; esac
    local short=${rev##*-g} cache=.cache/dataset-build
    mkdir -p "$cache"
    # One build per revision, kept as $cache/pmsgp-REV and shared by every dataset of that build
    # (background.sh remakes the training and objects splits at once, both 9d527bb's). The lock
    # serialises the builds: they share one worktree path's parent and one target folder, and
    # two at once collided there (2026-12-25: `'/tmp/pmsgp-dataset-build' already exists`).
    (
        flock 9
        if [ ! -x "$cache/pmsgp-$short" ]; then
            # Outside the checkout: a package under it would be taken for a member of its workspace.
            src=${TMPDIR:-/tmp}/pmsgp-dataset-build-$short
            git worktree remove --force "$src" 2>/dev/null || rm -rf "$src"
            git worktree prune
            git worktree add --detach --quiet "$src" "$short"
            (CARGO_TARGET_DIR="$PWD/$cache/target" && export CARGO_TARGET_DIR && cd "$src" && cargo build --release --locked --quiet)
            cp "$cache/target/release/pmsgp" "$cache/pmsgp-$short.part"
            mv "$cache/pmsgp-$short.part" "$cache/pmsgp-$short"
            git worktree remove --force "$src"
        fi
    ) 9> "$cache/build.lock"
    cp "$cache/pmsgp-$short" "$bin"
}

scenes=scenes/mid-clutter.toml,scenes/mid-clutter-household.toml,scenes/high-clutter-household.toml,scenes/high-clutter-snacks.toml,scenes/high-clutter-toys.toml,scenes/high-clutter-ragdolls.toml
resume=()
if [ "${RESUME:-0}" = 1 ] && { [ -f "$dir/dataset.json" ] || [ -f "$record/dataset.json" ]; }; then
    if [ ! -f "$dir/dataset.json" ]; then
        mkdir -p "$dir"
        cp -r "$record/." "$dir/"
        rm -f "$dir/README.md"
    fi
    if [ ! -x "$bin" ]; then
        build_revision "$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["build"]["revision"])' "$dir/dataset.json")"
    fi
    resume=(--resume)
else
    rm -rf "$dir" "$bin"
    mkdir -p "$(dirname "$dir")"
    if [ -n "${PMSGP_BIN:-}" ]; then
        cp "$PMSGP_BIN" "$bin" # e.g. the training split's binary, so both splits are one build's
    else
        cargo build --release --locked --quiet
        cp target/release/pmsgp "$bin"
    fi
fi
"$bin" dataset --scenes "$scenes" "${count[@]}" "${seed[@]}" --image-size 224 \
    "${resume[@]}" --out "$dir" 2>&1 | { grep -v XDG_RUNTIME_DIR || true; }
