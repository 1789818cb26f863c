"""Absorbing-state handling (Kostrikov et al., 2018, "DAC") as an estimator transformation.

Observations get one indicator feature. A transition into a true terminal state is rewritten to
enter the absorbing state s_a = (0, ..., 0, 1), and each such row also contributes an absorbing
self-loop (s_a, 0, s_a) to the discriminator, weighted by the termination flag (batches keep a
static size). The policy, which sees value 0 after a termination, gets the absorbing loop's
discounted value in closed form on the terminating step:

    r'(s, a, s') = r(s, a, s_a) + term * gamma / (1 - gamma) * r(s_a, 0, s_a).

Inside the absorbing state the policy is undefined, so its log-density is taken as uniform.
The wrapped estimator's `annotate` is not forwarded (its batches have another shape), so wrap the
last estimator of a chain, not an annotating one.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from cairl_jax import distributions as dist
from cairl_jax.estimators.base import RewardEstimator
from cairl_jax.types import Transition


def _split(batch: Transition) -> tuple[Transition, Transition]:
    """[B] batch -> (rewritten batch [B], absorbing self-loops [B]), obs sizes + 1."""
    n = batch.obs.shape[0]
    zero, one = jnp.zeros((n, 1)), jnp.ones((n, 1))
    absorbing = jnp.concatenate([jnp.zeros_like(batch.obs), one], axis=-1)
    term = batch.terminated
    main = batch._replace(
        obs=jnp.concatenate([batch.obs, zero], axis=-1),
        next_obs=jnp.where(term[:, None] > 0, absorbing, jnp.concatenate([batch.next_obs, zero], axis=-1)),
        terminated=jnp.zeros_like(term),
        extras={**batch.extras, "weight": batch.extras.get("weight", jnp.ones_like(term))},
    )
    loops = batch._replace(
        obs=absorbing,
        action=jnp.zeros_like(batch.action),
        next_obs=absorbing,
        terminated=jnp.zeros_like(term),
        truncated=jnp.zeros_like(term),
        log_prob=jnp.full_like(term, dist.log_uniform_density(batch.action.shape[-1])),
        extras={**batch.extras, "weight": term},
    )
    return main, loops


def _concat(a: Transition, b: Transition) -> Transition:
    return jax.tree_util.tree_map(lambda x, y: jnp.concatenate([x, y], axis=0), a, b)


def with_absorbing_state(inner: RewardEstimator, gamma: float) -> RewardEstimator:
    """`inner` trained and rewarding with absorbing states (the module docstring): its batches gain the
    indicator feature and the weighted self-loop rows; its reward r'(s, a, s') adds the absorbing
    loop's discounted value on terminating steps. [B] transitions -> [B] rewards."""
    def augment(batch):
        return _concat(*_split(batch))

    def init(key, sample):
        return inner.init(key, augment(sample))

    def update(state, expert, policy, key):
        return inner.update(state, augment(expert), augment(policy), key)

    def reward(state, batch):
        main, loops = _split(batch)
        return inner.reward(state, main) + batch.terminated * gamma / (1.0 - gamma) * inner.reward(state, loops)

    def potential(state, batch):  # of the states themselves: the absorbing indicator off
        return inner.potential(state, _split(batch)[0])

    return RewardEstimator(init, update, reward, potential=None if inner.potential is None else potential)
