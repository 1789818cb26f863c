"""Evaluation episodes, rolled out (`policy_episodes`) and read as the paper reads them: the goal tasks'
goal shares, near-goal passes and the goal each seed commits to (Table 2's reading, with Wilson
intervals); the MuJoCo tasks' return against the expert's; and the last quarter of training beside
the final score (never a best-of checkpoint).

The last quarter is the iterations after 3/4 of those done, seen two ways: the training return
(each seed's mean `episode_return` over the episodes that ended in it, sampled actions), and the
evaluations during training (the mean-action return of each one in the quarter, per seed, with its
minimum: whether the learner *stays* at its level).
"""
from __future__ import annotations

import os

import jax
import numpy as np

from cairl_jax import outputs, rollout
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


def training_curve(history_path: str, result: dict) -> dict:
    """A run's learning curve from its metrics.jsonl: {"return": [S, T] training episode returns,
    "env_steps": [T] env steps of one seed after each iteration, "wall_s": [T] training seconds (compile
    included; NaN in runs made before wall_s was recorded)}; result: its eval.json."""
    history = outputs.read_metrics(history_path)
    ret = history["episode_return"]
    seeds, iterations = ret.shape
    per_iteration = result["env_steps"] / max(1, result["iterations_done"] * seeds)
    wall = history["wall_s"][0] if "wall_s" in history else np.full(iterations, np.nan)
    return {"return": ret, "env_steps": np.arange(1, iterations + 1) * per_iteration, "wall_s": wall}


def run_curves(results: dict) -> tuple:
    """({key: curve}, what the curves show) of finished runs ({key: eval.json + "run_dir"}): their
    mean-action evaluations during training (evals.jsonl, the score a table reports;
    `evaluation_curve`) where every run kept them, else their training returns (`training_curve`)
    where metrics.jsonl is there."""
    has = lambda r, name: os.path.isfile(os.path.join(r["run_dir"], name))
    if results and all(has(r, "evals.jsonl") for r in results.values()):
        curves = {}
        for key, r in results.items():
            seeds, done = len(r["per_seed"]), max(1, r["iterations_done"])
            rows = outputs.read_jsonl(os.path.join(r["run_dir"], "evals.jsonl"))
            curves[key] = evaluation_curve(rows, seeds, r["env_steps"] / (done * seeds), r["train_seconds"] / done)
        return curves, EVALS_YLABEL
    return ({key: training_curve(os.path.join(r["run_dir"], "metrics.jsonl"), r)
             for key, r in results.items() if has(r, "metrics.jsonl")}, TRAINING_YLABEL)


# What a curve's values are: `evaluation_curve`'s, or `training_curve`'s.
EVALS_YLABEL = "mean-action evaluation return"
TRAINING_YLABEL = "training episode return"


def evaluation_curve(rows: list, seeds: int, env_steps_per_iteration: float, seconds_per_iteration: float) -> dict:
    """The evaluations during training (evals.jsonl's rows: iteration, seed, return_mean) as a learning
    curve: {"return": [S, K] each seed's return at the K evaluations, "env_steps": [K] one seed's env
    steps there, "wall_s": [K] training seconds there, the run's spread evenly over its iterations
    (compile included)}; NaN where a seed's evaluation is missing or was not finite."""
    iterations = sorted({r["iteration"] for r in rows})
    column = {it: i for i, it in enumerate(iterations)}
    returns = np.full((seeds, len(iterations)), np.nan)
    for r in rows:
        if r.get("return_mean") is not None and r["seed"] < seeds:
            returns[r["seed"], column[r["iteration"]]] = r["return_mean"]
    its = np.asarray(iterations, np.float64)
    return {"return": returns, "env_steps": its * env_steps_per_iteration, "wall_s": its * seconds_per_iteration}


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


