#!/usr/bin/env bash
# Rebuilds results/reference/: runs (or, with the same folder, resumes) the full reproduction
# of Tables I-V and copies its report (tables.md, tables.csv, reproduce.json, plots/) there
# with a README saying which command, commit and machine produced it. The run folders stay in
# RUN_DIR (default out/reference-run), out of git.
set -euo pipefail
# The whole script is one block, read before it runs: the reproduction takes hours, and bash
# reading a script as it goes would run whatever an edit meanwhile put at its offset.
{
cd "$(dirname "$0")/.."
run_dir=${RUN_DIR:-out/reference-run}
# RESUME=1 carries on an interrupted reproduction in RUN_DIR. A run folder records the build
# that made its trials and --resume refuses another; the binary is kept in RUN_DIR and a
# resumed run uses it, so a reproduction that spans sessions is made by one build even when
# the checkout has moved on meanwhile.
#
# KEEP=1 rebuilds only what changed since the finished rebuild in RUN_DIR, when nothing but
# model files did: if the code that makes the results (src, kernels, Cargo.toml, Cargo.lock,
# experiments, scenes) is the same at HEAD as at the commit of that rebuild, and the tree is
# clean there, the new build carries on every run whose inputs are the same (`--resume
# --resume-any-build`: the same code gives the same trials, bit for bit) and runs again from
# their first trial the runs whose inputs changed (`--rerun-changed`: a model file's contents,
# above all), which MADE.md lists (every run whose trials/run.json results hash is not the one
# it had before, so rows rerun by an interrupted invocation and rows new since are listed too).
# Otherwise it says why and rebuilds everything. It assumes the machine of the last rebuild
# (the same renderer and ONNX Runtime): a run's identity does not include the machine.
resume=()
bin="$run_dir/pmsgp"
# Each run folder under $1 with its results hash (trials/run.json), a line each, in one
# interpreter for all of them.
hashes() {
    python3 -c 'import json, pathlib, sys
for f in sorted(pathlib.Path(sys.argv[1]).glob("**/trials/run.json")):
    print(f.parent.parent, json.load(open(f)).get("results_hash", "?"))' "$1"
}
code=(src kernels Cargo.toml Cargo.lock experiments scenes)
scripts/setup.sh
keep_from=""
# Untracked files count: a new model or scene file not committed is not a clean tree.
clean() { [ -z "$(git status --porcelain -- "${code[@]}" assets/models)" ]; }
if [ "${KEEP:-0}" = 1 ] && [ "${RESUME:-0}" != 1 ]; then
    old=$(cat "$run_dir/commit" 2>/dev/null || true)
    if [ -f "$run_dir/kept" ] && [ ! -f "$run_dir/tables.md" ]; then
        # Starting again would throw away the rows it has kept and made so far.
        echo "reference.sh: KEEP=1: $run_dir holds an unfinished KEEP rebuild; carry it on with RESUME=1" >&2
        exit 2
    elif [ ! -f "$run_dir/tables.md" ] || [ -z "$old" ] || [ "${old% *}" != "$old" ]; then
        echo "reference.sh: KEEP=1: no finished rebuild of a clean commit in $run_dir; rebuilding everything" >&2
    elif ! git diff --quiet "$old" HEAD -- "${code[@]}" || ! clean; then
        echo "reference.sh: KEEP=1: the code changed since $old (or the tree is not clean); rebuilding everything" >&2
    else
        keep_from=$old
    fi
fi
if [ "${RESUME:-0}" = 1 ] && [ -x "$bin" ]; then
    commit=$(cat "$run_dir/commit")
    # An interrupted KEEP rebuild carries on with its own flags.
    resume=(--resume)
    [ ! -f "$run_dir/flags" ] || read -r -a resume < "$run_dir/flags"
else
    [ -n "$keep_from" ] || rm -rf "$run_dir"
    # The tree is checked before the build, which is what the binary is made from: an edit after
    # it does not reach the binary and must not label it.
    commit=$(git rev-parse --short HEAD)
    clean || commit="$commit (with uncommitted changes)"
    cargo build --release --locked --quiet
    mkdir -p "$run_dir"
    if [ -n "$keep_from" ]; then
        # Only once the new binary is built: a failed build leaves the last rebuild as it was.
        resume=(--resume --resume-any-build --rerun-changed)
        hashes "$run_dir" > "$run_dir/hashes-before"
        rm -f "$run_dir/tables.md"
        echo "$keep_from" > "$run_dir/kept"
    fi
    cp target/release/pmsgp "$bin"
    echo "$commit" > "$run_dir/commit"
    echo "${resume[*]:---resume}" > "$run_dir/flags"
fi
start=$(date +%s)
"$bin" reproduce "${resume[@]}" --out "$run_dir" 2>&1 | { grep -v XDG_RUNTIME_DIR || true; } | tee "$run_dir/reproduce.log"
end=$(date +%s)
kept=""
if [ -f "$run_dir/kept" ]; then
    # The runs made by this build: those whose results hash is not the one they had before.
    changed=$(hashes "$run_dir" | { grep -vxF -f "$run_dir/hashes-before" || true; } | cut -d' ' -f1)
    rerun=$(printf '%s' "$changed" | grep -c . || true)
    kept="- rows kept: every run whose inputs were the same as in the rebuild of $(cat "$run_dir/kept") (the code that makes the results unchanged since: \`git diff $(cat "$run_dir/kept") ${commit%% *} -- ${code[*]}\` is empty); made by this build, $rerun runs (their inputs changed, or they are new):
$(printf '%s\n' "$changed" | sed '/^$/d; s/^/  - /')"
fi
dest=results/reference
# Only what the reproduction writes is replaced: README.md (the hand-written before/after) and
# sweep/ stay; the machine's account of the run goes to MADE.md.
rm -rf "$dest/tables.md" "$dest/tables.csv" "$dest/reproduce.json" "$dest/plots"
mkdir -p "$dest"
cp "$run_dir/tables.md" "$run_dir/tables.csv" "$run_dir/reproduce.json" "$dest/"
cp -r "$run_dir/plots" "$dest/plots"
device=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["renderer"]["device"])' \
    "$(find "$run_dir" -name summary.json | head -1)")
cat > "$dest/MADE.md" <<MD
# How this reference report was made

Written by \`scripts/reference.sh\` with tables.md, tables.csv, reproduce.json and plots/; the
README beside it says what the report shows and how it compares with the last one.

- command: \`pmsgp reproduce ${resume[*]} --out $run_dir\` (by \`scripts/reference.sh\`)
- commit: $commit
- machine: $(nproc) cores ($(lscpu | sed -n 's/^Model name: *//p' | head -1)), $(free -g | awk '/^Mem:/ {print $2}') GiB memory, renderer: $device
- date: $(date -u +%Y-%m-%d)
- wall time of this invocation: $((end - start)) s (tables.md says how many trials it ran and how many it resumed)
$kept
MD
echo "-> $dest"
exit
}
