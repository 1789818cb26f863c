"""What evaluation episodes say, as the paper reads them: the goal tasks' goal shares and near-goal
passes, the MuJoCo tasks' return against the expert's, and the last quarter of training beside the
final score (never a best-of checkpoint).

The last quarter is the iterations after 3/4 of those done, seen two ways: the training return
(each seed's mean `episode_return` over the episodes that ended in it, sampled actions), and the
evaluations during training (the mean-action return of each one in the quarter, per seed, with its
minimum: whether the learner *stays* at its level).
"""
from __future__ import annotations

import numpy as np

from cairl_jax.demos import episode_stats
from envs_mjx import multigoal as mg


NEAR_GOAL_RADII = 5.0  # "near a goal": within this many goal radii (5 m on multigoal_ant)


def closest_goal_distance(xy, goals) -> np.ndarray:
    """xy [L+1, E, 2] positions along each episode (frozen after its end), goals [G, 2] -> [E, G]:
    min_t ||xy[t, e] - goals[g]||, the closest each path came to each goal."""
    xy, goals = np.asarray(xy, np.float64), np.asarray(goals, np.float64)
    return np.sqrt(((xy[:, :, None, :] - goals[None, None]) ** 2).sum(-1)).min(axis=0)


def near_goal(distance, radius: float) -> np.ndarray:
    """distance [E, G] (`closest_goal_distance`) -> [E] int: the goal the path came nearest to, where it
    came within `radius` of it, else -1. Unlike ending at a goal, this does not hang on the env's
    goal radius: a path heading for a goal that misses its disc by a little still counts."""
    nearest = np.argmin(distance, axis=1)
    return np.where(distance[np.arange(len(distance)), nearest] <= radius, nearest, -1)


def near_summary(positions, goals, radius: float) -> dict:
    """positions [S, L+1, E, >=2] (each seed's evaluation paths, x, y first), goals [G, 2] -> the share
    of episodes passing within `radius` of each goal (`near_goal`), pooled and by seed."""
    near = np.stack([near_goal(closest_goal_distance(p[..., :2], goals), radius) for p in np.asarray(positions)])
    shares = lambda n: [float(np.mean(n == g)) for g in range(len(goals))]
    return {"near_radius": float(radius), "near_shares": shares(near), "seed_near_shares": [shares(n) for n in near]}


def multigoal_summary(lengths: np.ndarray, goals: np.ndarray, num_goals: int = mg.NUM_GOALS) -> dict:
    """lengths, goals: [S, E] (goal index per episode, -1 for none). Pooled episode-length mean/std,
    right-side ratio and its spread over seeds, success, and the share of episodes ending at each of
    the `num_goals` goals, in the tasks' goal order E, W, N, S, pooled and by seed (a seed that
    commits to one goal shows as a one-hot row, which the pooled shares cannot tell apart), and each
    seed's mean episode length (for readings that pool a few seeds)."""
    if np.max(goals, initial=-1) >= num_goals:
        raise ValueError(f"goal index {int(np.max(goals))} out of range for {num_goals} goals")
    pooled = episode_stats(lengths.reshape(-1), goals.reshape(-1).astype(np.int64))
    per_seed = [episode_stats(l, g.astype(np.int64))["right_ratio"] for l, g in zip(lengths, goals)]
    return {
        "episode_length_mean": float(pooled["episode_length_mean"]),
        "episode_length_std": float(pooled["episode_length_std"]),
        "right_ratio": float(pooled["right_ratio"]),
        "right_ratio_seed_std": float(np.std(per_seed)),
        "success": float(pooled["success"]),
        "goal_shares": [float(np.mean(goals == g)) for g in range(num_goals)],
        "seed_goal_shares": [[float(np.mean(seed == g)) for g in range(num_goals)] for seed in goals],
        "seed_episode_length_mean": [float(np.mean(seed)) for seed in lengths],
        "episodes": int(lengths.size),
    }


def mujoco_expert_summary(demos) -> dict:
    """The demos' own episode statistics (MuJoCo tasks), the reference for normalised returns."""
    return {"env": demos.env_name, "return_mean": float(np.mean(demos.episode_return)),
            "return_std": float(np.std(demos.episode_return)),
            "length_mean": float(np.mean(demos.episode_length)), "episodes": int(demos.episode_length.size)}


def mujoco_summary(returns: np.ndarray, lengths: np.ndarray, expert_return: float, x_position=None) -> dict:
    """returns, lengths (and x_position): [S, E]. Pooled return mean/std, the spread of the per-seed
    means, episode length, the return over the expert's, and the distance along +x where given."""
    ret, length = np.asarray(returns), np.asarray(lengths)
    out = {"return_mean": float(ret.mean()), "return_std": float(ret.std()),
           "return_seed_std": float(ret.mean(axis=1).std()), "length_mean": float(length.mean()),
           "normalized_return": float(ret.mean() / expert_return), "episodes": int(ret.size)}
    if x_position is not None:  # each episode starts near x = 0: the distance travelled, Fig. 5's measure
        out.update(distance_mean=float(np.mean(x_position)), distance_std=float(np.std(x_position)))
    return out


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
