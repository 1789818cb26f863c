"""Running (exponential moving average) mean/variance normalisation of network inputs."""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class RunningStats(NamedTuple):
    mean: jax.Array  # [d]
    var: jax.Array  # [d]
    count: jax.Array  # [] number of updates; the first one replaces the initial values


def init(size: int) -> RunningStats:
    return RunningStats(jnp.zeros((size,)), jnp.ones((size,)), jnp.zeros((), jnp.int32))


def update(stats: RunningStats, batch: jax.Array, decay: float = 0.99) -> RunningStats:
    """EMA update from a batch [..., d]: m <- decay m + (1-decay) mean(batch), same for var.

    The first update takes the batch moments as they are, so early inputs are not squashed by
    the arbitrary (0, 1) start.
    """
    x = batch.reshape(-1, batch.shape[-1])
    b_mean = jnp.mean(x, axis=0)
    b_var = jnp.var(x, axis=0)
    w = jnp.where(stats.count == 0, 0.0, decay)
    mean = w * stats.mean + (1 - w) * b_mean
    # Variance of the mixture of the old and the new distribution around the new mean.
    var = w * (stats.var + (stats.mean - mean) ** 2) + (1 - w) * (b_var + (b_mean - mean) ** 2)
    return RunningStats(mean, var, stats.count + 1)


def normalize(stats: RunningStats, x: jax.Array, clip: float = 10.0) -> jax.Array:
    return jnp.clip((x - stats.mean) * jax.lax.rsqrt(stats.var + 1e-8), -clip, clip)
