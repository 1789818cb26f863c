"""A run's score as the paper gives it: the final policy's mean-action return (eval.json's summary;
its `eval_actions` says how the run evaluated: runs made before it was recorded sampled their actions),
with the last quarter of training (`cairl_jax.evaluation.last_quarter`) beside it, never a best-of
checkpoint; `python -m experiments.scoring RUN_DIR ...` prints them as a table.
"""
from __future__ import annotations

import argparse
import csv
import json
import os

import numpy as np

from cairl_jax import evaluation


def score_run(run_dir: str) -> dict:
    """A finished `experiments.run` folder's score: its eval.json's final mean-action return and the
    last quarter, recomputed from metrics.csv (and evals.jsonl) so that runs written before eval.json
    held `last_quarter` are scored alike."""
    with open(os.path.join(run_dir, "eval.json")) as f:
        ev = json.load(f)
    history = {}
    with open(os.path.join(run_dir, "metrics.csv")) as f:
        rows = list(csv.DictReader(f))
    seeds = max(int(r["seed"]) for r in rows) + 1
    returns = np.full((seeds, max(int(r["iteration"]) for r in rows)), np.nan)
    for r in rows:
        returns[int(r["seed"]), int(r["iteration"]) - 1] = float(r["episode_return"])
    history["episode_return"] = returns
    evals = []
    path = os.path.join(run_dir, "evals.jsonl")
    if os.path.exists(path):
        with open(path) as f:
            evals = [json.loads(line) for line in f if line.strip()]
    # runs made before eval.json recorded it evaluated sampled actions (though their files said mean-action)
    actions = ev.get("eval_actions", "sample")
    return {"summary": ev["summary"], "per_seed": [s["return_mean"] for s in ev["per_seed"]], "actions": actions,
            "iterations": ev["iterations_done"], "train_seconds": ev["train_seconds"],
            "last_quarter": evaluation.last_quarter(history, ev["iterations_done"], ev["expert"]["reference_return"], evals)}


def table(run_dirs) -> str:
    """A markdown table of `score_run` for each folder."""
    def pair(v, n):
        return "-" if v is None else f"{v:.1f} ({n:.3f})"

    lines = ["| run | iterations | training s | actions | final return (normalised) | per seed | last quarter: "
             "training return | lowest evaluation |", "|---|---|---|---|---|---|---|---|"]
    for d in run_dirs:
        s = score_run(d)
        q, f = s["last_quarter"], s["summary"]
        lines.append(f"| {d.rstrip('/').split('/')[-1]} | {s['iterations']} | {s['train_seconds']:.0f} | {s['actions']} | "
                     f"{f['return_mean']:.1f} ± {f['return_std']:.1f} ({f['normalized_return']:.3f}) | "
                     f"{', '.join(f'{r:.0f}' for r in s['per_seed'])} | "
                     f"{pair(q['train_return_mean'], q.get('train_normalized_mean'))} | "
                     f"{pair(q.get('eval_return_min'), q.get('eval_normalized_min'))} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    """python -m experiments.scoring RUN_DIR [RUN_DIR ...]: the table of `table`."""
    p = argparse.ArgumentParser(prog="python -m experiments.scoring",
                                description="Score finished experiments.run folders as the paper does: the "
                                            "final mean-action return, with the last quarter of training beside it.")
    p.add_argument("runs", nargs="+", help="run folders (each with eval.json and metrics.csv)")
    args = p.parse_args(argv)
    for d in args.runs:
        for name in ("eval.json", "metrics.csv"):
            if not os.path.isfile(os.path.join(d, name)):
                p.error(f"{d}: no {name} (not a finished experiments.run folder)")
    print(table(args.runs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
