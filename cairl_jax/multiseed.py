"""Many seeds of one config as one vmapped program: its jitted functions, training in chunks with
progress and callbacks (resume, early stop, checkpoints), evaluation per seed, and its memory.

    trainer, states, wall = train_seeds(config, hparams, expert, seeds=3)
    episodes = evaluate_seeds(trainer, states, key, 20, actions="mean")   # dict of [S, ...] arrays
"""
from __future__ import annotations

import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import envs_mjx
from cairl_jax import console, sharding
from cairl_jax.config import Config, HParams
from cairl_jax.methods import resolve as resolve_method
from cairl_jax.train import make_trainer
from cairl_jax.types import Transition


def make_env(config: Config):
    """The env a config trains in: envs_mjx.make(config.env, **config.env_params)."""
    return envs_mjx.make(config.env, **dict(config.env_params))


def make_seed_functions(config: Config, seeds: int, base_seed: int = 0, shard: str | None = None, devices=None,
                        env=None, method=None, keys=None, hp_axes=None, expert_axis=None):
    """(trainer, per-seed keys, jitted vmapped init, jitted vmapped run) for `seeds` seeds of `config`.

    shard: None (default: one device, as JAX places it), "seeds" (the [S] axis split over all local
    devices, or `devices`) or "envs" (each seed's env batch split over them, parameters
    replicated); see cairl_jax.sharding. seeds resp. config.num_envs must be divisible by the
    device count (ValueError naming the field otherwise). env: the built env (default
    make_env(config)). method: the `cairl_jax.methods.Method` to train (default: config.algo's).
    keys: the seeds' PRNG keys [S] (default: split(PRNGKey(base_seed), seeds)); hp_axes: see
    `sharding.jit_functions` (e.g. a sweep's lanes, each with its own value of one field); expert_axis:
    0 where each seed has its own expert batch (a leading [S] axis: `demos.lane_transitions`), else None.
    """
    env = make_env(config) if env is None else env
    trainer = make_trainer(config, env, resolve_method(config.algo) if method is None else method)
    keys = jax.random.split(jax.random.PRNGKey(base_seed), seeds) if keys is None else keys
    mesh = None if shard is None else sharding.mesh(devices)
    init, run = sharding.jit_functions(trainer, shard, mesh, seeds=seeds, num_envs=config.num_envs, hp_axes=hp_axes,
                                       expert_axis=expert_axis)
    return trainer, keys, init, run


def lanes(hparams: HParams, seeds: int, base_seed: int = 0, field: str | None = None, values=()):
    """(lane hparams, their vmap axes, lane keys [L]) of `seeds` seeds x `values` of the HParams `field`,
    value-major (L = seeds x len(values)): the seeds' keys split(PRNGKey(base_seed), seeds) are the
    same for every value. Without a field: the hparams' arrays, no axes (shared), the seeds' keys once
    per value (a grid over what is not an HParams field, e.g. the demo sets of `demos.lane_transitions`)."""
    keys = jax.random.split(jax.random.PRNGKey(base_seed), seeds)
    if field is None:
        return hparams.as_arrays(), None, jnp.tile(keys, (max(len(values), 1), 1))
    lane_values = jnp.repeat(jnp.asarray(values, jnp.float32), seeds)
    axes = HParams(*[0 if f == field else None for f in HParams._fields])
    return hparams.as_arrays()._replace(**{field: lane_values}), axes, jnp.tile(keys, (len(values), 1))


def state_template(config: Config, hparams: HParams, expert, seeds: int, base_seed: int = 0, keys=None,
                   hp_axes=None, expert_axis=None):
    """The vmapped TrainState's shapes and dtypes (jax.eval_shape of init; nothing is computed); keys,
    hp_axes and expert_axis as for `make_seed_functions` (hparams: the lanes' own where hp_axes says so)."""
    trainer, keys, init, _ = make_seed_functions(config, seeds, base_seed, keys=keys, hp_axes=hp_axes,
                                                 expert_axis=expert_axis)
    return jax.eval_shape(init, keys, hparams.as_arrays(), expert)


