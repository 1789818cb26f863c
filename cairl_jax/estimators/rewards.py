"""Rewards as functions of a discriminator's logit d (all [B] -> [B]), for `Discriminator.reward`.

    log_odds_reward: log D - log(1 - D) = d        (AIRL's f - log pi; a state-only GAIL's d(s'))
    gail_reward:     -log(1 - D) = softplus(d)     (positive: survival-biased)
    fairl_reward:    exp(d) (-d), clipped to [-FAIRL_CLIP, FAIRL_CLIP]   (FAIRL's forward-KL reward)
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

FAIRL_CLIP = 10.0


def log_odds_reward(d):
    """r = log D - log(1 - D) = d, the discriminator's logit itself: [B] -> [B]."""
    return d


def gail_reward(d):
    """r = -log(1 - D) = softplus(d), GAIL's reward (always positive): [B] -> [B]."""
    return jax.nn.softplus(d)


def fairl_reward(d):
    """FAIRL's reward of a critic's logits: r = exp(d) (-d), clipped to [-FAIRL_CLIP, FAIRL_CLIP]; [B] -> [B]."""
    d = jnp.minimum(d, jnp.log(FAIRL_CLIP) + 1.0)  # keeps exp(d) finite where the clip binds anyway
    return jnp.clip(jnp.exp(d) * (-d), -FAIRL_CLIP, FAIRL_CLIP)
