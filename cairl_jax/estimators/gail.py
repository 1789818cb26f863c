"""GAIL (Ho & Ermon, 2016) and FAIRL (Ghasemipour et al., 2020): one (s, a) discriminator d(s, a).

GAIL reward:  -log(1 - D(s, a)) = softplus(d)                 (positive: survival-biased)
FAIRL reward: exp(d) * (-d), clipped to [-FAIRL_CLIP, FAIRL_CLIP]      (forward-KL density-ratio reward)
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import optax

from cairl_jax.estimators.base import RewardEstimator, discriminator, gradient_penalty, obs_action
from cairl_jax.networks import HIDDEN, scalar_mlp

FAIRL_CLIP = 10.0


def _sa_discriminator(reward_of_logit, optimizer, *, num_steps, minibatch_size, gp_coef, hidden=HIDDEN):
    net = scalar_mlp(hidden)

    def logit_of_inputs(params, x):
        return net.apply(params, x)[..., 0]

    def logits(params, batch):
        return logit_of_inputs(params, obs_action(batch))

    return discriminator(
        lambda key, sample: net.init(key, obs_action(sample)),
        logits,
        lambda params, batch: reward_of_logit(logits(params, batch)),
        optimizer,
        num_steps=num_steps,
        minibatch_size=minibatch_size,
        regularisers=[gradient_penalty(obs_action, logit_of_inputs, gp_coef)],
    )


def gail(optimizer: optax.GradientTransformation, **kwargs) -> RewardEstimator:
    return _sa_discriminator(jax.nn.softplus, optimizer, **kwargs)


def fairl_reward(d):
    """r = exp(d) (-d), clipped to [-FAIRL_CLIP, FAIRL_CLIP]; d: [B] -> [B]."""
    d = jnp.minimum(d, jnp.log(FAIRL_CLIP) + 1.0)  # keeps exp(d) finite where the clip binds anyway
    return jnp.clip(jnp.exp(d) * (-d), -FAIRL_CLIP, FAIRL_CLIP)


def fairl(optimizer: optax.GradientTransformation, **kwargs) -> RewardEstimator:
    return _sa_discriminator(fairl_reward, optimizer, **kwargs)
