"""Copies the small files of finished experiments.run folders here (config.json, eval.json, evals.jsonl,
report.md), and their training curves into one curves.csv: per run, seed and block of 10 iterations the
mean of a few metrics.csv columns (a full metrics.csv is 10-30 MB a run).
    python docs/results/learner_gpu/keep.py RUN_DIR...
"""
import csv
import math
import os
import shutil
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
COLUMNS = ("episode_return", "episode_length", "entropy", "learned_reward", "est/reward/expert_potential",
           "est/state/policy_acc")
BLOCK = 10


def blocks(path):
    """{(seed, first iteration of the block): {column: mean over the block's finite values}}."""
    sums = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            key = (int(row["seed"]), (int(row["iteration"]) - 1) // BLOCK * BLOCK + 1)
            acc = sums.setdefault(key, {c: [] for c in COLUMNS})
            for c in COLUMNS:
                v = row.get(c, "")
                if v not in ("", "nan") and math.isfinite(float(v)):
                    acc[c].append(float(v))
    return {k: {c: (sum(v) / len(v) if v else None) for c, v in acc.items()} for k, acc in sums.items()}


def main(runs):
    out = os.path.join(HERE, "curves.csv")
    kept = []
    if os.path.exists(out):
        with open(out) as f:
            kept = [r for r in csv.DictReader(f) if r["run"] not in {os.path.basename(os.path.normpath(p)) for p in runs}]
    for run in runs:
        name = os.path.basename(os.path.normpath(run))
        os.makedirs(os.path.join(HERE, name), exist_ok=True)
        for f in ("config.json", "eval.json", "evals.jsonl", "report.md"):
            if os.path.exists(os.path.join(run, f)):
                shutil.copy(os.path.join(run, f), os.path.join(HERE, name, f))
        for (seed, it), means in sorted(blocks(os.path.join(run, "metrics.csv")).items()):
            kept.append({"run": name, "seed": seed, "iteration": it,
                         **{c: ("" if v is None else f"{v:.4g}") for c, v in means.items()}})
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, ["run", "seed", "iteration", *COLUMNS])
        w.writeheader()
        w.writerows(kept)


if __name__ == "__main__":
    main(sys.argv[1:])
