#!/usr/bin/env bash
# Copies the small files of finished experiments.run folders here, with metrics.csv cut to the columns docs/results/learner.md
# reads, as means over blocks of 10 iterations per seed (4 significant digits; the full file is 10-30 MB a run). A row's
# "iteration" is its block's first; NaN values (no episode ended in an iteration) are left out of a block's mean:
#   [COLS=iteration,seed,wall_s,COLUMN,...] bash docs/results/learner_cpu/keep.sh RUN_DIR...
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
cols="${COLS:-iteration,seed,wall_s,episode_return,episode_length,entropy,learned_reward,policy_reward,ppo/value_loss,expert_log_prob,est/reward/expert_potential,est/reward/policy_potential,est/state/policy_acc,est/state/expert_acc,est/reward/expert_reward_preactivation}"
for run in "$@"; do
  dest="$here/$(basename "$run")"
  mkdir -p "$dest"
  for f in config.json eval.json report.md evals.jsonl; do
    [ -f "$run/$f" ] && cp "$run/$f" "$dest/"
  done
  python3 - "$run/metrics.csv" "$dest/metrics.csv" "$cols" <<'PY'
import csv, sys
src, dst, cols = sys.argv[1], sys.argv[2], sys.argv[3].split(",")
with open(src) as f:
    rows = list(csv.DictReader(f))
blocks = {}
for r in rows:
    key = (int(r["seed"]), (int(r["iteration"]) - 1) // 10 * 10 + 1)
    acc = blocks.setdefault(key, {c: [] for c in cols[2:]})
    for c in cols[2:]:
        v = r.get(c, "")
        if v not in ("", "nan") and float(v) == float(v):
            acc[c].append(float(v))
with open(dst, "w", newline="") as g:
    w = csv.writer(g)
    w.writerow(cols)
    for (seed, it), acc in sorted(blocks.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        w.writerow([it, seed] + [f"{sum(v) / len(v):.4g}" if v else "" for v in acc.values()])
PY
done
