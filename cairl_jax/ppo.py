"""KL-regularised PPO (App. D.1, Eq. 15-19) and behavioural cloning, as minibatch updates.

The policy and value networks share one Adam optimiser over {"policy": ..., "value": ...} (Table 3's
beta1=0, beta2=0.99 unless told otherwise); the value network regresses GAE targets.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import optax

from cairl_jax import losses
from cairl_jax.networks import Policy


class PPOBatch(NamedTuple):
    """Flat [N] training rows (obs normalised)."""

    obs: jax.Array
    action: jax.Array
    old_log_prob: jax.Array
    advantages: jax.Array  # A_alpha (see `train`: shifted by -alpha and, per Config.advantage_norm, standardised)
    targets: jax.Array  # value targets
    old_values: jax.Array  # V_old(s), the value network's output at rollout time (for value clipping)


def optimizer(lr, max_grad_norm: float, betas: tuple = (0.0, 0.99)) -> optax.GradientTransformation:
    b1, b2 = betas
    return optax.chain(optax.clip_by_global_norm(max_grad_norm), optax.adam(lr, b1=b1, b2=b2))


def value_loss(value, targets, old_values, clip_eps=None):
    """E[(V - t)^2], or PPO2's clipped form when `clip_eps` is given (all [B] -> []):

        E[max((V - t)^2, (V_old + clip(V - V_old, -eps, eps) - t)^2)].
    """
    squared = (value - targets) ** 2
    if clip_eps is None:
        return jnp.mean(squared)
    clipped = old_values + jnp.clip(value - old_values, -clip_eps, clip_eps)
    return jnp.mean(jnp.maximum(squared, (clipped - targets) ** 2))


def ppo_loss(params, policy: Policy, value_apply, batch: PPOBatch, clip_eps, value_coef, value_gp_coef=0.0,
             value_clip_eps=None):
    """-clip surrogate + value_coef * value_loss + value_gp_coef * E[||grad_s V(s)||^2] -> (loss, metrics).

    `value_loss` is clipped around the rollout's values when `value_clip_eps` is given. The last term
    is App. D.2's gradient penalty on the value network, at the batch's states.
    """
    log_prob = policy.log_prob(params["policy"], batch.obs, batch.action)
    surrogate = losses.ppo_clip_objective(log_prob, batch.old_log_prob, batch.advantages, clip_eps)
    value_fn = lambda obs: value_apply(params["value"], obs)[..., 0]
    v_loss = value_loss(value_fn(batch.obs), batch.targets, batch.old_values, value_clip_eps)
    value_gp = losses.input_gradient_penalty(value_fn, batch.obs, value_gp_coef)
    approx_kl = jnp.mean(batch.old_log_prob - log_prob)
    clip_frac = jnp.mean(jnp.abs(jnp.exp(log_prob - batch.old_log_prob) - 1.0) > clip_eps)
    metrics = {"surrogate": surrogate, "value_loss": v_loss, "value_gp": value_gp, "approx_kl": approx_kl,
               "clip_frac": clip_frac}
    return -surrogate + value_coef * v_loss + value_gp, metrics


def bc_loss(params, policy: Policy, obs, action):
    """Behavioural cloning: -E_E[log pi(a|s)] (Table 1)."""
    nll = -jnp.mean(policy.log_prob(params["policy"], obs, action))
    return nll, {"bc_nll": nll}


# GPU matmuls want row counts in multiples of 128: XLA pads a [mb, 256] operand up to one, and at
# 32768 hopper envs those pads were 35% of the PPO update's kernel time (measured on an H100).
GEMM_ROWS = 128


def minibatch_size(n: int, num_minibatches: int) -> int:
    """Rows per minibatch for `n` rows in `num_minibatches`: n // num_minibatches, rounded down to a
    multiple of GEMM_ROWS once that drops at most 1/32 of them (>= 32 * GEMM_ROWS rows), else as is."""
    mb = n // num_minibatches
    return mb - mb % GEMM_ROWS if mb >= 32 * GEMM_ROWS else mb


def minibatch_epochs(loss_fn, opt: optax.GradientTransformation, params, opt_state, rows, key,
                     num_epochs: int, num_minibatches: int, stop=None):
    """`num_epochs` passes over a random permutation of `rows` (pytree of [N]) in `num_minibatches`
    equal minibatches of `minibatch_size` rows (the remainder of N is dropped that epoch).
    stop(metrics) -> bool [], or None: once true for a minibatch (its metrics at the parameters
    before its step, e.g. PPO's approximate KL past a bound), that step and all later ones of the
    update are skipped (computed and dropped: the scan's length is static).
    Returns (params, opt_state, metrics): the loss's metrics averaged over the steps (with `stop`, the
    applied ones and the one that stopped), and `grad_steps`, the number of optimiser steps applied
    (num_epochs * num_minibatches without `stop`)."""
    n = jax.tree_util.tree_leaves(rows)[0].shape[0]
    mb = minibatch_size(n, num_minibatches)

    def sgd_step(carry, mb_rows):
        p, s, stopped = carry
        grads, metrics = jax.grad(loss_fn, has_aux=True)(p, mb_rows)
        updates, new_s = opt.update(grads, s, p)
        new_p = optax.apply_updates(p, updates)
        if stop is not None:
            stopped = jnp.logical_or(stopped, stop(metrics))
            new_p, new_s = jax.tree_util.tree_map(lambda new, old: jnp.where(stopped, old, new), (new_p, new_s), (p, s))
        return (new_p, new_s, stopped), (metrics, 1.0 - stopped.astype(jnp.float32))

    def epoch(carry, k):
        perm = jax.random.permutation(k, n)[: mb * num_minibatches]
        shuffled = jax.tree_util.tree_map(lambda x: x[perm].reshape((num_minibatches, mb) + x.shape[1:]), rows)
        return jax.lax.scan(sgd_step, carry, shuffled)

    (params, opt_state, _), (metrics, applied) = jax.lax.scan(
        epoch, (params, opt_state, jnp.zeros((), bool)), jax.random.split(key, num_epochs))
    if stop is None:
        mean = jnp.mean
    else:  # over the steps applied and the one that stopped the update, not the skipped ones after it
        flat = applied.reshape(-1)
        seen = jnp.maximum(flat, jnp.concatenate([jnp.ones(1), flat[:-1]])).reshape(applied.shape)
        mean = lambda m: jnp.sum(m * seen) / jnp.sum(seen)
    return params, opt_state, {**jax.tree_util.tree_map(mean, metrics), "grad_steps": jnp.sum(applied)}