def train_seeds(config: Config, hparams: HParams, expert, seeds: int, base_seed: int = 0, chunk: int = 10,
                on_chunk=None, label: str = "", states=None, start: int = 0, after_chunk=None, after_init=None, functions=None,
                shard: str | None = None, progress_metric: str = "episode_length", cancelled=None):
    """Trains `seeds` seeds as one vmapped program, in jitted chunks of `chunk` iterations.

    on_chunk(first_iteration, metrics: dict of [S, chunk] numpy arrays) is called after each chunk.
    To continue a run, pass its `states` (leading [S] axis) and the iterations already `start`ed;
    chunks then run from `start` to config.num_iterations with the same boundaries as a run from 0
    (multiples of `chunk`, assuming `start` is one). after_init(states), if given, is called once
    with the initial states; after_chunk(done, states, metrics) after each chunk (after on_chunk) --
    a true return value stops training early. functions: make_seed_functions(config, seeds, base_seed)
    to reuse (and not recompile) across calls; build them with the same `shard`.
    shard: None | "seeds" | "envs", multi-device layout over all local devices (see
    make_seed_functions); given `states` are moved to it first.
    progress_metric: the metric shown on the progress line. cancelled: () -> bool, polled while init
    and each chunk run (see `interruptibly`); when true, KeyboardInterrupt is raised at once.
    Returns (trainer, final states with a leading [S] axis, wall seconds).
    """
    if functions is None:  # shard= only where given: a stand-in make_seed_functions need not take it
        functions = (make_seed_functions(config, seeds, base_seed) if shard is None
                     else make_seed_functions(config, seeds, base_seed, shard=shard))
    trainer, keys, init, run = functions
    hp = hparams.as_arrays()
    t0 = time.perf_counter()
    if states is None:
        states = console.interruptibly(init, keys, hp, expert, cancelled=cancelled, status=f"{label}: compiling and initialising")
        start = 0
    elif shard is not None:
        states = sharding.place(states, shard, sharding.mesh())
    if after_init is not None:
        after_init(states)
    progress = console.Progress(config.num_iterations, label, start=start)
    done = start
    while done < config.num_iterations:
        n = min(chunk, config.num_iterations - done)
        def chunk_on_host_metrics(states=states, n=n):  # the metrics come to the host; the state stays put
            new_states, metrics = run(states, hp, expert, n)
            return new_states, jax.device_get(metrics)

        first_chunk = done == start  # it compiles the train step first
        states, metrics = console.interruptibly(chunk_on_host_metrics, cancelled=cancelled,
                                        status=f"{label}: compiling the train step and its first {n} iterations"
                                        if first_chunk else None)
        if on_chunk is not None:
            on_chunk(done, metrics)
        done += n
        last = metrics[progress_metric][:, -1]
        last = last[np.isfinite(last)]
        progress.update(done, f"{progress_metric} {float(np.mean(last)):.1f}" if last.size else f"{progress_metric} -")
        if after_chunk is not None and after_chunk(done, states, metrics):
            break
    jax.block_until_ready(states)
    return trainer, states, time.perf_counter() - t0


def seed_evaluator(trainer, actions: str = "sample"):
    """evaluate(states, key, episodes) -> evaluation episodes for each seed of `states` (leading [S]
    axis), `actions` "sample" or "mean": dict of numpy arrays with a leading [S] axis. Compiled once
    per episode count."""
    run = jax.jit(jax.vmap(lambda state, key, episodes: trainer.evaluate(state, key, episodes, actions),
                           in_axes=(0, None, None)), static_argnums=2)
    return lambda states, key, episodes: jax.device_get(run(states, key, episodes))


def evaluate_seeds(trainer, states, key, episodes: int, actions: str = "sample"):
    """Evaluation episodes for each seed: dict of numpy arrays with a leading [S] axis."""
    return seed_evaluator(trainer, actions)(states, key, episodes)


def available_memory() -> tuple[int, str]:
    """(bytes, what): the default device's memory limit (GPU), or the machine's physical memory (CPU)."""
    device = jax.devices()[0]
    stats = device.memory_stats() if device.platform != "cpu" else None
    if stats and stats.get("bytes_limit"):
        return int(stats["bytes_limit"]), f"{device.device_kind} memory"
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"), "this machine's memory"


def gib(n: float) -> str:
    return f"{n / 2**30:,.1f} GiB"


def training_memory(config: Config, seeds: int) -> int:
    """A lower bound on the bytes one training run of `config` x `seeds` holds: the training state
    (shapes from jax.eval_shape, nothing computed) and four copies of a rollout's transitions (raw,
    normalised, the discriminators' rows, the PPO batch)."""
    env = make_env(config)
    o, d = env.observation_size, env.action_size
    dummy = Transition(*(jax.ShapeDtypeStruct((2,) + s, jnp.float32) for s in [(o,), (d,), (), (o,), (), (), ()]),
                       extras={})
    trainer = make_trainer(config, env, resolve_method(config.algo))
    init = jax.vmap(trainer.init, in_axes=(0, None, None))
    state = jax.eval_shape(init, jax.random.split(jax.random.PRNGKey(0), seeds), HParams().as_arrays(), dummy)
    state_bytes = sum(x.size * x.dtype.itemsize for x in jax.tree_util.tree_leaves(state))
    row_bytes = 4 * (2 * o + d + 5)
    return state_bytes + 4 * seeds * config.batch_size * row_bytes
