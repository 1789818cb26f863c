"""Networks (App. D.2): 2x256 ReLU MLPs; the policy has separate mean and std networks (or, with
std="param", one learned log-std vector for every state, as OpenAI baselines' PPO2 policies have).

Every network here takes *normalised* observations; the trainer owns the normaliser.
A `Policy` is a value of pure functions over its parameters, so losses never see flax modules.
"""
from __future__ import annotations

import math
from typing import Callable, NamedTuple, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from cairl_jax import distributions as dist
from cairl_jax.config import POLICY_STDS

HIDDEN = (256, 256)


class MLP(nn.Module):
    """ReLU MLP; `out_scale` shrinks the last layer's initial weights (e.g. for policy means)."""

    hidden: Sequence[int]
    out_size: int
    out_scale: float = 1.0

    @nn.compact
    def __call__(self, x):
        for width in self.hidden:
            x = nn.relu(nn.Dense(width)(x))
        init = nn.initializers.variance_scaling(self.out_scale, "fan_in", "truncated_normal")
        return nn.Dense(self.out_size, kernel_init=init)(x)


def scalar_mlp(hidden: Sequence[int] = HIDDEN) -> MLP:
    return MLP(tuple(hidden), 1)


class Policy(NamedTuple):
    """init(key, obs_size) -> params; sample(params, obs [B,o], key) -> (action [B,d], log_prob [B]);
    log_prob(params, obs [B,o], action [B,d]) -> [B]; mode(params, obs [B,o]) -> action [B,d], the
    deterministic ("mean") action, tanh of the (heaviest component's) pre-tanh mean."""

    init: Callable
    sample: Callable
    log_prob: Callable
    mode: Callable


def act(policy: Policy, params, obs, key, actions="sample"):
    """obs [B,o] -> action [B,d]: sampled (`actions="sample"`), the policy's `mode` ("mean"), or,
    for `actions` a [B] bool array, the mode where True and a sample where False (both kinds of
    episodes in one compiled program)."""
    if isinstance(actions, str):
        if actions == "mean":
            return policy.mode(params, obs)
        if actions != "sample":
            raise ValueError(f"actions must be 'mean' or 'sample', got {actions!r}")
        return policy.sample(params, obs, key)[0]
    return jnp.where(jnp.asarray(actions)[:, None], policy.mode(params, obs), policy.sample(params, obs, key)[0])


_LOG_STD_SHIFT = math.log(-dist.LOG_STD_MIN / dist.LOG_STD_MAX)  # raw output 0 <=> log std 0 (std 1)


def _log_std(raw):
    # Smoothly bounded so that a runaway std network can neither collapse nor explode the density;
    # a fresh network (raw ~ 0) starts at std 1, wide enough to cover the expert's actions.
    span = dist.LOG_STD_MAX - dist.LOG_STD_MIN
    return dist.LOG_STD_MIN + span * jax.nn.sigmoid(raw + _LOG_STD_SHIFT)


def _mean(raw):
    return dist.MEAN_MAX * jnp.tanh(raw / dist.MEAN_MAX)


class StdHead(NamedTuple):
    """The raw (pre-`_log_std`) output of a policy's std: init(key, x [1, o]) -> params;
    apply(params, obs [..., o]) -> [..., size]."""

    init: Callable
    apply: Callable


def std_head(kind: str, size: int, hidden: Sequence[int] = HIDDEN) -> StdHead:
    """"state": an MLP of the state; "param": one learned vector, the same for every state (it cannot
    collapse in the states the policy visits most while staying wide elsewhere). Both start at std 1."""
    if kind == "state":
        net = MLP(tuple(hidden), size, out_scale=0.01)
        return StdHead(net.init, net.apply)
    if kind == "param":
        return StdHead(lambda key, x: {"raw": jnp.zeros((size,))},
                       lambda params, obs: jnp.broadcast_to(params["raw"], obs.shape[:-1] + (size,)))
    raise ValueError(f"policy std must be one of {', '.join(POLICY_STDS)}; got {kind!r}")


def tanh_gaussian_policy(action_size: int, hidden: Sequence[int] = HIDDEN, std: str = "state") -> Policy:
    mean_net = MLP(tuple(hidden), action_size, out_scale=0.01)
    std_net = std_head(std, action_size, hidden)

    def init(key, obs_size):
        k1, k2 = jax.random.split(key)
        x = jnp.zeros((1, obs_size))
        return {"mean": mean_net.init(k1, x), "std": std_net.init(k2, x)}

    def params_of(params, obs):
        return _mean(mean_net.apply(params["mean"], obs)), _log_std(std_net.apply(params["std"], obs))

    def sample(params, obs, key):
        return dist.tanh_gaussian_sample(key, *params_of(params, obs))

    def log_prob(params, obs, action):
        return dist.tanh_gaussian_log_prob(*params_of(params, obs), action)

    def mode(params, obs):
        return dist.tanh_gaussian_mode(*params_of(params, obs))

    return Policy(init, sample, log_prob, mode)


def tanh_gmm_policy(action_size: int, num_modes: int = 4, hidden: Sequence[int] = HIDDEN, std: str = "state") -> Policy:
    """Squashed Gaussian mixture; the mean network also emits the K mixture logits."""
    k, d = num_modes, action_size
    mean_net = MLP(tuple(hidden), k * d + k, out_scale=1.0)
    std_net = std_head(std, k * d, hidden)

    def init(key, obs_size):
        k1, k2 = jax.random.split(key)
        x = jnp.zeros((1, obs_size))
        return {"mean": mean_net.init(k1, x), "std": std_net.init(k2, x)}

    def params_of(params, obs):
        out = mean_net.apply(params["mean"], obs)
        means = _mean(out[..., : k * d]).reshape(out.shape[:-1] + (k, d))
        logits = out[..., k * d :]
        log_stds = _log_std(std_net.apply(params["std"], obs)).reshape(means.shape)
        return logits, means, log_stds

    def sample(params, obs, key):
        return dist.tanh_gmm_sample(key, *params_of(params, obs))

    def log_prob(params, obs, action):
        return dist.tanh_gmm_log_prob(*params_of(params, obs), action)

    def mode(params, obs):
        return dist.tanh_gmm_mode(*params_of(params, obs))

    return Policy(init, sample, log_prob, mode)
