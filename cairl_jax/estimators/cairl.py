"""CAIRL (Sec. 5.1): a state discriminator D_phi(s) and a reward/potential discriminator D_theta,psi.

State discriminator:   logit d_phi(s); logistic loss + gradient penalty.
Reward discriminator (Eq. 5, 7):
    f(s, a, s') = r_theta(s, a) + gamma h_bar(s') - h_psi(s),
    h_bar(s')   = 0 at a true terminal state, stop_grad(h_psi(s')) otherwise, evaluated once per
                  update with the parameters from before it (a target potential refreshed every
                  iteration: re-evaluating it after every step let r and h drift apart without
                  bound in our multi-goal runs, see docs/method_notes.md),
    logit       = f - (-d_phi(s) + log pi(a|s) - log u)      (d_phi, log pi precomputed),
    loss        = logistic + lambda E[(gamma h_bar(s') - h_psi(s))^2] + gradient penalty.
Policy reward: r_theta(s, a) (the trainer scales it by alpha and adds the KL-to-uniform term).
"""
from __future__ import annotations

import jax
import optax

from cairl_jax import distributions as dist
from cairl_jax import losses
from cairl_jax.estimators.airl import ShapedRewardNet, init_shaped, sa_inputs
from cairl_jax.estimators.base import RewardEstimator, chain, discriminator, gradient_penalty, with_extras
from cairl_jax.networks import HIDDEN, scalar_mlp
from cairl_jax.types import Transition

STATE_LOGIT = "state_logit"
TARGET_POTENTIAL = "target_potential"
POTENTIAL = "potential"  # h_psi(s) of a minibatch row, from the logit's pass (see base.discriminator)
REWARD_PRE = "reward_preactivation"  # r_theta's output before the softplus, likewise


def state_discriminator(optimizer, *, num_steps, minibatch_size, gp_coef, hidden=HIDDEN) -> RewardEstimator:
    """D_phi(s) = sigmoid(d_phi(s)); annotates batches with extras["state_logit"] = d_phi(s)."""
    net = scalar_mlp(hidden)

    def logit_of_obs(params, obs):
        return net.apply(params, obs)[..., 0]

    def logits(params, batch):
        return logit_of_obs(params, batch.obs)

    def annotate(params, batch):
        return with_extras(batch, **{STATE_LOGIT: jax.lax.stop_gradient(logits(params, batch))})

    return discriminator(
        lambda key, sample: net.init(key, sample.obs), logits, logits, optimizer,
        num_steps=num_steps, minibatch_size=minibatch_size,
        regularisers=[gradient_penalty(lambda b: b.obs, logit_of_obs, gp_coef)],
        annotate=annotate,
    )


def cairl_logit(f, state_logit, log_prob, log_u):
    """Eq. 7 as a logit: f - (-d_phi(s) + log pi(a|s) - log u); all [B] -> [B]."""
    return f - (-state_logit + log_prob - log_u)


def reward_discriminator(optimizer, *, gamma, num_steps, minibatch_size, gp_coef, shaping_coef,
                         softplus: bool = True, activation_coef=0.0, hidden=HIDDEN) -> RewardEstimator:
    net = ShapedRewardNet(tuple(hidden), softplus)

    def prepare(params, batch: Transition):
        h_next = net.apply(params, batch.next_obs, method=ShapedRewardNet.potential)
        return with_extras(batch, **{TARGET_POTENTIAL: losses.target_potential(h_next, batch.terminated)})

    def logits(params, batch):
        r, pre = net.apply(params, batch.obs, batch.action, method=ShapedRewardNet.reward_and_preactivation)
        h = net.apply(params, batch.obs, method=ShapedRewardNet.potential)
        f = r + gamma * batch.extras[TARGET_POTENTIAL] - h
        log_u = dist.log_uniform_density(batch.action.shape[-1])
        # h and the pre-activation go to the penalties below through extras: one pass of each net.
        return cairl_logit(f, batch.extras[STATE_LOGIT], batch.log_prob, log_u), {POTENTIAL: h, REWARD_PRE: pre}

    def shaping(params, expert, policy, key):
        del params, key
        penalty = lambda b: losses.shaping_penalty(b.extras[POTENTIAL], b.extras[TARGET_POTENTIAL], gamma, shaping_coef)
        return 0.5 * (penalty(expert) + penalty(policy))

    def activation(params, expert, policy, key):
        del params, key
        return losses.activation_penalty(expert.extras[REWARD_PRE], policy.extras[REWARD_PRE], activation_coef)

    def r_minus_h(params, x):
        obs, action = x
        return net.apply(params, obs, action, method=ShapedRewardNet.reward) - net.apply(
            params, obs, method=ShapedRewardNet.potential)

    def reward(params, batch):
        return net.apply(params, batch.obs, batch.action, method=ShapedRewardNet.reward)

    return discriminator(
        init_shaped(net), logits, reward, optimizer,
        num_steps=num_steps, minibatch_size=minibatch_size,
        regularisers=[shaping, activation, gradient_penalty(sa_inputs, r_minus_h, gp_coef)],
        prepare=prepare,
    )


def cairl(state_optimizer: optax.GradientTransformation, reward_optimizer: optax.GradientTransformation, *,
          gamma, num_steps, minibatch_size, gp_coef, shaping_coef, softplus=True, activation_coef=0.0,
          hidden=HIDDEN) -> RewardEstimator:
    common = dict(num_steps=num_steps, minibatch_size=minibatch_size, gp_coef=gp_coef, hidden=hidden)
    return chain(
        ("state", state_discriminator(state_optimizer, **common)),
        ("reward", reward_discriminator(reward_optimizer, gamma=gamma, shaping_coef=shaping_coef,
                                        softplus=softplus, activation_coef=activation_coef, **common)),
    )
