"""A run's score as the paper gives it: the final policy's mean-action return (eval.json's summary),
with the last quarter of training beside it, never a best-of checkpoint.

The last quarter is the iterations after 3/4 of those done. Two views of it:
- the training return: each seed's mean `episode_return` (episodes that ended in those iterations,
  sampled actions) -- the curve a reader sees;
- the evaluations during training (`experiments.run --eval-every N`): the mean-action return of
  each evaluation in the quarter, per seed, with its minimum -- whether the learner *stays* there.
"""
from __future__ import annotations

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
