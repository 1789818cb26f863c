"""Typed pytrees that flow between the modules."""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

Array = jax.Array


class Transition(NamedTuple):
    """A batch of transitions; every field has the same leading shape ([B] or [T, B]).

    obs, next_obs: [..., obs_size]; `next_obs` is the true successor, taken *before* any
        auto-reset, so a truncated step still carries the state it was cut at.
    action: [..., action_size], inside (-1, 1).
    reward: [...] the environment's ground-truth reward (logged, never used by IRL).
    terminated: [...] 1.0 where `next_obs` is a true terminal state (value 0).
    truncated: [...] 1.0 where a time limit cut the episode after this step (bootstrap).
    log_prob: [...] log pi(action | obs) under the policy that is being trained; filled in by
        the trainer before the reward estimators see a batch (expert batches included).
    extras: dict of [...] arrays that estimators add for the ones chained after them.
    """

    obs: Array
    action: Array
    reward: Array
    next_obs: Array
    terminated: Array
    truncated: Array
    log_prob: Array
    extras: dict = {}


def zero_transitions(rows: int, observation_size: int, action_size: int) -> Transition:
    """A batch of `rows` all-zero transitions of these sizes, no extras: the shapes an estimator or a
    trainer is built and checked with."""
    z = jnp.zeros((rows,))
    return Transition(jnp.zeros((rows, observation_size)), jnp.zeros((rows, action_size)), z,
                      jnp.zeros((rows, observation_size)), z, z, z, {})
