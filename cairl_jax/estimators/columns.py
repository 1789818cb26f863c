"""A reward of part of the state, as an estimator transformation.

The policy may observe more than its reward should depend on: the CAIRL paper's multi-goal Ant
states its state as [torso xy, joint angles], while a policy that walks needs height, orientation
and velocities too. `with_observation_columns(inner, columns)` shows `inner` (every discriminator
in it) only those columns of obs and next_obs; actions, rewards, flags and log_prob pass as they are.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from cairl_jax.estimators.base import RewardEstimator
from cairl_jax.types import Transition


def with_observation_columns(inner: RewardEstimator, columns: int | Sequence[int]) -> RewardEstimator:
    """inner on obs[..., columns] and next_obs[..., columns] ([B, O] -> [B, C]).

    columns: an int k (the first k, e.g. 10 for multigoal_ant's paper observation first in its full
    one) or a sequence of column indices. `annotate` hands back the full batch with inner's extras,
    so estimators chained after this one see every column. ValueError at init if the observation is
    narrower than the columns asked for.
    """
    index = np.arange(columns) if isinstance(columns, (int, np.integer)) else np.asarray(columns, np.int64)
    if index.ndim != 1 or index.size == 0 or np.any(index < 0):
        raise ValueError(f"columns must be a positive count or a non-empty list of indices >= 0, got {columns!r}")

    def cut(batch: Transition) -> Transition:
        return batch._replace(obs=batch.obs[..., index], next_obs=batch.next_obs[..., index])

    def init(key, sample):
        if sample.obs.shape[-1] <= int(index.max()):
            raise ValueError(f"with_observation_columns: column {int(index.max())} asked for, but the observation "
                             f"has {sample.obs.shape[-1]}")
        return inner.init(key, cut(sample))

    def update(state, expert, policy, key):
        return inner.update(state, cut(expert), cut(policy), key)

    def reward(state, batch):
        return inner.reward(state, cut(batch))

    def annotate(state, batch):
        return batch._replace(extras=inner.annotate(state, cut(batch)).extras)

    def potential(state, batch):
        return inner.potential(state, cut(batch))

    return RewardEstimator(init, update, reward, annotate, None if inner.potential is None else potential)
