"""Figures: multi-goal trajectories (paper Fig. 2, Fig. 3), the learned reward (Fig. 10/11), learning curves."""
from __future__ import annotations

import os
import warnings

import matplotlib

matplotlib.use("Agg")
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import EngFormatter, MaxNLocator  # noqa: E402
import numpy as np  # noqa: E402

from cairl_jax import normalization  # noqa: E402
from cairl_jax.evaluation import TRAINING_YLABEL  # noqa: E402
from cairl_jax.types import Transition  # noqa: E402
from envs_mjx.multigoal import energy  # noqa: E402


def _arena(env, ax, grid=120) -> str:
    """The goals over the point-mass tasks' energy landscape (their box), or, for a robot's goals
    (multigoal_ant), as circles of the radius that ends an episode; returns the legend's title."""
    u = env.unwrapped
    goals = np.asarray(u.goals)
    ax.scatter(goals[:, 0], goals[:, 1], marker="*", s=200, c="gold", edgecolors="k", zorder=5, label="goals")
    ax.set_aspect("equal")
    if not hasattr(u, "_low"):
        for g in goals:
            ax.add_patch(plt.Circle(tuple(g), u.goal_radius, fill=False, ls="--", color="k"))
        lim = 1.35 * float(np.abs(goals).max()) + u.goal_radius  # room for the legend above the goals
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        return "dashed: where an episode ends at a goal"
    lo, hi = u._low, u._high
    xs, ys = np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid)
    xx, yy = np.meshgrid(xs, ys)
    e = np.asarray(energy(env, jnp.stack([xx, yy], -1)))
    ax.contourf(xx, yy, e, levels=20, cmap="Greys", alpha=0.5)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    return "grey: the task's energy landscape"


def trajectories(env, positions: np.ndarray, lengths: np.ndarray, path: str, title: str, max_episodes: int = 60):
    """positions [L+1, E, 2] (x, y), lengths [E] -> PNG of up to `max_episodes` paths among the
    goals (Fig. 2 over the point-mass tasks' energy; Fig. 3 for multigoal_ant)."""
    fig, ax = plt.subplots(figsize=(5, 5))
    legend_title = _arena(env, ax)
    shown = min(max_episodes, positions.shape[1])
    for e in range(shown):
        n = int(lengths[e]) + 1
        ax.plot(positions[:n, e, 0], positions[:n, e, 1], lw=0.8, alpha=0.7,
                label=f"evaluation episodes ({shown} of {positions.shape[1]})" if e == 0 else None)
    ax.legend(loc="upper left", fontsize=7, title=legend_title, title_fontsize=7)
    ax.set_title(title)
    _save(fig, path)


def reward_field(env, estimator, est_state, policy, policy_params, obs_stats, path: str, title: str,
                 grid: int = 25, actions_per_axis: int = 9):
    """Fig. 10/11: the learned reward averaged over a grid of actions, r_bar(s) = mean_a r(s, a),
    as a contour, and the vector field v_i(s) = mean_a r(s, a) a_i as arrows."""
    lo, hi = env.unwrapped._low, env.unwrapped._high
    xs, ys = np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid)
    xx, yy = np.meshgrid(xs, ys)
    states = jnp.asarray(np.stack([xx.ravel(), yy.ravel()], -1), jnp.float32)  # [G, 2]
    a1 = jnp.linspace(-0.95, 0.95, actions_per_axis)
    acts = jnp.stack(jnp.meshgrid(a1, a1), -1).reshape(-1, 2)  # [A, 2]
    s = jnp.repeat(states, acts.shape[0], axis=0)
    a = jnp.tile(acts, (states.shape[0], 1))
    obs = normalization.normalize(obs_stats, s)
    next_obs = normalization.normalize(obs_stats, jnp.clip(s + a, lo, hi))
    zeros = jnp.zeros(s.shape[0])
    batch = Transition(obs, a, zeros, next_obs, zeros, zeros, policy.log_prob(policy_params, obs, a), {})
    r = np.asarray(jax.jit(estimator.reward)(est_state, batch)).reshape(states.shape[0], acts.shape[0])
    r_bar = r.mean(-1).reshape(grid, grid)
    v = (r[..., None] * np.asarray(acts)[None]).mean(1).reshape(grid, grid, 2)
    fig, ax = plt.subplots(figsize=(5.5, 5))
    cs = ax.contourf(xx, yy, r_bar, levels=20, cmap="viridis")
    fig.colorbar(cs, ax=ax, label="mean_a r(s, a)")
    ax.quiver(xx, yy, v[..., 0], v[..., 1], color="w", alpha=0.8, label="mean_a r(s, a) a (direction rewarded)")
    goals = np.asarray(env.unwrapped.goals)
    ax.scatter(goals[:, 0], goals[:, 1], marker="*", s=200, c="gold", edgecolors="k", zorder=5, label="goals")
    # below the axes: inside, it covered a goal
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=2, fontsize=7, facecolor="0.85")
    ax.set_aspect("equal")
    ax.set_title(title)
    _save(fig, path)


