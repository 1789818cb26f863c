"""Pure loss pieces, rlax style: each function states its formula and its array shapes.

Shapes: B is a batch of transitions, T x B a time-major rollout of B parallel envs. The shapes are
asserted with chex when a function is traced (no cost when it runs).
"""
from __future__ import annotations

from typing import Callable

import chex
import jax
import jax.numpy as jnp


def weighted_mean(x, weight=None):
    """sum(w x) / sum(w); plain mean when weight is None. x, weight: [B] -> []."""
    if weight is None:
        return jnp.mean(x)
    chex.assert_equal_shape([x, weight])
    return jnp.sum(weight * x) / jnp.maximum(jnp.sum(weight), 1e-8)


def logistic_loss(expert_logits, policy_logits, expert_weight=None, policy_weight=None):
    """Binary cross-entropy with expert = 1, policy = 0, on logits l (D = sigmoid(l)):

        L = E_E[-log sigmoid(l)] + E_pi[-log(1 - sigmoid(l))]
          = E_E[softplus(-l)] + E_pi[softplus(l)].

    expert_logits: [B_E]; policy_logits: [B_pi]; optional weights of the same shapes.
    """
    chex.assert_rank([expert_logits, policy_logits], 1)
    return weighted_mean(jax.nn.softplus(-expert_logits), expert_weight) + weighted_mean(
        jax.nn.softplus(policy_logits), policy_weight
    )


def gradient_penalty(logit_fn: Callable, expert_inputs, policy_inputs, key, coef, centre: float = 0.0,
                     weight=None):
    """Gradient penalty on interpolates, zero-centred (keeps the critic Lipschitz, Zhou et al. 2019)
    or, with centre=1, one-centred (WGAN-GP, Gulrajani et al. 2017):

        GP = coef * E_{x~mix}[ (||grad_x l(x)|| - centre)^2 ],  x = e x_E + (1 - e) x_pi,  e ~ U[0, 1] per row.

    logit_fn maps an input pytree with leading [B] to logits [B]; rows must not interact, so the
    gradient of sum(l) w.r.t. the inputs is the per-row gradient. inputs: pytrees of [B, ...];
    weight: [B] or None, the mean's weights (e.g. the product of the two rows' weights).
    """
    chex.assert_trees_all_equal_shapes(expert_inputs, policy_inputs)
    n = jax.tree_util.tree_leaves(expert_inputs)[0].shape[0]
    eps = jax.random.uniform(key, (n,))

    def mix(xe, xp):
        e = eps.reshape((n,) + (1,) * (xe.ndim - 1))
        return e * xe + (1 - e) * xp

    return input_gradient_penalty(logit_fn, jax.tree_util.tree_map(mix, expert_inputs, policy_inputs), coef, centre,
                                  weight)


def input_gradient_penalty(fn: Callable, inputs, coef, centre: float = 0.0, weight=None):
    """Gradient penalty at the given inputs: coef * E_x[ (||grad_x fn(x)|| - centre)^2 ] (centre 0:
    coef * E_x[||grad_x fn(x)||^2], whose gradient is defined at a zero gradient too); the mean is
    under `weight` ([B]) where given.

    fn maps an input pytree with leading [B] to [B] outputs, rows independent. Used on the
    interpolates of `gradient_penalty`, and on policy states for the value network (App. D.2).
    """
    n = jax.tree_util.tree_leaves(inputs)[0].shape[0]
    grads = jax.grad(lambda x: jnp.sum(fn(x)))(inputs)
    sq_norm = sum(jnp.sum(g.reshape(n, -1) ** 2, axis=-1) for g in jax.tree_util.tree_leaves(grads))
    chex.assert_rank(sq_norm, 1)
    if isinstance(centre, (int, float)) and centre == 0:
        return coef * weighted_mean(sq_norm, weight)
    return coef * weighted_mean((jnp.sqrt(sq_norm + 1e-12) - centre) ** 2, weight)


def shaping_penalty(h, h_next_target, gamma, coef, weight=None):
    """CAIRL's shaping regulariser (App. D.1 "REG"): coef * E[(gamma h_bar(s') - h(s))^2].

    h: [B] potentials h_psi(s) (differentiated); h_next_target: [B] h_bar(s') (already 0 at true
    terminals and stop-gradient elsewhere).
    """
    chex.assert_equal_shape([h, h_next_target])
    chex.assert_rank(h, 1)
    return coef * weighted_mean((gamma * h_next_target - h) ** 2, weight)


