"""A run's score as the paper gives it: the final policy's mean-action return (eval.json's summary;
its `eval_actions` says how the run evaluated: runs made before it was recorded sampled their actions),
with the last quarter of training beside it, never a best-of checkpoint.

The last quarter is the iterations after 3/4 of those done. Two views of it:
- the training return: each seed's mean `episode_return` (episodes that ended in those iterations,
  sampled actions) -- the curve a reader sees;
- the evaluations during training (`experiments.run --eval-every N`): the mean-action return of
  each evaluation in the quarter, per seed, with its minimum -- whether the learner *stays* there.
"""
from __future__ import annotations

import argparse
import csv
import json
import os

import numpy as np


def last_quarter(history: dict, iterations_done: int, reference: float | None, evals=()) -> dict:
    """history: {metric: [S, I]} (NaN where no episode ended); evals: rows of evals.jsonl,
    {"iteration", "seed", "return_mean"}; reference: the expert's return (None: not normalised).

    Returns {"from_iteration", "train_return_per_seed" [S], "train_return_mean", and where evals fall
    in the quarter "evaluations" (their count), "eval_return_per_seed" [S] (mean), "eval_return_min_per_seed"
    [S], "eval_return_min"}; the "*_normalized" twins divide by `reference`. A seed with no finished
    episode (or no evaluation) in the quarter has None."""
    first = int(iterations_done * 3 // 4) + 1
    out = {"from_iteration": first}
    train = np.asarray(history.get("episode_return", np.zeros((0, 0))), np.float64)[:, first - 1:iterations_done]
    per_seed = [_mean_or_none(row) for row in train]
    out["train_return_per_seed"] = per_seed
    out["train_return_mean"] = _mean_or_none(np.array([v for v in per_seed if v is not None]))
    rows = [r for r in evals if first <= r["iteration"] <= iterations_done and r.get("return_mean") is not None]
    if rows:
        seeds = len(per_seed) or max(r["seed"] for r in rows) + 1
        by_seed = [[r["return_mean"] for r in rows if r["seed"] == s] for s in range(seeds)]
        out["evaluations"] = len({r["iteration"] for r in rows})
        out["eval_return_per_seed"] = [float(np.mean(v)) if v else None for v in by_seed]
        out["eval_return_min_per_seed"] = [float(np.min(v)) if v else None for v in by_seed]
        out["eval_return_min"] = min(v for v in out["eval_return_min_per_seed"] if v is not None)
    if reference:
        for key in [k for k in out if "return" in k]:
            v = out[key]
            out[key.replace("return", "normalized")] = (
                [None if x is None else x / reference for x in v] if isinstance(v, list) else
                None if v is None else v / reference)
    return out


def _mean_or_none(values: np.ndarray):
    values = values[np.isfinite(values)]
    return float(values.mean()) if values.size else None


def describe(quarter: dict) -> str:
    """One line for the run's summary: the last quarter's training return and evaluations."""
    def num(key):
        v = quarter.get(key)
        n = quarter.get(key.replace("return", "normalized"))
        return "-" if v is None else f"{v:.1f}" + ("" if n is None else f" ({n:.3f})")

    text = f"last quarter (iterations {quarter['from_iteration']}+): training return {num('train_return_mean')}"
    if "evaluations" in quarter:
        text += (f"; {quarter['evaluations']} mean-action evaluations, lowest seed-evaluation "
                 f"{num('eval_return_min')}")
    return text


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
            "last_quarter": last_quarter(history, ev["iterations_done"], ev["expert"]["reference_return"], evals)}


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
