"""Gymnasium's MuJoCo v4 tasks (MuJoCo C, float64) beside ours: the field's standard benchmark.

A policy trained here acts in Gymnasium through our observation mapping: `observation` builds
our observation from the Gymnasium env's own `qpos`/`qvel` (the same numbers as Gymnasium's
observation for hopper, walker2d, halfcheetah and ant; humanoid's 45 are the first 45 of its
376), and `gym_action` maps our action in [-1, 1] onto Gymnasium's action space, the actuators'
ctrlrange (the identity but for humanoid, whose range is +-0.4). Rewards, terminations and the
1000-step limit are Gymnasium's own.

Needs the `gym` extra (`pip install 'gymnasium[mujoco]'`, which `make install` includes).
"""
from __future__ import annotations

import types
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

import envs_mjx

# our task -> Gymnasium's env id
GYM_IDS = types.MappingProxyType(
    {"hopper": "Hopper-v4", "walker2d": "Walker2d-v4", "halfcheetah": "HalfCheetah-v4", "ant": "Ant-v4",
     "humanoid": "Humanoid-v4"}
)
INSTALL_HINT = "pip install 'gymnasium[mujoco]>=1.0,<2' (or `make install`, which includes it)"


def make(task: str, **kwargs):
    """Gymnasium's `<Task>-v4` env for our task name; ValueError for a task it lacks or without gymnasium."""
    if task not in GYM_IDS:
        raise ValueError(f"Gymnasium has no v4 counterpart of {task!r}; valid tasks: {', '.join(GYM_IDS)}")
    try:
        import gymnasium
    except ModuleNotFoundError:
        raise ValueError(f"gymnasium is not installed: {INSTALL_HINT}") from None
    import warnings

    with warnings.catch_warnings():  # v4 is deprecated in favour of v5, but it is the benchmark the field reports
        warnings.simplefilter("ignore")
        return gymnasium.make(GYM_IDS[task], **kwargs)


def observation(ours, gym_env) -> np.ndarray:
    """Our observation [obs_size] (float32) of the Gymnasium env's current state.

    ours: our task's `Locomotion` (e.g. `envs_mjx.make(task, physics="standard").unwrapped`; the
    standard preset reads the height as Gymnasium does, from the rootz joint's value).
    """
    data = gym_env.unwrapped.data
    return np.asarray(ours.observe(jnp.asarray(data.qpos, jnp.float32), jnp.asarray(data.qvel, jnp.float32)))


def gym_action(ours, action: np.ndarray) -> np.ndarray:
    """Our action [action_size] in [-1, 1] -> Gymnasium's action (the ctrl our env would apply), float64."""
    return np.asarray(ours.to_ctrl(np.clip(np.asarray(action, np.float32), -1.0, 1.0)), np.float64)


def run_episodes(task: str, ours, act: Callable[[np.ndarray, int, int], np.ndarray], episodes: int,
                 seed: int = 0, on_episode: Callable[[int, int], None] | None = None) -> dict:
    """`episodes` episodes of Gymnasium's `<Task>-v4`, acting with act(our_obs, episode, step) -> our action.

    Episode i is reset with seed `seed + i`. Returns [E] numpy arrays: "return" (Gymnasium's
    reward summed), "length", "fell" (1.0 where Gymnasium terminated the episode before its time
    limit), "x_position" (the torso's, or humanoid's center of mass, x at the end).
    """
    env = make(task)
    out = {k: np.zeros(episodes) for k in ("return", "length", "fell", "x_position")}
    try:
        for i in range(episodes):
            env.reset(seed=seed + i)
            total, steps, terminated, truncated, info = 0.0, 0, False, False, {}
            while not (terminated or truncated):
                action = act(observation(ours, env), i, steps)
                _, reward, terminated, truncated, info = env.step(gym_action(ours, action))
                total += float(reward)
                steps += 1
            out["return"][i], out["length"][i], out["fell"][i] = total, steps, float(terminated)
            out["x_position"][i] = float(info.get("x_position", env.unwrapped.data.qpos[0]))
            if on_episode is not None:
                on_episode(i + 1, episodes)
    finally:
        env.close()
    return out


def policy_episodes(task: str, policy, episodes: int, seed: int = 0, actions: str = "mean",
                    on_episode: Callable[[int, int], None] | None = None) -> dict:
    """`run_episodes` of a policy trained in our env (`cairl_jax.load_policy`'s LoadedPolicy, or anything
    with its act(obs [B, o], key or None) -> [B, d]) in Gymnasium's `<Task>-v4`: its mean action
    (`actions="mean"`) or actions sampled with step t of episode i's key fold_in(fold_in(PRNGKey(seed), i), t).
    Our observation is that of the standard preset, Gymnasium v4's model."""
    ours = envs_mjx.make(task, physics="standard").unwrapped
    base = jax.random.PRNGKey(seed)

    @jax.jit
    def act(obs, episode, t):
        key = jax.random.fold_in(jax.random.fold_in(base, episode), t)
        return policy.act(obs[None], None if actions == "mean" else key)[0]

    return run_episodes(task, ours, lambda obs, i, t: np.asarray(act(obs, i, t)), episodes, seed, on_episode)