# What each learning-curve panel shows: (title, y-axis label).
CURVE_LABELS = {
    "episode_return": ("training episode return", "return (sampled actions)"),
    "episode_length": ("training episode length", "steps"),
    "learned_reward": ("learned reward per step", "reward (before alpha)"),
    "entropy": ("policy entropy", "nats (-E log pi)"),
}


def learning_curves(metrics: dict, path: str, keys=tuple(CURVE_LABELS), env_steps_per_iteration: int | None = None):
    """metrics: name -> [S, N] arrays. One panel per key (titled and labelled by CURVE_LABELS, else by
    its name), one labelled line per seed; the x-axis is env steps (all envs of one seed) when
    `env_steps_per_iteration` is given, else iterations, in engineering notation (1M, 2.5M)."""
    keys = [k for k in keys if k in metrics]
    fig, axes = plt.subplots(1, len(keys), figsize=(4 * len(keys), 3.4), squeeze=False)
    for ax, k in zip(axes[0], keys):
        curves = np.asarray(metrics[k])
        x = np.arange(1, curves.shape[1] + 1) * (env_steps_per_iteration or 1)
        for seed, seed_curve in enumerate(curves):
            few = np.isfinite(seed_curve).sum() < 50  # a point between gaps (no episode ended) draws no line
            ax.plot(x, seed_curve, lw=1, marker="." if few else None, label=f"seed {seed}")
        title, ylabel = CURVE_LABELS.get(k, (k, k))
        ax.set_title(title)
        ax.set_ylabel(ylabel)
        ax.set_xlabel("env steps (one seed)" if env_steps_per_iteration else "iteration")
        ax.xaxis.set_major_locator(MaxNLocator(nbins=4))
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))
        if len(curves) > 1:
            ax.legend(fontsize=7)
    _save(fig, path)


def curves_against_steps(curves: dict, path: str, ylabel: str, title: str, xlabel: str = "env steps"):
    """curves: label -> (x [N], values [N]), x env steps unless `xlabel` says otherwise. One panel, one
    labelled line per curve."""
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for label, (x, y) in curves.items():
        ax.plot(np.asarray(x), np.asarray(y, np.float64), lw=1.3, marker=".", label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    _save(fig, path)


def transfer_curves(curves: dict, path: str, ylabel: str = TRAINING_YLABEL):
    """curves: "env / algo" -> {"return": [S, N] training episode returns (or what `ylabel` says),
    "env_steps": [N], "wall_s": [N]} (a grid's training curves). One column per env, against env steps
    (top) and wall time (bottom); one line per algo: the mean over seeds, shaded between the seeds' min
    and max. A curve without "wall_s" (in every run) drops the bottom row."""
    envs = sorted({k.split(" / ")[0] for k in curves})
    xaxes = [(key, label) for key, label in (("env_steps", "env steps (one seed)"),
                                             ("wall_s", "wall time, s (compile included)"))
             if all(key in c for c in curves.values())]
    fig, axes = plt.subplots(len(xaxes), len(envs), figsize=(5 * len(envs), 3.2 * len(xaxes)), squeeze=False)
    for col, env in enumerate(envs):
        for row, (xkey, xlabel) in enumerate(xaxes):
            ax = axes[row][col]
            for label, c in curves.items():
                if label.split(" / ")[0] != env:
                    continue
                ret, x = np.asarray(c["return"], np.float64), np.asarray(c[xkey], np.float64)
                with warnings.catch_warnings():  # iterations in which no episode ended are NaN for every seed
                    warnings.simplefilter("ignore", RuntimeWarning)
                    ax.plot(x, np.nanmean(ret, axis=0), lw=1.3, label=label.split(" / ", 1)[1])
                    ax.fill_between(x, np.nanmin(ret, axis=0), np.nanmax(ret, axis=0), alpha=0.2)
            ax.set_title(env)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.legend(fontsize=8)
    _save(fig, path)


def _save(fig, path):
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
