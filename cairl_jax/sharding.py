"""Local multi-device execution with `jax.sharding`: one program, SPMD over a 1-D mesh.

Two layouts of a TrainState over the devices of one host (`mesh()`, axis `AXIS`):

- ``"seeds"``: a vmapped TrainState (every leaf has a leading [S] axis) split along S; each device
  trains S / D seeds. Nothing is communicated between devices.
- ``"envs"``: the env carry (`state.envs`, leading [num_envs] axis, after the [S] axis if vmapped)
  split along num_envs; parameters, optimiser and estimator states, normaliser and key are
  replicated. The rollout runs on each device's share of the envs; XLA inserts the collectives
  for the batch-wide reductions (normaliser moments, discriminator and PPO minibatches), so the
  results equal one device's up to the order of floating-point reductions.

Both are plain `jax.jit` with `in_shardings`/`out_shardings` (no pmap, no device_put_replicated),
so they run unchanged on JAX 0.10 and 0.11, on CPU (`XLA_FLAGS=--xla_force_host_platform_device_count=4`)
and GPU. With one device every layout is the unsharded program.

    m = sharding.mesh()
    init, run = sharding.jit_functions(trainer, "envs", m, seeds=4, num_envs=config.num_envs)
    states = init(keys, hp, expert)                 # sharded as the layout says
    states, metrics = run(states, hp, expert, 10)   # SPMD over every device of `m`
"""
from __future__ import annotations

from typing import Sequence

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from cairl_jax import normalization
from cairl_jax.train import TrainState

AXIS = "devices"
SHARD_CHOICES = ("seeds", "envs")


def mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
    """A 1-D mesh with axis `AXIS` over `devices` (default: all local devices)."""
    devices = list(jax.local_devices() if devices is None else devices)
    if not devices:
        raise ValueError("mesh: need at least one device")
    return Mesh(np.asarray(devices, dtype=object), (AXIS,))


def num_devices(m: Mesh) -> int:
    return int(m.devices.size)


def replicated(m: Mesh) -> NamedSharding:
    return NamedSharding(m, P())


def split(m: Mesh, dim: int = 0) -> NamedSharding:
    """Sharding that splits axis `dim` of an array over the mesh (every other axis whole)."""
    return NamedSharding(m, P(*([None] * dim), AXIS))


def check_shard(shard: str | None) -> None:
    if shard is not None and shard not in SHARD_CHOICES:
        raise ValueError(f"shard must be None or one of {', '.join(SHARD_CHOICES)}; got {shard!r}")


def check_divisible(shard: str | None, m: Mesh, *, seeds: int | None = None, num_envs: int | None = None) -> None:
    """Raise ValueError naming the field when the sharded axis does not split evenly over the mesh."""
    check_shard(shard)
    d = num_devices(m)
    field, n = {"seeds": ("seeds", seeds), "envs": ("num_envs", num_envs), None: (None, None)}[shard]
    if n is not None and n % d:
        raise ValueError(f"{field} ({n}) must be divisible by the number of devices ({d}) for shard={shard!r}")


def state_shardings(shard: str | None, m: Mesh, seed_axis: bool = True):
    """A pytree *prefix* of shardings for a TrainState (vmapped if `seed_axis`) under layout `shard`,
    usable as `in_shardings`/`out_shardings` of jit or with `jax.device_put` (via `place`).
    None for shard=None (leave placement to JAX)."""
    check_shard(shard)
    if shard is None:
        return None
    if shard == "seeds":
        if not seed_axis:
            raise ValueError("shard='seeds' needs a vmapped state with a leading seed axis")
        return split(m, 0)
    rep, per_env = replicated(m), split(m, 1 if seed_axis else 0)
    return TrainState(params=rep, opt_state=rep, estimator_state=rep, obs_stats=rep, envs=per_env, key=rep,
                      iteration=rep, replay=rep, task_param=rep,
                      return_stats=normalization.ReturnStats(returns=per_env, moments=rep))


def _full(prefix, tree):
    """Expand a sharding prefix to one sharding per leaf of `tree` (None subtrees stay None)."""
    return jax.tree_util.tree_map(lambda s, sub: jax.tree_util.tree_map(lambda _: s, sub), prefix, tree,
                                  is_leaf=lambda x: isinstance(x, NamedSharding))


def place(state, shard: str | None, m: Mesh, seed_axis: bool = True):
    """`state` (arrays on any device, or numpy) moved to the layout `shard` on `m` (no copy where it already is)."""
    prefix = state_shardings(shard, m, seed_axis)
    if prefix is None:
        return state
    return jax.device_put(state, _full(prefix, state))


def constrain(state, shard: str | None, m: Mesh, seed_axis: bool = True):
    """Inside jit: `jax.lax.with_sharding_constraint` of a TrainState to the layout `shard` (None: as is)."""
    prefix = state_shardings(shard, m, seed_axis)
    if prefix is None:
        return state
    return jax.lax.with_sharding_constraint(state, _full(prefix, state))


def jit_functions(trainer, shard: str | None, m: Mesh | None = None, *, seeds: int | None = None,
                  num_envs: int | None = None, donate: bool = True, hp_axes=None, expert_axis=None):
    """(init, run), jitted for the layout `shard` on mesh `m` (default: all local devices).

    seeds=None: single-seed `trainer.init(key, hp, expert)` / `trainer.run(state, hp, expert, n)`;
    seeds=S: the vmapped ones, with keys [S] and states with a leading [S] axis (as
    a caller's multi-seed set-up); hp_axes: the hyperparameters' vmap axes there (None:
    shared by every seed; an HParams of 0 / None: per-seed values of those fields, e.g. a sweep's
    grid); expert_axis: the expert batch's (None: one batch for every seed; 0: a batch per seed, leading
    [S] axis, e.g. `demos.lane_transitions`' demo sets of different sizes). `run`'s iteration count is static and its state
    argument is donated unless donate=False. Pass num_envs (and seeds) to have their divisibility
    by the device count checked here, with a ValueError naming the field.
    """
    check_shard(shard)
    vmapped = seeds is not None
    if shard == "seeds" and not vmapped:
        raise ValueError("shard='seeds' needs seeds=S (a vmapped state)")
    init_fn, run_fn = trainer.init, trainer.run
    if vmapped:
        init_fn = jax.vmap(trainer.init, in_axes=(0, hp_axes, expert_axis))
        run_fn = jax.vmap(trainer.run, in_axes=(0, hp_axes, expert_axis, None))
    donate_argnums = (0,) if donate else ()
    if shard is None:
        return (jax.jit(init_fn),
                jax.jit(run_fn, static_argnums=3, donate_argnums=donate_argnums))
    m = mesh() if m is None else m
    check_divisible(shard, m, seeds=seeds, num_envs=num_envs)
    st = state_shardings(shard, m, vmapped)
    # Metrics: [S, n] per seed, split like the seeds; scalars of the whole batch otherwise.
    met = split(m, 0) if shard == "seeds" else replicated(m)
    # None: keys, hyperparameters and expert are placed by JAX (the partitioner replicates them
    # or splits them as the computation needs), so uncommitted arrays from anywhere are accepted.
    init = jax.jit(init_fn, out_shardings=st)
    run = jax.jit(run_fn, in_shardings=(st, None, None), out_shardings=(st, met), static_argnums=3,
                  donate_argnums=donate_argnums)
    return init, run
