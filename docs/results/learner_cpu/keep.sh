#!/usr/bin/env bash
# Copies the small files of finished experiments.run folders here, with metrics.csv cut to the columns (4 significant digits)
# docs/results/learner.md reads (the full file is 10-30 MB a run):
#   bash docs/results/learner_cpu/keep.sh RUN_DIR...
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
cols="iteration,seed,wall_s,episode_return,episode_length,entropy,learned_reward,expert_log_prob,est/reward/expert_potential,est/reward/policy_potential,est/state/policy_acc,est/state/expert_acc,est/reward/expert_reward_preactivation"
for run in "$@"; do
  dest="$here/$(basename "$run")"
  mkdir -p "$dest"
  for f in config.json eval.json report.md evals.jsonl; do
    [ -f "$run/$f" ] && cp "$run/$f" "$dest/"
  done
  python3 - "$run/metrics.csv" "$dest/metrics.csv" "$cols" <<'PY'
import csv, sys
src, dst, cols = sys.argv[1], sys.argv[2], sys.argv[3].split(",")
with open(src) as f, open(dst, "w", newline="") as g:
    rows = csv.DictReader(f)
    w = csv.writer(g)
    w.writerow(cols)
    for r in rows:
        w.writerow([r.get(c, "") if c in ("iteration", "seed") or r.get(c, "") == "" else f"{float(r[c]):.4g}" for c in cols])
PY
done
