"""Trained policies as small, versioned .npz files (the shipped experts in `experts/`, and the
`policy.npz` of every run).

A file holds the policy parameters (keys "param/<path>", see `cairl_jax.npz_io`), the observation
normaliser (`obs_mean`, `obs_var`, `obs_count`), `format_version` and a JSON `metadata` string (env
name and params, policy kind, hidden sizes, obs/action sizes, evaluated return, and how it was made).

    policy = cairl_jax.load_policy("runs/cairl-hopper-s0/policy.npz")
    action = jax.jit(policy.act)(obs)                  # [B, o] raw observations -> [B, d] mean actions
    action = policy.act(obs, jax.random.PRNGKey(0))    # sampled actions

`read_policy` gives the raw parts (params, normaliser, metadata) instead.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax

from cairl_jax import normalization, npz_io
from cairl_jax.config import Config
from cairl_jax.train import make_policy

FORMAT_VERSION = 1
REQUIRED_METADATA = ("env", "env_params", "policy", "hidden", "observation_size", "action_size")


def save_policy(path, params, obs_stats: normalization.RunningStats, metadata: dict) -> None:
    """Writes `params` (a nested dict, e.g. `Policy.init`'s) and `obs_stats` to `path`, atomically."""
    npz_io.check_metadata(metadata, REQUIRED_METADATA, "save_policy")
    npz_io.write(path, FORMAT_VERSION, metadata, npz_io.obs_stats_fields(obs_stats), params)


def read_policy(path, template_params=None):
    """-> (params nested dict of numpy arrays, RunningStats, metadata dict).

    template_params (optional): params of the expected policy (e.g. `policy.init(key, obs_size)`);
    every leaf's path and shape must match. Raises ValueError naming the file and field.
    """
    fields, flat, metadata = npz_io.read(path, "policy", FORMAT_VERSION, npz_io.OBS_STATS_FIELDS, REQUIRED_METADATA)
    stats = npz_io.obs_stats_from_fields(path, fields, int(metadata["observation_size"]))
    return npz_io.check_params(path, flat, template_params, "policy"), stats, metadata


class LoadedPolicy(NamedTuple):
    """A policy file as pure functions of *raw* observations (the normaliser is applied inside).

    act(obs [B, o], key=None) -> action [B, d]: the deterministic mean action, or sampled with `key`.
    log_prob(obs [B, o], action [B, d]) -> [B].
    Both are batched and jittable; `policy`, `params` and `obs_stats` are the parts they close over.
    """
    act: Callable
    log_prob: Callable
    policy: object  # cairl_jax.networks.Policy
    params: dict
    obs_stats: normalization.RunningStats
    metadata: dict


def load_policy(path) -> LoadedPolicy:
    """The policy file at `path` (validated against the network its metadata names) as functions."""
    _, _, metadata = read_policy(path)
    policy = make_policy(Config(policy=metadata["policy"], hidden=tuple(metadata["hidden"]),
                                num_modes=int(metadata.get("num_modes", Config.num_modes)),
                                policy_std=metadata.get("policy_std", Config.policy_std)),
                         int(metadata["action_size"]))
    template = jax.eval_shape(lambda: policy.init(jax.random.PRNGKey(0), int(metadata["observation_size"])))
    params, stats, metadata = read_policy(path, template)
    params = jax.tree_util.tree_map(jax.numpy.asarray, params)
    stats = jax.tree_util.tree_map(jax.numpy.asarray, stats)

    def act(obs, key=None):
        x = normalization.normalize(stats, obs)
        return policy.mode(params, x) if key is None else policy.sample(params, x, key)[0]

    def log_prob(obs, action):
        return policy.log_prob(params, normalization.normalize(stats, obs), action)

    return LoadedPolicy(act, log_prob, policy, params, stats, metadata)
