"""Acting: unrolls of vectorised envs with auto-reset, and evaluation episodes.

Envs are single-instance brax-style (`reset(key)`, `step(state, action)`); here they are
`vmap`ped over B parallel copies and `lax.scan`ned over T steps.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import custom_batching

from cairl_jax import normalization
from cairl_jax.networks import Policy, act
from cairl_jax.types import Transition


class EnvCarry(NamedTuple):
    """What persists between unrolls: env states and running episode statistics, all [B]."""

    state: object
    episode_return: jax.Array
    episode_length: jax.Array


class EpisodeEnds(NamedTuple):
    """Per step [T, B]: whether an episode ended there, with its return and length."""

    done: jax.Array
    episode_return: jax.Array
    episode_length: jax.Array


def over_envs(fn):
    """`jax.vmap(fn)` over a leading env axis [B], for the env's reset and step.

    Under further vmaps (seeds, hyperparameter lanes) the outer axes are folded into the env
    axis, [S, B] -> [S*B], instead of batching the env's computation a second time: the physics
    of S x B independent envs is one batch of S*B envs either way, and the nested batching of
    MJX's step ran 1.8x slower on CPU (hopper, 256 envs, one outer lane; identical results).
    """
    batched = jax.vmap(fn)

    @custom_batching.custom_vmap
    def apply(*args):
        return batched(*args)

    @apply.def_vmap
    def fold_outer_axis(axis_size, in_batched, *args):
        leaves, treedef = jax.tree_util.tree_flatten(args)
        leaves = [x if b else jnp.broadcast_to(x, (axis_size,) + x.shape)
                  for x, b in zip(leaves, jax.tree_util.tree_leaves(in_batched))]
        folded = [x.reshape((x.shape[0] * x.shape[1],) + x.shape[2:]) for x in leaves]  # explicit: sizes may be 0
        out = apply(*jax.tree_util.tree_unflatten(treedef, folded))
        out = jax.tree_util.tree_map(lambda x: x.reshape((axis_size, x.shape[0] // axis_size) + x.shape[1:]), out)
        return out, jax.tree_util.tree_map(lambda _: True, out)

    return apply


def reset_envs(env, keys, task_param=None):
    """env.reset over keys [B]; with `task_param` (a scalar, traced or batched by outer vmaps) the env
    is `env.with_task_param(task_param)`, its varied model arrays passed per env so that outer lanes
    fold into the env axis like the states do (see `over_envs`)."""
    if task_param is None:
        return over_envs(env.reset)(keys)
    return over_envs(lambda p, k: env.with_task_param(p).reset(k))(jnp.broadcast_to(task_param, keys.shape[:1]), keys)


def step_envs(env, states, actions, task_param=None):
    """env.step over states and actions [B]; `task_param` as in `reset_envs`."""
    if task_param is None:
        return over_envs(env.step)(states, actions)
    return over_envs(lambda p, s, a: env.with_task_param(p).step(s, a))(
        jnp.broadcast_to(task_param, actions.shape[:1]), states, actions)


def init_envs(env, key, num_envs: int, task_param=None) -> EnvCarry:
    state = reset_envs(env, jax.random.split(key, num_envs), task_param)
    zeros = jnp.zeros((num_envs,))
    return EnvCarry(state, zeros, zeros)


def _where(mask, a, b):
    return jax.tree_util.tree_map(lambda x, y: jnp.where(mask.reshape(mask.shape + (1,) * (x.ndim - 1)), x, y), a, b)


def unroll(env, policy: Policy, policy_params, obs_stats, carry: EnvCarry, key, length: int, task_param=None):
    """T = `length` steps of B envs. Returns (carry, Transition [T, B], EpisodeEnds [T, B]).

    `next_obs` is the successor before the auto-reset; `log_prob` is log pi_old(a|s). task_param:
    the env's task parameter as data (`reset_envs`), None: the env as built.
    """

    def step(c: EnvCarry, k):
        k_act, k_reset = jax.random.split(k)
        s = c.state
        action, log_prob = policy.sample(policy_params, normalization.normalize(obs_stats, s.obs), k_act)
        ns = step_envs(env, s, action, task_param)
        truncated = ns.info["truncation"]
        terminated = ns.done * (1.0 - truncated)
        tr = Transition(s.obs, action, ns.reward, ns.obs, terminated, truncated, log_prob, {})
        ep_ret, ep_len = c.episode_return + ns.reward, c.episode_length + 1
        ends = EpisodeEnds(ns.done, ep_ret, ep_len)
        fresh = reset_envs(env, jax.random.split(k_reset, ns.done.shape[0]), task_param)
        done = ns.done > 0
        new_carry = EnvCarry(_where(done, fresh, ns), jnp.where(done, 0.0, ep_ret), jnp.where(done, 0.0, ep_len))
        return new_carry, (tr, ends)

    carry, (traj, ends) = jax.lax.scan(step, carry, jax.random.split(key, length))
    return carry, traj, ends


def episode_metrics(traj: Transition, ends: EpisodeEnds) -> dict:
    """An unroll's training metrics (traj, ends: [T, B]): the mean env reward per step, and over the
    episodes that ended in it their count, mean length and return (NaN, not 0, when none ended:
    plots and summaries skip NaNs) and the share that ended in a true termination."""
    n_done = jnp.sum(ends.done)
    per_episode = jnp.where(n_done > 0, 1.0 / jnp.maximum(n_done, 1.0), jnp.nan)
    return {
        "env_reward": jnp.mean(traj.reward),
        "episodes": n_done,
        "episode_length": jnp.sum(ends.done * ends.episode_length) * per_episode,
        "episode_return": jnp.sum(ends.done * ends.episode_return) * per_episode,
        "terminated_frac": jnp.sum(traj.terminated) / jnp.maximum(n_done, 1.0),
    }


def evaluate(env, policy: Policy, policy_params, obs_stats, key, num_episodes: int, episode_length: int,
             actions: str = "sample", task_param=None):
    """Runs `num_episodes` full episodes (no resets), the policy's actions sampled (`actions="sample"`,
    the default), its deterministic mean action ("mean"), or per episode as a [E] bool array says
    (True: mean; see `networks.act`).

    Returns a dict of [E] arrays: "length", "return", "terminated" (1.0 where the episode ended on a
    true terminal state, e.g. a fall, not the time limit), and the env's metrics at the end of each
    episode (e.g. "goal_index" for multi-goal tasks), plus "positions" [L+1, E, obs] for plots.
    task_param: the env's task parameter as data (`reset_envs`), None: the env as built.
    """
    k_reset, k_run = jax.random.split(key)
    state = reset_envs(env, jax.random.split(k_reset, num_episodes), task_param)

    def step(c, k):
        s, alive, ret, length, terminated, metrics = c
        action = act(policy, policy_params, normalization.normalize(obs_stats, s.obs), k, actions)
        ns = step_envs(env, s, action, task_param)
        ns = _where(alive > 0, ns, s)
        ret = ret + alive * ns.reward
        length = length + alive
        terminated = terminated + alive * ns.done * (1.0 - ns.info["truncation"])
        metrics = jax.tree_util.tree_map(lambda m, new: jnp.where(alive > 0, new, m), metrics, ns.metrics)
        alive = alive * (1.0 - ns.done)
        return (ns, alive, ret, length, terminated, metrics), ns.obs

    ones = jnp.ones((num_episodes,))
    init = (state, ones, 0 * ones, 0 * ones, 0 * ones, state.metrics)
    (_, _, ret, length, terminated, metrics), obs = jax.lax.scan(step, init, jax.random.split(k_run, episode_length))
    positions = jnp.concatenate([state.obs[None], obs], axis=0)
    return {"return": ret, "length": length, "terminated": terminated, **metrics, "positions": positions}
