"""Shared by the CLI commands: per-env defaults, vmapped multi-seed training with progress, summaries."""
from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import envs_mjx
from cairl_jax import sharding
from cairl_jax.config import Config, HParams
from cairl_jax.demos import collect_multigoal_demos, episode_stats
from cairl_jax.train import make_trainer

# Table 3 (alpha) and our budgets. "demos": expert episodes collected for training.
ENV_DEFAULTS = {
    "multigoal": dict(alpha=1.0, iterations=150, demos=500, policy="gmm"),
    "multigoal_asym": dict(alpha=1.0, iterations=500, demos=500, policy="gmm"),
}


def env_defaults(env: str) -> dict:
    if env not in ENV_DEFAULTS:
        raise ValueError(f"unknown env {env!r}; valid: {', '.join(ENV_DEFAULTS)}")
    return ENV_DEFAULTS[env]


class Progress:
    """A one-line progress bar with elapsed time and ETA on stderr (ETA excludes the first, compiling chunk)."""

    def __init__(self, total: int, label: str = "", stream=sys.stderr, width: int = 30):
        self.total, self.label, self.stream, self.width = total, label, stream, width
        self.start = time.perf_counter()
        self.first_done_at = None
        self.first_done_n = 0

    def update(self, done: int, extra: str = "") -> None:
        now = time.perf_counter()
        if self.first_done_at is None:
            self.first_done_at, self.first_done_n = now, done
        rate_n = done - self.first_done_n
        if rate_n > 0:
            eta = (now - self.first_done_at) / rate_n * (self.total - done)
            eta_s = f"ETA {eta:6.1f}s"
        else:
            eta_s = "ETA   (compiling done)" if done < self.total else ""
        filled = int(self.width * done / max(self.total, 1))
        bar = "#" * filled + "." * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {done}/{self.total} it  {now - self.start:6.1f}s  {eta_s}  {extra}   ")
        if done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


def make_expert(env_name: str, key, num_episodes: int):
    """Expert demos for a multi-goal task: (Transition [N] as device arrays, Demos)."""
    demos = collect_multigoal_demos(env_name, key, num_episodes)
    return jax.tree_util.tree_map(jnp.asarray, demos.transitions), demos


def make_seed_functions(config: Config, seeds: int, base_seed: int = 0, shard: str | None = None, devices=None,
                        env=None):
    """(trainer, per-seed keys, jitted vmapped init, jitted vmapped run) for `seeds` seeds of `config`.

    shard: None (default: one device, as JAX places it), "seeds" (the [S] axis split over all local
    devices, or `devices`) or "envs" (each seed's env batch split over them, parameters
    replicated); see cairl_jax.sharding. seeds resp. config.num_envs must be divisible by the
    device count (ValueError naming the field otherwise). env: the built env (default
    envs_mjx.make(config.env)).
    """
    env = envs_mjx.make(config.env) if env is None else env
    trainer = make_trainer(config, env)
    keys = jax.random.split(jax.random.PRNGKey(base_seed), seeds)
    mesh = None if shard is None else sharding.mesh(devices)
    init, run = sharding.jit_functions(trainer, shard, mesh, seeds=seeds, num_envs=config.num_envs)
    return trainer, keys, init, run


def state_template(config: Config, hparams: HParams, expert, seeds: int, base_seed: int = 0):
    """The vmapped TrainState's shapes and dtypes (jax.eval_shape of init; nothing is computed)."""
    trainer, keys, init, _ = make_seed_functions(config, seeds, base_seed)
    return jax.eval_shape(init, keys, hparams.as_arrays(), expert)


def train_seeds(config: Config, hparams: HParams, expert, seeds: int, base_seed: int = 0, chunk: int = 10,
                on_chunk=None, label: str = "", states=None, start: int = 0, after_chunk=None, after_init=None, functions=None,
                shard: str | None = None):
    """Trains `seeds` seeds as one vmapped program, in jitted chunks of `chunk` iterations.

    on_chunk(first_iteration, metrics: dict of [S, chunk] numpy arrays) is called after each chunk.
    To continue a run, pass its `states` (leading [S] axis) and the iterations already `start`ed;
    chunks then run from `start` to config.num_iterations with the same boundaries as a run from 0
    (multiples of `chunk`, assuming `start` is one). after_init(states), if given, is called once
    with the initial states; after_chunk(done, states, metrics) after each chunk (after on_chunk) --
    a true return value stops training early. functions: make_seed_functions(config, seeds, base_seed)
    to reuse (and not recompile) across calls; build them with the same `shard`.
    shard: None | "seeds" | "envs", multi-device layout over all local devices (see
    make_seed_functions); given `states` are moved to it first. The default runs as before.
    Returns (trainer, final states with a leading [S] axis, wall seconds).
    """
    if functions is None:  # (without shard=, as before, when there is none: tests patch make_seed_functions)
        functions = (make_seed_functions(config, seeds, base_seed) if shard is None
                     else make_seed_functions(config, seeds, base_seed, shard=shard))
    trainer, keys, init, run = functions
    hp = hparams.as_arrays()
    t0 = time.perf_counter()
    if states is None:
        states = init(keys, hp, expert)
        start = 0
    elif shard is not None:
        states = sharding.place(states, shard, sharding.mesh())
    if after_init is not None:
        after_init(states)
    progress = Progress(config.num_iterations, label)
    done = start
    while done < config.num_iterations:
        n = min(chunk, config.num_iterations - done)
        states, metrics = run(states, hp, expert, n)
        metrics = jax.device_get(metrics)
        if on_chunk is not None:
            on_chunk(done, metrics)
        done += n
        last = metrics["episode_length"][:, -1]
        last = last[np.isfinite(last)]
        progress.update(done, f"ep_len {float(np.mean(last)):.1f}" if last.size else "ep_len -")
        if after_chunk is not None and after_chunk(done, states, metrics):
            break
    jax.block_until_ready(states)
    return trainer, states, time.perf_counter() - t0


def evaluate_seeds(trainer, states, key, episodes: int):
    """Evaluation episodes for each seed: dict of numpy arrays with a leading [S] axis."""
    ev = jax.jit(jax.vmap(trainer.evaluate, in_axes=(0, None, None)), static_argnums=2)(states, key, episodes)
    return jax.device_get(ev)


def multigoal_summary(lengths: np.ndarray, goals: np.ndarray) -> dict:
    """lengths, goals: [S, E]. Pooled episode-length mean/std, right-side ratio, and its spread over seeds."""
    pooled = episode_stats(lengths.reshape(-1), goals.reshape(-1).astype(np.int64))
    per_seed = [episode_stats(l, g.astype(np.int64))["right_ratio"] for l, g in zip(lengths, goals)]
    return {
        "episode_length_mean": float(pooled["episode_length_mean"]),
        "episode_length_std": float(pooled["episode_length_std"]),
        "right_ratio": float(pooled["right_ratio"]),
        "right_ratio_seed_std": float(np.std(per_seed)),
        "success": float(pooled["success"]),
        "goal_shares": [float(np.mean(goals == g)) for g in range(int(goals.max(initial=0)) + 1)],
        "episodes": int(lengths.size),
    }


def config_dict(config: Config, hparams: HParams) -> dict:
    return {"config": dataclasses.asdict(config), "hparams": {k: float(v) for k, v in hparams._asdict().items()}}


def write_atomic(path: str, text: str) -> None:
    """Write `text` to `path` through a temporary file and a rename, so a reader never sees half a file."""
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def write_json(path: str, obj) -> None:
    write_atomic(path, json.dumps(obj, indent=2))


def finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None
