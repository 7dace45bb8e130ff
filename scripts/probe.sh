#!/usr/bin/env bash
# How a training run's checkpoint would do in the tables, before anything is exported to
# assets/models or the reference rebuilt (issue 28): exports the checkpoint to
# out/probe/<arch>-e<epoch>/model.onnx and measures, beside the committed file where there is one,
#   - `pmsgp_train.diagnose` on the committed small split (angle error on the positives, width
#     ratio, Acc and Acc with the labels' angle: what the network has learned and what it lacks);
#   - `pmsgp accuracy` on the training dataset's test split and the objects split (part 5's Acc);
#   - Table I's row for the network (quality-argmax on mid clutter, 5 trials), PMSGP on it in
#     Table I's scene (part 5's >= 80 % target) and in Table III's (20 household objects), with
#     the scenes' own seeds, so each row is paired trial for trial with results/reference's row
#     of the committed file.
# Nothing is written outside out/probe. Run it beside the trainings: it takes the cores for a
# few minutes (GG-CNN) to about 15 (GR-ConvNet), and an epoch of each training as much.
#   scripts/probe.sh ARCH [CHECKPOINT]    CHECKPOINT: default out/runs/ARCH/best.pt
#   TRIALS=2 scripts/probe.sh ...          fewer trials (not paired with the reference's 5)
set -euo pipefail
cd "$(dirname "$0")/.."
arch=${1:?usage: scripts/probe.sh ARCH [CHECKPOINT]}
ckpt=${2:-out/runs/$arch/best.pt}
[ -f "$ckpt" ] || { echo "probe.sh: $ckpt: no such checkpoint" >&2; exit 2; }
py=.venv-train/bin/python
bin=target/release/pmsgp
[ -x "$bin" ] || cargo build --release --locked --quiet
epoch=$(PYTHONPATH=scripts/train "$py" -c 'import sys, torch; print(torch.load(sys.argv[1], map_location="cpu", weights_only=False)["epoch"])' "$ckpt")
out=out/probe/$arch-e$epoch
mkdir -p "$out"
PYTHONPATH=scripts/train "$py" -m pmsgp_train.export --checkpoint "$ckpt" --out "$out/model.onnx" > "$out/export.json"
quiet() { "$@" 2>&1 | { grep -v XDG_RUNTIME_DIR || true; }; }
{
    echo "# $arch epoch $epoch ($ckpt), $(date -u +%FT%TZ)"
    echo
    echo "## diagnose, committed small split"
    PYTHONPATH=scripts/train "$py" -m pmsgp_train.diagnose --model "$out/model.onnx" \
        --dataset assets/datasets/table-1-test --json "$out/diagnose.json" | sed "s#$out/##"
    echo
    echo "## pmsgp accuracy"
    for split in "${DATA_DIR:-out/dataset} test" "${OBJECTS_DIR:-out/dataset-objects} objects"; do
        set -- $split
        [ -f "$1/dataset.json" ] || { echo "$1: no dataset here, skipped"; continue; }
        quiet "$bin" accuracy --model "$out/model.onnx" --dataset "$1" --split "$2" --json "$out/acc-$2.json" | tail -n 1
    done
} | tee "$out/probe.md"
trials=${TRIALS:-5}
committed=assets/models/$arch.onnx
# The committed file's rows are the same for every probe of it: they run once into a folder
# named by the file's contents and the trial count, and later probes resume them (no trial run
# again). A new build refuses that resume; the rows are then run afresh.
[ ! -f "$committed" ] || base=out/probe/committed-$arch-$(sha256sum "$committed" | cut -c1-12)-t$trials
experiment() { # dir name scene policy id model
    printf 'name = "probe-%s"\ntitle = "probe: %s"\nscenes = ["%s"]\ntrials = %s\n' "$2" "$5" "$(realpath "$3")" "$trials"
    printf '\n[[policies]]\nid = "%s"\npolicy = "%s"\ndetector_model = "%s"\n' "$5" "$4" "$(realpath "$6")"
}
run() { # dir name scene policy id model
    mkdir -p "$1"
    experiment "$@" > "$1/$2.toml"
    quiet "$bin" run --experiment "$1/$2.toml" --out "$1/$2" --resume | tail -n 2 > /dev/null && return
    rm -rf "${1:?}/$2" && quiet "$bin" run --experiment "$1/$2.toml" --out "$1/$2" | tail -n 2 > /dev/null
}
for t in "table-1 scenes/mid-clutter.toml quality-argmax" "table-1-pmsgp scenes/mid-clutter.toml pmsgp" \
    "table-3 scenes/mid-clutter-household.toml pmsgp"; do
    set -- $t
    run "$out" "$1" "$2" "$3" "$3-probe" "$out/model.onnx"
    [ -z "${base:-}" ] || run "$base" "$1" "$2" "$3" "$3-committed" "$committed"
done
# One line a row: paper GSR with its interval, the failures by cause, and the median plan
# (issue 29's target is PMSGP's; a committed file's rows ran when first needed, under that
# run's load, so compare plans only between rows run together).
"$py" - "$out" ${base:+"$base"} >> "$out/probe.md" <<'EOF'
import collections, csv, json, statistics, sys
from pathlib import Path
print("\n## GSR (paper definition), the scenes' seeds")
for summary in sorted(s for d in sys.argv[1:] for s in Path(d).glob("table-*/*/*/summary.json")):
    g = json.loads(summary.read_text())["metrics"]["gsr_paper"]
    rows = list(csv.DictReader(open(summary.parent / "attempts.csv")))
    causes = collections.Counter(r["failure_cause"] for r in rows if r["failure_cause"])
    print(f"- {summary.parts[-4]} {summary.parent.name}: {100 * g['value']:.1f} % "
          f"[{100 * g['ci95'][0]:.1f}, {100 * g['ci95'][1]:.1f}] ({g['k']} of {g['n']}); "
          f"failures {dict(sorted(causes.items()))}; median plan "
          f"{statistics.median(float(r['plan_ms']) for r in rows):.0f} ms")
EOF
tail -n 6 "$out/probe.md"
echo "probe.sh: $out/probe.md"
