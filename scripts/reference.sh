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
# above all), which MADE.md lists. Otherwise it says why and rebuilds everything.
resume=()
bin="$run_dir/pmsgp"
code=(src kernels Cargo.toml Cargo.lock experiments scenes)
scripts/setup.sh
keep_from=""
if [ "${KEEP:-0}" = 1 ]; then
    old=$(cat "$run_dir/commit" 2>/dev/null || true)
    if [ ! -f "$run_dir/tables.md" ] || [ -z "$old" ] || [ "${old% *}" != "$old" ]; then
        echo "reference.sh: KEEP=1: no finished rebuild of a clean commit in $run_dir; rebuilding everything" >&2
    elif ! git diff --quiet "$old" HEAD -- "${code[@]}" || ! git diff --quiet HEAD -- "${code[@]}" assets/models; then
        echo "reference.sh: KEEP=1: the code changed since $old (or the tree is not clean); rebuilding everything" >&2
    else
        keep_from=$old
    fi
fi
if [ "${RESUME:-0}" = 1 ] && [ -x "$bin" ]; then
    commit=$(cat "$run_dir/commit")
    # An interrupted KEEP rebuild carries on with its own flags.
    read -r -a resume < "$run_dir/flags" 2>/dev/null || resume=(--resume)
else
    if [ -n "$keep_from" ]; then
        resume=(--resume --resume-any-build --rerun-changed)
        rm -f "$run_dir/tables.md" "$run_dir/kept"
        echo "$keep_from" > "$run_dir/kept"
    else
        rm -rf "$run_dir"
    fi
    # The tree is checked before the build, which is what the binary is made from: an edit after
    # it does not reach the binary and must not label it.
    commit=$(git rev-parse --short HEAD)
    git diff --quiet HEAD -- "${code[@]}" assets/models || commit="$commit (with uncommitted changes)"
    cargo build --release --locked --quiet
    mkdir -p "$run_dir"
    cp target/release/pmsgp "$bin"
    echo "$commit" > "$run_dir/commit"
    echo "${resume[*]:---resume}" > "$run_dir/flags"
fi
start=$(date +%s)
"$bin" reproduce "${resume[@]}" --out "$run_dir" 2>&1 | { grep -v XDG_RUNTIME_DIR || true; } | tee "$run_dir/reproduce.log"
end=$(date +%s)
kept=""
if [ -f "$run_dir/kept" ]; then
    rerun=$(grep -c -- "run again from its first trial" "$run_dir/reproduce.log" || true)
    kept="- rows kept: every run whose inputs were the same as in the rebuild of $(cat "$run_dir/kept") (the code that makes the results unchanged since: \`git diff $(cat "$run_dir/kept") ${commit%% *} -- ${code[*]}\` is empty); run again by this build, $rerun runs, each named here:
$(grep -- "run again from its first trial" "$run_dir/reproduce.log" | sed 's/^note: /  - /')"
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
