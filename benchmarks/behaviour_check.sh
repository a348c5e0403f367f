#!/usr/bin/env bash
# Behaviour check of a refactor: the same commands on another revision (a git worktree) and on this
# checkout, their outputs compared byte for byte. Small budgets on the point mass, a few minutes on
# 2 cores. Covers the trial configs of every setting and method, stage 1's weights (ours, and
# ours-paper on a 50% subset), `harness train` (ours, gail, ral: returns, curves, weights), the
# sweep analysis's metrics and tables and `harness report` on every committed results file. Settings
# added since REV are left out.
#
#   benchmarks/behaviour_check.sh REV        # e.g. HEAD~3; prints SAME or DIFF per output
set -uo pipefail
REV=${1:?usage: benchmarks/behaviour_check.sh REV}
HERE=$(cd "$(dirname "$0")/.." && pwd)
PY=$HERE/.venv/bin/python
WORK=$(mktemp -d)
git -C "$HERE" worktree add -q --detach "$WORK/base" "$REV" || exit 2

outputs() {  # outputs TREE OUT: every compared output of the checkout TREE, into OUT
  local tree=$1 out=$2 home
  mkdir -p "$out"
  home=$(mktemp -d)
  (
    cd "$tree" || exit 2
    export PYTHONPATH=$tree HARNESS_HOME=$home HARNESS_DATA=$home/data
    unset MLFLOW_TRACKING_URI
    H=(-m harness.cli)
    $PY - > "$out/configs.txt" <<'PY'
import json, os
from harness.config import make_trial_config
from envs import SETTINGS
for s in os.environ.get("CHECK_SETTINGS", "").split() or SETTINGS:  # the other revision's settings
    for m in ["ours", "ours-paper", "ours-tuned", "gail", "oracle", "id_feas", "ral"]:
        print(s, m, json.dumps(make_trial_config({"setting": s, "method": m}).model_dump(mode="json"), sort_keys=True))
PY
    $PY "${H[@]}" feasibility pointmass --seed 3 --steps 3000 --no-cache --json > "$out/feasibility-ours.json"
    $PY "${H[@]}" feasibility pointmass --method ours-paper --percentage 50 --seed 3 --steps 3000 --no-cache --json \
      > "$out/feasibility-ours-paper-50.json"
    for m in ours gail ral; do
      $PY "${H[@]}" train pointmass --method "$m" --steps 3000 --fmdp-steps 3000 --seed 3 --json > "$out/train-$m.json"
    done
    for r in "$HERE"/results/*/trials.json; do
      name=$(basename "$(dirname "$r")")
      $PY "${H[@]}" report "$r" --out "$home/report-$name" > /dev/null && cp "$home/report-$name/report.md" "$out/report-$name.md"
    done
    $PY - "$HERE" > "$out/analysis.txt" <<'PY'
import glob, json, sys
from harness.analysis import config_labels, summarise
from harness.config import flatten
try:
    from harness.results import record_from_result as record
except ImportError:  # before the results contract: the analysis's own record type
    from harness.analysis import outcome_from_result
    def record(trial, m, label):
        return outcome_from_result({"trial": trial}, m, label)
for f in sorted(glob.glob(f"{sys.argv[1]}/results/*/trials.json")):
    trials = json.load(open(f))["trials"]
    labels = config_labels([flatten(t["trial"]) for t in trials])
    metrics = [{"eval/final_return": t["final_return"], "eval/best_return": t["best_return"],
                **{f"feasibility/{k}/mean_weight": v for k, v in t["mean_weights"].items()}} for t in trials]
    m, table = summarise([record(t["trial"], x, lab) for t, x, lab in zip(trials, metrics, labels)])
    print(f.rsplit("/", 2)[-2]); print(json.dumps(m, sort_keys=True)); print(table)
PY
  ) 2> "$out/stderr.txt"
  rm -rf "$home"
}

outputs "$WORK/base" "$WORK/before"
CHECK_SETTINGS=$(cut -d' ' -f1 "$WORK/before/configs.txt" | awk '!seen[$0]++' | tr '\n' ' ')
export CHECK_SETTINGS  # settings added since REV are not compared
outputs "$HERE" "$WORK/after"
status=0
for f in "$WORK"/after/*; do
  name=$(basename "$f")
  [ "$name" = stderr.txt ] && continue
  if cmp -s "$f" "$WORK/before/$name" && [ -s "$f" ]; then echo "SAME $name"; else echo "DIFF $name"; status=1; fi
done
git -C "$HERE" worktree remove --force "$WORK/base"
[ $status = 0 ] || echo "outputs kept in $WORK"
exit $status
