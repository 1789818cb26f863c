"""Tanh-squashed distributions on the action box (-1, 1)^d, as pure functions.

For a = tanh(x), the density picks up the Jacobian of the squashing:
    log p(a) = log q(x) - sum_i log(1 - tanh(x_i)^2),
with the stable identity log(1 - tanh(x)^2) = 2 (log 2 - x - softplus(-2x)).
`log_prob` takes the squashed action (an expert's action is only known squashed) and inverts it
with an atanh on an action clipped `EPS` inside the box, so it is finite at the bounds.
"""
from __future__ import annotations

import math

import jax
import jax.numpy as jnp

EPS = 1e-5
# Pre-tanh samples are kept where tanh is still invertible in float32 (|x| <= atanh(1 - EPS)),
# so the density evaluated from the squashed action is the one the sample was drawn with.
X_MAX = 6.1
LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
MEAN_MAX = 5.0  # networks bound pre-tanh means softly to +-MEAN_MAX (a saturated mean has no gradient)


def log_uniform_density(action_size: int) -> float:
    """log u for the uniform density on [-1, 1]^d: -d log 2."""
    return -action_size * math.log(2.0)


def _tanh_log_det(x):
    """sum_i log(1 - tanh(x_i)^2), [..., d] -> [...]."""
    return jnp.sum(2.0 * (math.log(2.0) - x - jax.nn.softplus(-2.0 * x)), axis=-1)


def _normal_log_prob(x, mean, log_std):
    """Diagonal normal log-density summed over the last axis."""
    z = (x - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z * z - log_std - 0.5 * math.log(2 * math.pi), axis=-1)


def atanh_clipped(action):
    a = jnp.clip(action, -1.0 + EPS, 1.0 - EPS)
    return jnp.arctanh(a)


def tanh_gaussian_sample(key, mean, log_std):
    """Sample a = tanh(mean + std * eps). mean, log_std: [..., d] -> (action [..., d], log_prob [...])."""
    x = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape, mean.dtype)
    action = jnp.tanh(jnp.clip(x, -X_MAX, X_MAX))
    return action, tanh_gaussian_log_prob(mean, log_std, action)


def tanh_gaussian_mode(mean, log_std):
    """The deterministic ("mean") action tanh(mean), [..., d]; the expert acting as one, no sampling noise."""
    del log_std
    return jnp.tanh(jnp.clip(mean, -X_MAX, X_MAX))


def tanh_gaussian_log_prob(mean, log_std, action):
    """log density of a squashed diagonal Gaussian at `action` [..., d] -> [...]."""
    x = atanh_clipped(action)
    return _normal_log_prob(x, mean, log_std) - _tanh_log_det(x)


def tanh_gmm_sample(key, logits, means, log_stds):
    """Sample from a squashed Gaussian mixture.

    logits: [..., K]; means, log_stds: [..., K, d] -> (action [..., d], log_prob [...]).
    """
    k_key, n_key = jax.random.split(key)
    k = jax.random.categorical(k_key, logits, axis=-1)
    mean = jnp.take_along_axis(means, k[..., None, None], axis=-2)[..., 0, :]
    log_std = jnp.take_along_axis(log_stds, k[..., None, None], axis=-2)[..., 0, :]
    x = mean + jnp.exp(log_std) * jax.random.normal(n_key, mean.shape, mean.dtype)
    action = jnp.tanh(jnp.clip(x, -X_MAX, X_MAX))
    return action, tanh_gmm_log_prob(logits, means, log_stds, action)


def tanh_gmm_mode(logits, means, log_stds):
    """The deterministic action of a squashed mixture: tanh of the mean of its heaviest component.

    logits: [..., K]; means, log_stds: [..., K, d] -> [..., d]. (The mixture's true mode has no closed
    form; the heaviest component's mean is the usual stand-in and is exact for a single mode.)
    """
    del log_stds
    k = jnp.argmax(logits, axis=-1)
    mean = jnp.take_along_axis(means, k[..., None, None], axis=-2)[..., 0, :]
    return jnp.tanh(jnp.clip(mean, -X_MAX, X_MAX))


def tanh_gmm_log_prob(logits, means, log_stds, action):
    """log p(a) = logsumexp_k [log w_k + log N(x; mu_k, sigma_k)] - log|det J|, x = atanh(a)."""
    x = atanh_clipped(action)
    comp = _normal_log_prob(x[..., None, :], means, log_stds)  # [..., K]
    log_w = jax.nn.log_softmax(logits, axis=-1)
    return jax.nn.logsumexp(log_w + comp, axis=-1) - _tanh_log_det(x)
