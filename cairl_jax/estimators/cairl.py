"""CAIRL (Sec. 5.1): a state discriminator D_phi(s) and a reward/potential discriminator D_theta,psi.

State discriminator:   logit d_phi(s); logistic loss + gradient penalty.
Reward discriminator (Eq. 5, 7):
    f(s, a, s') = r_theta(s, a) + gamma h_bar(s') - h_psi(s),
    h_bar(s')   = 0 at a true terminal state, stop_grad(h_psi(s')) otherwise, evaluated once per
                  update with the parameters from before it (target="update", the default: a
                  target potential refreshed every iteration; re-evaluating it after every step
                  let r and h drift apart on the multi-goal tasks), or at
                  every gradient step with the current parameters (target="step", App. D.2),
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
from cairl_jax.estimators.base import Discriminator, RewardEstimator, chain, discriminator, gradient_penalty, with_extras
from cairl_jax.networks import HIDDEN, scalar_mlp
from cairl_jax.types import Transition

STATE_LOGIT = "state_logit"
TARGET_POTENTIAL = "target_potential"
POTENTIAL = "potential"  # h_psi(s) of a minibatch row, from the logit's pass (see base.discriminator)
REWARD_PRE = "reward_preactivation"  # r_theta's output before the softplus, likewise


def state_discriminator(*, gp_coef, hidden=HIDDEN) -> Discriminator:
    """D_phi(s) = sigmoid(d_phi(s)), logistic loss and a gradient penalty; annotates batches with
    extras["state_logit"] = d_phi(s); networks["logit"](params, obs) = d_phi."""
    net = scalar_mlp(hidden)

    def logit_of_obs(params, obs):
        return net.apply(params, obs)[..., 0]

    def logits(params, batch):
        return logit_of_obs(params, batch.obs)

    def annotate(params, batch):
        return with_extras(batch, **{STATE_LOGIT: jax.lax.stop_gradient(logits(params, batch))})

    return Discriminator(init=lambda key, sample: net.init(key, sample.obs), logits=logits, reward=logits,
                         regularisers=(gradient_penalty(lambda b: b.obs, logit_of_obs, gp_coef),),
                         annotate=annotate, networks={"logit": logit_of_obs})


def cairl_logit(f, state_logit, log_prob, log_u):
    """Eq. 7 as a logit: f - (-d_phi(s) + log pi(a|s) - log u); all [B] -> [B]."""
    return f - (-state_logit + log_prob - log_u)


def reward_discriminator(*, gamma, gp_coef, shaping_coef, softplus: bool = True, activation_coef=0.0,
                         hidden=HIDDEN, target: str = "update") -> Discriminator:
    """D_theta,psi of Eq. 7 (reads extras["state_logit"], so it runs after `state_discriminator` in a
    chain): logistic loss + shaping penalty + activation penalty + gradient penalty on r - h; reward
    r_theta(s, a). Its logits' extras: "potential" h_psi(s), "reward_preactivation" (and with
    target="step" "target_potential" h_bar(s')). networks: "reward" r_theta(params, obs, action),
    "potential" h_psi(params, obs). target: when h_bar(s') is evaluated, "update" (once per update,
    by `prepare`) or "step" (at every gradient step, from the current parameters)."""
    if target not in ("update", "step"):
        raise ValueError(f"target must be 'update' or 'step', got {target!r}")
    net = ShapedRewardNet(tuple(hidden), softplus)

    def r(params, obs, action):
        return net.apply(params, obs, action, method=ShapedRewardNet.reward)

    def h(params, obs):
        return net.apply(params, obs, method=ShapedRewardNet.potential)

    def prepare(params, batch: Transition):
        return with_extras(batch, **{TARGET_POTENTIAL: losses.target_potential(h(params, batch.next_obs), batch.terminated)})

    def logits(params, batch):
        r_sa, pre = net.apply(params, batch.obs, batch.action, method=ShapedRewardNet.reward_and_preactivation)
        h_s = h(params, batch.obs)
        extras = {POTENTIAL: h_s, REWARD_PRE: pre}
        if target == "step":
            extras[TARGET_POTENTIAL] = losses.target_potential(h(params, batch.next_obs), batch.terminated)
        h_bar = extras.get(TARGET_POTENTIAL, batch.extras.get(TARGET_POTENTIAL))
        f = r_sa + gamma * h_bar - h_s
        log_u = dist.log_uniform_density(batch.action.shape[-1])
        # h, h_bar and the pre-activation go to the penalties below through extras: one pass of each net.
        return cairl_logit(f, batch.extras[STATE_LOGIT], batch.log_prob, log_u), extras

    def shaping(params, expert, policy, key):
        del params, key
        penalty = lambda b: losses.shaping_penalty(b.extras[POTENTIAL], b.extras[TARGET_POTENTIAL], gamma, shaping_coef,
                                                   b.extras.get("weight"))
        return 0.5 * (penalty(expert) + penalty(policy))

    def activation(params, expert, policy, key):
        del params, key
        return losses.activation_penalty(expert.extras[REWARD_PRE], policy.extras[REWARD_PRE], activation_coef,
                                         expert.extras.get("weight"), policy.extras.get("weight"))

    def r_minus_h(params, x):
        obs, action = x
        return r(params, obs, action) - h(params, obs)

    return Discriminator(init=init_shaped(net), logits=logits, reward=lambda params, b: r(params, b.obs, b.action),
                         regularisers=(shaping, activation, gradient_penalty(sa_inputs, r_minus_h, gp_coef)),
                         prepare=prepare if target == "update" else None, networks={"reward": r, "potential": h})


def cairl(state_optimizer: optax.GradientTransformation, reward_optimizer: optax.GradientTransformation, *,
          gamma, num_steps, minibatch_size, gp_coef, shaping_coef, softplus=True, activation_coef=0.0,
          hidden=HIDDEN, target="update") -> RewardEstimator:
    """chain(("state", D_phi), ("reward", D_theta,psi)), each trained `num_steps` steps per update."""
    steps = dict(num_steps=num_steps, minibatch_size=minibatch_size)
    return chain(
        ("state", discriminator(state_discriminator(gp_coef=gp_coef, hidden=hidden), state_optimizer, **steps)),
        ("reward", discriminator(reward_discriminator(gamma=gamma, gp_coef=gp_coef, shaping_coef=shaping_coef,
                                                      softplus=softplus, activation_coef=activation_coef, hidden=hidden,
                                                      target=target),
                                 reward_optimizer, **steps)),
    )