def policy_episodes(env, policies, episodes: int, key, modes=("mean",), near_radius: float | None = None) -> list:
    """[{mode: {name: [E] numpy array}}] for each of `policies` (`cairl_jax.load_policy`'s LoadedPolicy, all
    of one architecture): `episodes` episodes per action mode ("mean" or "sample") in `env`, every mode
    in one compiled program (a [modes x E] batch; see `networks.act`), compiled once for all policies.
    Names: return, length, fell (a true terminal that is not a goal), x_position (MuJoCo tasks); on goal
    tasks also success, goal_index, goal_distance [E, G] and near_goal (`near_goal` within `near_radius`)."""
    e = episodes
    use_mean = np.repeat([m == "mean" for m in modes], e)
    run = jax.jit(lambda p, s, k: rollout.evaluate(env, policies[0].policy, p, s, k, e * len(modes),
                                                   env.episode_length, use_mean))
    out = []
    for loaded in policies:
        ev = jax.device_get(run(loaded.params, loaded.obs_stats, key))
        positions = ev.pop("positions")
        ev = {k: np.asarray(v) for k, v in ev.items()}
        if "goal_index" in ev:  # a goal task: ending at a goal is a success, not a fall
            ev["fell"] = ev["terminated"] * (ev["goal_index"] < 0)
            ev["success"] = (ev["goal_index"] >= 0).astype(np.float32)
            ev["goal_distance"] = closest_goal_distance(positions[..., :2], env.goals)  # obs[:2]: the xy
            ev["near_goal"] = near_goal(ev["goal_distance"], near_radius)
        else:
            ev["fell"] = ev["terminated"]
        keep = [k for k in ("return", "length", "fell", "x_position", "success", "goal_index", "goal_distance",
                            "near_goal") if k in ev]
        out.append({m: {k: ev[k][i * e:(i + 1) * e] for k in keep} for i, m in enumerate(modes)})
    return out


def episode_summary(ev: dict, near_radius: float | None = None) -> dict:
    """Episodes ({name: [E]}, as `policy_episodes` or `gymnasium_v4.run_episodes` give them) -> return mean
    and std, length, falls and their rate, the count; the distance along +x, the success rate and the
    near-goal shares (`near_radius`) where the episodes have them."""
    out = {"return_mean": float(np.mean(ev["return"])), "return_std": float(np.std(ev["return"])),
           "length_mean": float(np.mean(ev["length"])), "falls": int(np.sum(ev["fell"] > 0)),
           "fall_rate": float(np.mean(ev["fell"] > 0)), "episodes": int(np.size(ev["return"]))}
    if "x_position" in ev:
        out["distance_mean"] = float(np.mean(ev["x_position"]))
    if "success" in ev:
        out["success"] = float(np.mean(ev["success"]))
    if "near_goal" in ev:
        goals = np.shape(ev["goal_distance"])[1]
        out["near_radius"] = float(near_radius)
        out["near_shares"] = [float(np.mean(ev["near_goal"] == g)) for g in range(goals)]
    return out


GOAL_LETTERS = "EWNS"  # the tasks' goal order


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple:
    """The Wilson score interval of a binomial share k / n (95% at z = 1.96): (low, high)."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def commitment_counts(seed_goal_shares) -> dict:
    """How many seeds commit (`committed`) to each goal letter, and how many split their episodes."""
    letters = [committed(seed) for seed in seed_goal_shares]
    return {**{g: letters.count(g) for g in GOAL_LETTERS}, "split": letters.count(None)}


def committed(shares, threshold: float = 0.95):
    """The goal letter a seed sends >= `threshold` of its episodes to, else None."""
    best = max(range(len(shares)), key=lambda g: shares[g])
    return GOAL_LETTERS[best] if shares[best] >= threshold else None


def seed_label(shares) -> str:
    """One seed's goal shares: its goal's letter if it commits to one, else E/W/N/S shares."""
    return committed(shares) or "/".join(f"{g:.2f}" for g in shares)
