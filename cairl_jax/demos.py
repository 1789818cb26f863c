"""Expert demonstrations for the multi-goal tasks: collection, statistics, and .npz files.

`collect_multigoal_demos` rolls out the uniformly-multi-goal expert of `envs_mjx.multigoal`
in parallel episodes (vmap over episodes, scan over steps, no auto-reset), then keeps each
episode's steps up to and including the one that ended it, flattened in episode order.
"""
from __future__ import annotations

import functools
import os
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import envs_mjx
from envs_mjx import multigoal as mg
from cairl_jax.types import Transition

FORMAT_VERSION = 1

_TRANSITION_KEYS = ("obs", "action", "reward", "next_obs", "terminated", "truncated", "log_prob")
_DEMO_KEYS = ("episode_id", "episode_length", "episode_goal")


class Demos(NamedTuple):
    """A flat set of expert transitions and per-episode bookkeeping (numpy arrays).

    transitions: Transition with leading axis [N] (log_prob zeros, extras {}).
    episode_id: [N] int32, the episode each transition belongs to (0..E-1, non-decreasing).
    episode_length: [E] int32, steps of each episode; sum(episode_length) == N.
    episode_goal: [E] int32, index of the goal the episode reached, -1 if cut by the time limit.
    env_name: the `envs_mjx.make` name of the task.
    """

    transitions: Transition
    episode_id: np.ndarray
    episode_length: np.ndarray
    episode_goal: np.ndarray
    env_name: str


@functools.partial(jax.jit, static_argnames=("env_name", "num_episodes", "episode_length"))
def _rollout(key: jax.Array, env_name: str, num_episodes: int, episode_length: int) -> dict:
    """Expert rollouts; every output is [E, T, ...] with T = episode_length."""
    env = envs_mjx.make(env_name, episode_length=episode_length)
    num_goals = env.unwrapped.num_goals

    def one_episode(ep_key):
        k_reset, k_goal, k_act = jax.random.split(ep_key, 3)
        goal = mg.expert_goal(k_goal, num_goals)
        state0 = env.reset(k_reset)

        def body(carry, step_key):
            state, alive = carry
            action = mg.expert_action(env, step_key, state.obs, goal)
            nxt = env.step(state, action)
            truncated = nxt.info["truncation"]
            terminated = nxt.done * (1.0 - truncated)
            out = dict(
                obs=state.obs,
                action=action,
                reward=nxt.reward,
                next_obs=nxt.obs,
                terminated=terminated,
                truncated=truncated,
                goal_index=nxt.metrics["goal_index"],
                valid=alive,
            )
            return (nxt, alive * (1.0 - nxt.done)), out

        step_keys = jax.random.split(k_act, episode_length)
        _, outs = jax.lax.scan(body, (state0, jnp.ones((), jnp.float32)), step_keys)
        return outs

    return jax.vmap(one_episode)(jax.random.split(key, num_episodes))


def collect_multigoal_demos(
    env_name: str, key: jax.Array, num_episodes: int, episode_length: int | None = None
) -> Demos:
    """Roll out `num_episodes` expert episodes of task `env_name`, each to its own uniform goal.

    key: PRNG key; the result is a deterministic function of it.
    episode_length: time limit, defaults to `envs_mjx.episode_length(env_name)`.
    Returns Demos with terminated = 1 at each goal-reaching step and truncated = 1 at the last
    step of each time-limited episode.
    """
    if num_episodes < 1:
        raise ValueError(f"num_episodes must be >= 1, got {num_episodes}")
    length = envs_mjx.episode_length(env_name) if episode_length is None else int(episode_length)
    outs = jax.device_get(_rollout(key, env_name, int(num_episodes), length))
    valid = np.asarray(outs["valid"]) > 0  # [E, T], a prefix of each row
    ep_len = valid.sum(axis=1).astype(np.int32)  # [E], >= 1
    last = ep_len - 1
    rows = np.arange(num_episodes)
    ended_at_goal = np.asarray(outs["terminated"])[rows, last] > 0
    ep_goal = np.where(ended_at_goal, np.asarray(outs["goal_index"])[rows, last], -1).astype(np.int32)
    flat = {k: np.asarray(outs[k], np.float32)[valid] for k in _TRANSITION_KEYS if k != "log_prob"}
    transitions = Transition(log_prob=np.zeros(int(ep_len.sum()), np.float32), extras={}, **flat)
    return Demos(
        transitions=transitions,
        episode_id=np.repeat(np.arange(num_episodes, dtype=np.int32), ep_len),
        episode_length=ep_len,
        episode_goal=ep_goal,
        env_name=env_name,
    )


