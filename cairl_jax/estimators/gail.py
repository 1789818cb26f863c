"""GAIL (Ho & Ermon, 2016) and FAIRL (Ghasemipour et al., 2020): one (s, a) discriminator d(s, a),
logistic loss and a gradient penalty; the reward is `rewards.gail_reward` resp. `fairl_reward` of d.
"""
from __future__ import annotations

from typing import Callable

import optax

from cairl_jax.estimators import rewards
from cairl_jax.estimators.base import Discriminator, RewardEstimator, discriminator, gradient_penalty, obs_action
from cairl_jax.networks import HIDDEN, scalar_mlp


def sa_discriminator(reward_of_logit: Callable, *, gp_coef, hidden=HIDDEN) -> Discriminator:
    """A discriminator d(s, a) on [obs, action], reward = reward_of_logit(d), with a gradient penalty;
    networks["logit"](params, x [B, o + d]) -> [B]."""
    net = scalar_mlp(hidden)

    def logit_of_inputs(params, x):
        return net.apply(params, x)[..., 0]

    def logits(params, batch):
        return logit_of_inputs(params, obs_action(batch))

    return Discriminator(
        init=lambda key, sample: net.init(key, obs_action(sample)),
        logits=logits,
        reward=lambda params, batch: reward_of_logit(logits(params, batch)),
        regularisers=(gradient_penalty(obs_action, logit_of_inputs, gp_coef),),
        networks={"logit": logit_of_inputs},
    )


def gail_discriminator(*, gp_coef, hidden=HIDDEN) -> Discriminator:
    """GAIL's parts: a critic d(s, a) (an MLP of [obs, action]), logistic loss with a zero-centred
    gradient penalty, reward softplus(d) = -log(1 - D) ([B] transitions -> [B])."""
    return sa_discriminator(rewards.gail_reward, gp_coef=gp_coef, hidden=hidden)


def fairl_discriminator(*, gp_coef, hidden=HIDDEN) -> Discriminator:
    """FAIRL's parts: GAIL's critic and loss, reward exp(d) (-d), clipped (`rewards.fairl_reward`)."""
    return sa_discriminator(rewards.fairl_reward, gp_coef=gp_coef, hidden=hidden)


def gail(optimizer: optax.GradientTransformation, *, num_steps, minibatch_size, gp_coef, hidden=HIDDEN) -> RewardEstimator:
    """GAIL (Ho & Ermon, 2016): `gail_discriminator` trained by `optimizer`, `num_steps` steps of
    `minibatch_size` rows of each side per update."""
    return discriminator(gail_discriminator(gp_coef=gp_coef, hidden=hidden), optimizer, num_steps=num_steps,
                         minibatch_size=minibatch_size)


def fairl(optimizer: optax.GradientTransformation, *, num_steps, minibatch_size, gp_coef, hidden=HIDDEN) -> RewardEstimator:
    """FAIRL (Ghasemipour et al., 2019): `fairl_discriminator` trained like `gail`."""
    return discriminator(fairl_discriminator(gp_coef=gp_coef, hidden=hidden), optimizer, num_steps=num_steps,
                         minibatch_size=minibatch_size)
