"""Reward estimators as values (`RewardEstimator`) and the discriminator parts they are built from.
The methods that pair an estimator with a policy regulariser, and their registry: `cairl_jax.methods`."""
from __future__ import annotations

import optax

from cairl_jax.estimators.absorbing import with_absorbing_state
from cairl_jax.estimators import rewards
from cairl_jax.estimators.airl import airl, airl_discriminator
from cairl_jax.estimators.base import (Discriminator, RewardEstimator, add_regularisers, chain, discriminator,
                                       gradient_penalty, obs_action, with_extras)
from cairl_jax.estimators.cairl import (POTENTIAL, STATE_LOGIT, TARGET_POTENTIAL, cairl, reward_discriminator,
                                       state_discriminator)
from cairl_jax.estimators.columns import with_observation_columns
from cairl_jax.estimators.env_reward import env_reward
from cairl_jax.estimators.gail import fairl, fairl_discriminator, gail, gail_discriminator, sa_discriminator


def disc_optimizer(lr) -> optax.GradientTransformation:
    """Adam(beta1=0, beta2=0.99) (Table 3); `lr` may be traced."""
    return optax.adam(lr, b1=0.0, b2=0.99)


__all__ = ["Discriminator", "POTENTIAL", "RewardEstimator", "STATE_LOGIT", "add_regularisers", "airl",
           "airl_discriminator", "cairl", "chain", "disc_optimizer", "discriminator", "env_reward", "fairl",
           "fairl_discriminator", "gail", "gail_discriminator", "gradient_penalty", "obs_action", "reward_discriminator",
           "rewards", "sa_discriminator", "state_discriminator", "TARGET_POTENTIAL", "with_absorbing_state", "with_extras", "with_observation_columns"]
