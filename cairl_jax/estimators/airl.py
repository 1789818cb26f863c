"""AIRL (Fu et al., 2017) and its variants, on a shaped reward network.

    f(s, a, s') = g(s, a) + gamma (1 - term) h(s') - h(s)
    D = exp(f) / (exp(f) + pi(a|s))   <=>   logit = f - log pi(a|s)
    reward = log D - log(1 - D) = f - log pi(a|s)          (Eq. 13; carries the entropy itself)

`g` is linear ("airl") or ends in a softplus ("airl_softplus"); "airl_absorb" wraps AIRL in
`absorbing.with_absorbing_state`.
"""
from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax

from cairl_jax.estimators import rewards
from cairl_jax.estimators.base import Discriminator, RewardEstimator, discriminator, gradient_penalty
from cairl_jax.networks import HIDDEN, MLP
from cairl_jax.types import Transition


class ShapedRewardNet(nn.Module):
    """A reward network r(s, a) (optionally softplus-activated) and a potential network h(s)."""

    hidden: Sequence[int] = HIDDEN
    softplus: bool = False

    def setup(self):
        """Two MLPs of `hidden` units, one output each: r(s, a) and h(s)."""
        self.reward_net = MLP(tuple(self.hidden), 1)
        self.potential_net = MLP(tuple(self.hidden), 1)

    def reward_preactivation(self, obs, action):
        """The reward network's output before the (optional) softplus: [B, o], [B, d] -> [B]."""
        return self.reward_net(jnp.concatenate([obs, action], axis=-1))[..., 0]

    def reward_and_preactivation(self, obs, action):
        """(r(s, a), its pre-activation): obs [B, o], action [B, d] -> ([B], [B])."""
        pre = self.reward_preactivation(obs, action)
        return (jax.nn.softplus(pre) if self.softplus else pre), pre

    def reward(self, obs, action):
        """r(s, a): obs [B, o], action [B, d] -> [B]."""
        return self.reward_and_preactivation(obs, action)[0]

    def potential(self, obs):
        """h(s): obs [B, o] -> [B]."""
        return self.potential_net(obs)[..., 0]

    def __call__(self, obs, action, next_obs):
        return self.reward(obs, action), self.potential(obs), self.potential(next_obs)


def init_shaped(net: ShapedRewardNet):
    """init(key, sample: Transition) -> the parameters of `net` (both networks)."""
    return lambda key, sample: net.init(key, sample.obs, sample.action, sample.next_obs)


def sa_inputs(batch: Transition):
    """(obs [B, o], action [B, d]): the inputs of an (s, a) network, for `gradient_penalty`."""
    return (batch.obs, batch.action)


def airl_discriminator(*, gamma, gp_coef, softplus: bool = False, hidden=HIDDEN) -> Discriminator:
    """AIRL's parts: logit = f - log pi(a|s) with f = g + gamma (1 - term) h(s') - h(s), reward = the
    logit (`rewards.log_odds_reward`), a gradient penalty on g - h; networks "reward" g(params, obs,
    action) and "potential" h(params, obs)."""
    net = ShapedRewardNet(tuple(hidden), softplus)

    def g(params, obs, action):
        return net.apply(params, obs, action, method=ShapedRewardNet.reward)

    def h(params, obs):
        return net.apply(params, obs, method=ShapedRewardNet.potential)

    def logits(params, batch):
        f = g(params, batch.obs, batch.action) + gamma * (1.0 - batch.terminated) * h(params, batch.next_obs) - h(
            params, batch.obs)
        return f - batch.log_prob

    def g_minus_h(params, x):
        obs, action = x
        return g(params, obs, action) - h(params, obs)

    return Discriminator(init=init_shaped(net), logits=logits, reward=lambda params, b: rewards.log_odds_reward(logits(params, b)),
                         regularisers=(gradient_penalty(sa_inputs, g_minus_h, gp_coef),),
                         networks={"reward": g, "potential": h})


def airl(optimizer: optax.GradientTransformation, *, gamma, num_steps, minibatch_size, gp_coef,
         softplus: bool = False, hidden=HIDDEN) -> RewardEstimator:
    """AIRL (Fu et al., 2018): `airl_discriminator` trained by `optimizer`, `num_steps` steps of
    `minibatch_size` rows of each side per update; reward f - log pi ([B] transitions -> [B])."""
    return discriminator(airl_discriminator(gamma=gamma, gp_coef=gp_coef, softplus=softplus, hidden=hidden),
                         optimizer, num_steps=num_steps, minibatch_size=minibatch_size)
