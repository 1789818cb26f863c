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
    return update_moments(stats, jnp.mean(x, axis=0), jnp.var(x, axis=0), decay)


def update_mixture(stats: RunningStats, batch_a: jax.Array, batch_b: jax.Array, decay: float = 0.99) -> RunningStats:
    """EMA update from the equal-parts mixture of two batches [..., d] (whatever their sizes):
    mean = (m_a + m_b) / 2, var = (v_a + v_b) / 2 + ((m_a - m_b) / 2)^2."""
    a, b = batch_a.reshape(-1, batch_a.shape[-1]), batch_b.reshape(-1, batch_b.shape[-1])
    m_a, m_b = jnp.mean(a, axis=0), jnp.mean(b, axis=0)
    var = 0.5 * (jnp.var(a, axis=0) + jnp.var(b, axis=0)) + (0.5 * (m_a - m_b)) ** 2
    return update_moments(stats, 0.5 * (m_a + m_b), var, decay)


def update_moments(stats: RunningStats, b_mean: jax.Array, b_var: jax.Array, decay: float = 0.99) -> RunningStats:
    """`update` from a batch's moments, mean [d] and var [d]."""
    w = jnp.where(stats.count == 0, 0.0, decay)
    mean = w * stats.mean + (1 - w) * b_mean
    # Variance of the mixture of the old and the new distribution around the new mean.
    var = w * (stats.var + (stats.mean - mean) ** 2) + (1 - w) * (b_var + (b_mean - mean) ** 2)
    return RunningStats(mean, var, stats.count + 1)


def normalize(stats: RunningStats, x: jax.Array, clip: float = 10.0) -> jax.Array:
    return jnp.clip((x - stats.mean) * jax.lax.rsqrt(stats.var + 1e-8), -clip, clip)
