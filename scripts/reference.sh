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
resume=()
bin="$run_dir/pmsgp"
scripts/setup.sh
if [ "${RESUME:-0}" = 1 ] && [ -x "$bin" ]; then
    resume=(--resume)
    commit=$(cat "$run_dir/commit")
else
    rm -rf "$run_dir"
    # The tree is checked before the build, which is what the binary is made from: an edit after
    # it does not reach the binary and must not label it.
    commit=$(git rev-parse --short HEAD)
    git diff --quiet HEAD -- src kernels Cargo.toml Cargo.lock experiments scenes assets/models || commit="$commit (with uncommitted changes)"
    cargo build --release --locked --quiet
    mkdir -p "$run_dir"
    cp target/release/pmsgp "$bin"
    echo "$commit" > "$run_dir/commit"
fi
start=$(date +%s)
"$bin" reproduce "${resume[@]}" --out "$run_dir" 2>&1 | { grep -v XDG_RUNTIME_DIR || true; }
end=$(date +%s)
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
MD
echo "-> $dest"
exit
}