def activation_penalty(expert_preactivation, policy_preactivation, coef, expert_weight=None, policy_weight=None):
    """coef * (E_E[x^2] + E_pi[x^2]) / 2 on a unit's pre-activations x: [B_E], [B_pi] -> [] (each
    mean under its rows' weights where given).

    Keeps a softplus reward unit off its floor: the logistic loss drives x -> -inf on rows whose
    target lies below the floor, where softplus'(x) = sigmoid(x) vanishes and the unit stops
    learning on every row.
    """
    chex.assert_rank([expert_preactivation, policy_preactivation], 1)
    return coef * 0.5 * (weighted_mean(expert_preactivation ** 2, expert_weight)
                         + weighted_mean(policy_preactivation ** 2, policy_weight))


def target_potential(h_next, terminated):
    """h_bar(s') = 0 at a true terminal state, stop_grad(h(s')) otherwise (time limits included).

    h_next, terminated: [B] -> [B].
    """
    chex.assert_equal_shape([h_next, terminated])
    return jnp.where(terminated > 0, 0.0, jax.lax.stop_gradient(h_next))


def gae(rewards, values, next_values, terminated, truncated, gamma, lam):
    """Generalised advantage estimation that keeps terminations and truncations apart.

        delta_t = r_t + gamma (1 - term_t) V(s'_t) - V(s_t)
        A_t     = delta_t + gamma lam (1 - done_t) A_{t+1},   done_t = term_t or trunc_t

    A true termination has value 0 (this removes the survival bias, Sec. 4.3); a truncation
    bootstraps from V of the state it was cut at (`next_values` is taken before any reset).
    All inputs [T, B]; returns (advantages [T, B], value targets [T, B]).
    """
    chex.assert_rank(rewards, 2)
    chex.assert_equal_shape([rewards, values, next_values, terminated, truncated])
    not_term = 1.0 - terminated
    not_done = 1.0 - jnp.maximum(terminated, truncated)
    deltas = rewards + gamma * not_term * next_values - values

    def backward(carry, x):
        delta, nd = x
        adv = delta + gamma * lam * nd * carry
        return adv, adv

    _, advantages = jax.lax.scan(backward, jnp.zeros_like(values[0]), (deltas, not_done), reverse=True)
    return advantages, advantages + values


MAX_LOG_RATIO = 20.0  # e^20 = 4.9e8: far outside any clip range, far from float32's overflow at e^88


def ppo_clip_objective(log_prob, old_log_prob, advantages, clip_eps):
    """Clipped surrogate (Eq. 15), to be maximised; all [B] -> []:

        E[min(rho A, clip(rho, 1 - eps, 1 + eps) A)],  rho = pi / pi_old.

    log rho is bounded to [-MAX_LOG_RATIO, MAX_LOG_RATIO] before the exp: a near-deterministic policy
    (std e^-5) can move a row's log-density by more than 88 in one step, where exp overflows to inf
    and min(rho A, ...) with A < 0 gives an inf gradient that the global-norm clip turns into NaN
    parameters. Beyond the bound a row adds no gradient (it is far outside the clip range anyway).
    """
    chex.assert_equal_shape([log_prob, old_log_prob, advantages])
    ratio = jnp.exp(jnp.clip(log_prob - old_log_prob, -MAX_LOG_RATIO, MAX_LOG_RATIO))
    return jnp.mean(jnp.minimum(ratio * advantages, jnp.clip(ratio, 1 - clip_eps, 1 + clip_eps) * advantages))


def kl_advantages(advantages, alpha, normalize: bool):
    """A_alpha = A - alpha (Eq. 19), optionally standardised: (A - mean A - alpha) / std A.

    The constant -alpha is the direct gradient of the -alpha log pi term; centring happens
    before it is subtracted so that standardisation does not erase it. [N] -> [N].
    """
    if not normalize:
        return advantages - alpha
    return (advantages - jnp.mean(advantages) - alpha) / (jnp.std(advantages) + 1e-8)
