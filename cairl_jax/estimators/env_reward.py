"""The environment's own reward as a (parameter-free) `RewardEstimator`: plain RL, for experts.

With it the trainer is ordinary PPO on the ground-truth reward (how the experts are trained); with the
"none" regulariser the per-step PPO reward is `alpha * r_env`, so alpha is a reward scale.
"""
from __future__ import annotations

import jax.numpy as jnp

from cairl_jax.estimators.base import RewardEstimator
from cairl_jax.types import Transition


def env_reward() -> RewardEstimator:
    """reward(state, batch [B]) = batch.reward; nothing to learn."""

    def init(key, sample: Transition):
        return ()

    def update(state, expert: Transition, policy: Transition, key):
        return state, {}

    def reward(state, batch: Transition):
        return jnp.asarray(batch.reward, jnp.float32)

    return RewardEstimator(init, update, reward)