def episode_stats(episode_length, episode_goal, east_index: int = mg.EAST_GOAL_INDEX) -> dict:
    """Summary of episodes: episode_length [E], episode_goal [E] (-1 = no goal) -> dict of floats.

    Keys: episode_length_mean, episode_length_std, right_ratio (fraction of episodes that ended
    at the east goal), success (fraction that reached any goal), num_episodes.
    """
    length = np.asarray(episode_length, np.float64)
    goal = np.asarray(episode_goal)
    if length.shape != goal.shape or length.ndim != 1 or length.size == 0:
        raise ValueError(f"need equal non-empty 1-D arrays, got {length.shape} and {goal.shape}")
    return {
        "episode_length_mean": float(length.mean()),
        "episode_length_std": float(length.std()),
        "right_ratio": float(np.mean(goal == east_index)),
        "success": float(np.mean(goal >= 0)),
        "num_episodes": int(length.size),
    }


def save_demos(path: str | os.PathLike, demos: Demos) -> None:
    """Write `demos` to an .npz file at exactly `path` (format_version 1; extras are not saved)."""
    arrays = {k: np.asarray(getattr(demos.transitions, k)) for k in _TRANSITION_KEYS}
    arrays.update({k: np.asarray(getattr(demos, k)) for k in _DEMO_KEYS})
    with open(path, "wb") as f:
        np.savez(f, format_version=np.int64(FORMAT_VERSION), env_name=np.str_(demos.env_name), **arrays)


def load_demos(path: str | os.PathLike) -> Demos:
    """Read a file written by `save_demos`; raises ValueError naming the file and field on problems."""
    with np.load(path, allow_pickle=False) as data:
        files = set(data.files)
        for k in ("format_version", "env_name") + _TRANSITION_KEYS + _DEMO_KEYS:
            if k not in files:
                raise ValueError(f"{os.fspath(path)}: missing field {k!r}")
        version = int(data["format_version"])
        if version != FORMAT_VERSION:
            raise ValueError(
                f"{os.fspath(path)}: field 'format_version' is {version}, expected {FORMAT_VERSION}"
            )
        fields = {k: data[k] for k in _TRANSITION_KEYS + _DEMO_KEYS}
        env_name = str(data["env_name"])
    n = fields["obs"].shape[0]
    for k in _TRANSITION_KEYS + ("episode_id",):
        if fields[k].shape[:1] != (n,):
            raise ValueError(f"{os.fspath(path)}: field {k!r} has shape {fields[k].shape}, expected leading {n}")
    num_ep = fields["episode_length"].shape
    if fields["episode_goal"].shape != num_ep:
        raise ValueError(f"{os.fspath(path)}: field 'episode_goal' has shape {fields['episode_goal'].shape}, expected {num_ep}")
    if int(fields["episode_length"].sum()) != n:
        raise ValueError(f"{os.fspath(path)}: field 'episode_length' sums to {int(fields['episode_length'].sum())}, expected {n}")
    transitions = Transition(extras={}, **{k: fields[k] for k in _TRANSITION_KEYS})
    return Demos(transitions, fields["episode_id"], fields["episode_length"], fields["episode_goal"], env_name)
