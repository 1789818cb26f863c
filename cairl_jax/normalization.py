"""Running (exponential moving average) mean/variance normalisation of network inputs, and a reward
scale from the spread of discounted returns."""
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


def update(stats: RunningStats, batch: jax.Array, decay: float | None = 0.99) -> RunningStats:
    """EMA update from a batch [..., d]: m <- decay m + (1-decay) mean(batch), same for var.

    The first update takes the batch moments as they are, so early inputs are not squashed by
    the arbitrary (0, 1) start. decay None: the mean over every update so far, each batch weighing
    the same (after n updates, m <- n/(n+1) m + 1/(n+1) mean(batch)).
    """
    x = batch.reshape(-1, batch.shape[-1])
    return update_moments(stats, jnp.mean(x, axis=0), jnp.var(x, axis=0), decay)


def update_mixture(stats: RunningStats, batch_a: jax.Array, batch_b: jax.Array,
                   decay: float | None = 0.99) -> RunningStats:
    """EMA update from the equal-parts mixture of two batches [..., d] (whatever their sizes):
    mean = (m_a + m_b) / 2, var = (v_a + v_b) / 2 + ((m_a - m_b) / 2)^2."""
    a, b = batch_a.reshape(-1, batch_a.shape[-1]), batch_b.reshape(-1, batch_b.shape[-1])
    m_a, m_b = jnp.mean(a, axis=0), jnp.mean(b, axis=0)
    var = 0.5 * (jnp.var(a, axis=0) + jnp.var(b, axis=0)) + (0.5 * (m_a - m_b)) ** 2
    return update_moments(stats, 0.5 * (m_a + m_b), var, decay)


def update_moments(stats: RunningStats, b_mean: jax.Array, b_var: jax.Array,
                   decay: float | None = 0.99) -> RunningStats:
    """`update` from a batch's moments, mean [d] and var [d]."""
    n = stats.count.astype(jnp.float32)
    w = n / (n + 1.0) if decay is None else jnp.where(stats.count == 0, 0.0, decay)
    mean = w * stats.mean + (1 - w) * b_mean
    # Variance of the mixture of the old and the new distribution around the new mean.
    var = w * (stats.var + (stats.mean - mean) ** 2) + (1 - w) * (b_var + (b_mean - mean) ** 2)
    return RunningStats(mean, var, stats.count + 1)


def normalize(stats: RunningStats, x: jax.Array, clip: float = 10.0) -> jax.Array:
    return jnp.clip((x - stats.mean) * jax.lax.rsqrt(stats.var + 1e-8), -clip, clip)


class ReturnStats(NamedTuple):
    """A reward scale from the spread of discounted returns (OpenAI baselines' VecNormalize, whose
    PPO2 runs on MuJoCo use it): each env's running return and the EMA of the returns' moments."""

    returns: jax.Array  # [B] discounted return of each env's episode so far
    moments: RunningStats  # [1]


def init_returns(num_envs: int) -> ReturnStats:
    return ReturnStats(jnp.zeros((num_envs,)), init(1))


def scale_by_return_std(stats: ReturnStats, rewards: jax.Array, done: jax.Array, gamma: float,
                        decay: float = 0.99, clip: float = 10.0):
    """Rewards divided by the standard deviation of the discounted return, as VecNormalize does:

        R_t = gamma R_{t-1} + r_t  (R set to 0 after an episode ends, done_t = 1)
        r'_t = clip(r_t / sqrt(Var[R] + 1e-8), -clip, clip)

    with Var[R] the EMA (`update`) of the rollout's R_t moments. A common scale leaves the
    optimal policy unchanged; it keeps the value network's targets near unit size whatever the
    reward's level. rewards, done: [T, B] -> (scaled [T, B], new stats, inverse std []).
    """
    def accumulate(ret, x):
        r, d = x
        ret = gamma * ret + r
        return ret * (1.0 - d), ret

    last, returns = jax.lax.scan(accumulate, stats.returns, (rewards, done))
    moments = update(stats.moments, returns[..., None], decay)
    inv_std = jax.lax.rsqrt(moments.var[0] + 1e-8)
    return jnp.clip(rewards * inv_std, -clip, clip), ReturnStats(last, moments), inv_std
