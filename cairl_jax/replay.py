"""The discriminators' replay of past rollouts (Table 3's "discriminator rollouts" read as a replay).

A replay holds the raw rows of the K - 1 rollouts before the current one, newest first, as one
`Transition` with leading [K - 1, N]. K = 1 is no replay (an empty leading axis): the
discriminators see the current rollout only.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from cairl_jax.types import Transition


def init(sample: Transition, num_rollouts: int, rows_per_rollout: int) -> Transition:
    """An empty replay for `num_rollouts` - 1 past rollouts of `rows_per_rollout` rows shaped like `sample`'s."""
    return jax.tree_util.tree_map(
        lambda x: jnp.zeros((num_rollouts - 1, rows_per_rollout) + x.shape[1:], x.dtype), sample)


def past_rollouts(replay: Transition, current: Transition, iteration) -> Transition:
    """The replay's K - 1 rollouts, [(K - 1) * N] rows, with the slots not filled yet (iterations
    before the K-th) holding `current` [N] again, so every row is a real policy row."""
    filled = jnp.arange(replay.obs.shape[0]) < iteration
    past = jax.tree_util.tree_map(
        lambda r, c: jnp.where(filled.reshape((-1,) + (1,) * (r.ndim - 1)), r, c[None]), replay, current)
    return jax.tree_util.tree_map(lambda x: x.reshape((-1,) + x.shape[2:]), past)


def push(replay: Transition, current: Transition) -> Transition:
    """The replay after `current` [N]: it becomes the newest, the oldest is dropped."""
    return jax.tree_util.tree_map(lambda c, r: jnp.concatenate([c[None], r[:-1]]), current, replay)
