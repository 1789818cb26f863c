"""What the benchmarks share: timed calls, memory accounts, a stepper of random actions, env specs
(NAME or NAME@PRESET), and a dummy expert."""
from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

import envs_mjx
from cairl_jax import sharding
from cairl_jax.types import Transition


def _stepper(reset, step, action_size: int, num_envs: int, steps: int, mesh=None):
    """jit: (key) -> final states after `steps` vmapped steps of uniform random actions.
    mesh: split the env batch over its devices (SPMD), as the training's shard="envs" does."""
    def place(s):
        if mesh is None:
            return s
        return jax.lax.with_sharding_constraint(s, jax.tree_util.tree_map(lambda _: sharding.split(mesh, 0), s))

    def run(key):
        k_reset, k_act = jax.random.split(key)
        state = place(jax.vmap(reset)(jax.random.split(k_reset, num_envs)))

        def body(s, k):
            a = jax.random.uniform(k, (num_envs, action_size), minval=-1.0, maxval=1.0)
            return place(jax.vmap(step)(place(s), a)), ()

        state, _ = jax.lax.scan(body, state, jax.random.split(k_act, steps))
        return state

    return jax.jit(run)


def _time_calls(fn, repeats: int):
    """Seconds of each of `repeats` calls of fn() (fn blocks until its results are ready)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), times


def _memory(device) -> dict:
    """The device allocator's figures (None where the backend keeps none, e.g. CPU). The peak is
    over the whole process so far: JAX cannot reset it, so it bounds every program run before."""
    try:
        stats = device.memory_stats() or {}
    except Exception:  # a backend without the query
        stats = {}
    return {"peak_bytes_in_use": stats.get("peak_bytes_in_use"), "bytes_in_use": stats.get("bytes_in_use")}


def _program_memory(compiled) -> dict | None:
    """XLA's own account of one compiled program: arguments, outputs, temporaries, donated aliases."""
    try:
        m = compiled.memory_analysis()
    except Exception:
        return None
    if m is None:
        return None
    out = {k: int(getattr(m, k)) for k in ("argument_size_in_bytes", "output_size_in_bytes", "alias_size_in_bytes",
                                          "temp_size_in_bytes", "generated_code_size_in_bytes")}
    out["total_bytes"] = (out["argument_size_in_bytes"] + out["output_size_in_bytes"] - out["alias_size_in_bytes"]
                          + out["temp_size_in_bytes"])
    return out


def dummy_expert(key, obs_size: int, action_size: int, rows: int = 4096):
    """A Transition [rows] of random numbers with the env's sizes: expert *content* does not change speed."""
    k_obs, k_next, k_act = jax.random.split(key, 3)
    zeros = jnp.zeros((rows,))
    return Transition(obs=jax.random.normal(k_obs, (rows, obs_size)),
                      action=jax.random.uniform(k_act, (rows, action_size), minval=-0.99, maxval=0.99),
                      reward=zeros, next_obs=jax.random.normal(k_next, (rows, obs_size)), terminated=zeros,
                      truncated=zeros, log_prob=zeros, extras={})


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text.lower()).strip("_") or "device"


def _fmt(x, spec: str, none: str = "-") -> str:
    return none if x is None else format(x, spec)


def split_env_spec(spec: str) -> tuple:
    """'hopper@standard' -> ('hopper', {'physics': 'standard'}); 'hopper' -> ('hopper', {})."""
    name, _, physics = spec.partition("@")
    return name, ({"physics": physics} if physics else {})


def _valid_spec(spec: str) -> bool:
    name, params = split_env_spec(spec)
    return name in envs_mjx.ENV_NAMES and (not params or (envs_mjx.has_physics(name)
                                                          and params["physics"] in envs_mjx.PHYSICS_PRESETS))


def make_bench_env(spec: str):
    """The env of a bench spec: a task name, optionally with '@PRESET' (e.g. ant@standard)."""
    name, params = split_env_spec(spec)
    return envs_mjx.make(name, **params)
