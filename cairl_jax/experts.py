"""The shipped experts (experts/<task>.npz, policy files of `cairl_jax.policy_io`) and the demos drawn
from them: generated on first use and cached on disk (`cache_dir`), keyed by the expert file's content.

    env, policy, params, obs_stats, metadata = load_expert_policy("hopper", actions="mean")
    demos = expert_demos("hopper", jax.random.PRNGKey(0), 100)          # cairl_jax.demos.Demos
"""
from __future__ import annotations

import functools
import hashlib
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import envs_mjx
from cairl_jax import console, evaluation, normalization, rollout, tasks
from cairl_jax.config import Config
from cairl_jax.demos import (DEMO_ACTIONS, Demos, bound_actions, collect_demos, collect_multigoal_demos, demo_summary, describe_demos, load_demos, map_demos,
                             merge_demos, save_demos)
from cairl_jax.networks import act as policy_act
from cairl_jax.policy_io import read_policy
from cairl_jax.train import make_policy


EXPERTS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "experts")


def expert_path(source: str) -> str:
    """The shipped expert policy of a source task: experts/<source>.npz."""
    return os.path.join(EXPERTS_DIR, f"{source}.npz")


def cache_dir() -> str:
    """Where generated demos are cached: $CAIRL_JAX_CACHE, else ~/.cache/cairl_jax."""
    return os.environ.get("CAIRL_JAX_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "cairl_jax")


def warn_physics_mismatch(path: str, metadata: dict, physics: str | None, env_name: str) -> bool:
    """Warns on stderr (and returns True) when a demo file was recorded under another preset than the run's."""
    if not envs_mjx.has_physics(env_name):
        return False
    recorded = (metadata.get("env_params") or {}).get("physics", "fast")  # files before presets: fast
    wanted = physics or "fast"
    if recorded != wanted:
        print(f"warning: {path} was recorded under physics {recorded!r}, and this run uses {wanted!r}: the "
              "expert's states and actions come from other dynamics", file=sys.stderr)
        return True
    return False


@functools.lru_cache(maxsize=None)  # stable static arguments for collect_demos' jit
def _policy_actor(env_name: str, policy_kind: str, hidden: tuple, actions: str = "sample",
                  physics: str | None = None):
    env = envs_mjx.make(env_name, **envs_mjx.physics_params(env_name, physics))
    policy = make_policy(Config(env=env_name, policy=policy_kind, hidden=hidden), env.action_size)

    def act(params, ep_key, step_key, obs):
        policy_params, stats = params
        return policy_act(policy, policy_params, normalization.normalize(stats, obs[None]), step_key, actions)[0]

    return env, policy, act


def load_expert_policy(source: str, path: str | None = None, actions: str = "sample", physics: str | None = None):
    """(env, Policy, params, obs_stats, metadata) of the expert file for task `source`, validated;
    env is `source` under `physics` (default: the preset's default)."""
    path = path or expert_path(source)
    if not os.path.isfile(path):
        raise ValueError(f"{path}: no expert policy for {source!r}; experts/README.md says how the shipped "
                         "ones were trained and how to train one (GPU recommended)")
    _, _, metadata = read_policy(path)
    if metadata["env"] != source:
        raise ValueError(f"{path}: field 'metadata' names env {metadata['env']!r}, expected {source!r}")
    env, policy, act = _policy_actor(source, metadata["policy"], tuple(metadata["hidden"]), actions, physics)
    template = policy.init(jax.random.PRNGKey(0), env.observation_size)
    params, stats, metadata = read_policy(path, template)
    return env, policy, params, stats, metadata


def _demo_cache(prefix: str, expert_file: str, key, num_episodes: int, suffix: str = "") -> tuple:
    """(the expert file's short sha256, the cache path of its demos): keyed by the file's content,
    the count, the PRNG key (a raw uint32 key's bytes) and what `prefix` / `suffix` name."""
    with open(expert_file, "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()[:12]
    key_tag = hashlib.sha256(np.asarray(key).tobytes()).hexdigest()[:8]
    name = f"{prefix}-{digest}-n{num_episodes}-k{key_tag}" + (f"-{suffix}" if suffix else "")
    return digest, os.path.join(cache_dir(), "demos", name + ".npz")


def expert_demos(source: str, key, num_episodes: int, expert_file: str | None = None, demo_actions: str = "mean",
                 keep_falls: bool = False, physics: str | None = None) -> Demos:
    """`num_episodes` episodes of the shipped expert of task `source`, acting with its mean action
    (`demo_actions="mean"`) or sampled ones ("sample"), under `physics`; episodes that ended in a
    fall are dropped (and replaced) unless `keep_falls`.

    Generated on first use and cached under cache_dir()/demos/, keyed by the expert file's
    content hash, the physics, the count, the key, the action mode and the fall filter; later calls
    load the cached, validated file.
    """
    if demo_actions not in DEMO_ACTIONS:
        raise ValueError(f"unknown demo actions {demo_actions!r}; valid: {', '.join(DEMO_ACTIONS)}")
    path = expert_file or expert_path(source)
    env, _, params, stats, metadata = load_expert_policy(source, path, demo_actions, physics)
    # "-f": episode i drawn with fold_in(key, i) (collect_demos since the demo modes); older files differ.
    falls = "falls" if keep_falls else "nofalls"
    digest, cached = _demo_cache(f"{source}-{physics or 'fast'}", path, key, num_episodes, f"{demo_actions}-{falls}-f")
    if os.path.isfile(cached):
        return load_demos(cached, env.observation_size, env.action_size)
    print(f"generating {num_episodes} expert episodes of {source} from {path} ({demo_actions} actions, "
          f"{'falls kept' if keep_falls else 'falls dropped'}; cached in {cached})", file=sys.stderr, flush=True)
    _, _, act = _policy_actor(source, metadata["policy"], tuple(metadata["hidden"]), demo_actions, physics)
    actor_params = jax.tree_util.tree_map(jnp.asarray, (params, stats))
    started = time.perf_counter()

    def progress(done, total):
        spent = time.perf_counter() - started
        # "\r" and the padding: the line replaces a status line of `interruptibly`, where one is shown
        print(f"\r  {done}/{total} episodes, {spent:.0f} s, ETA {spent / max(done, 1) * (total - done):.0f} s "
              "(the first batch includes compilation)".ljust(console.STATUS_WIDTH), file=sys.stderr, flush=True)

    demos = collect_demos(env, act, actor_params, key, num_episodes, source,
                          # the env acted in, as built here (a goal expert's own goal was its training task's)
                          {**envs_mjx.params(source), **envs_mjx.physics_params(source, physics or "fast")},
                          source=f"{os.path.basename(path)} (sha256 {digest})", on_batch=progress,
                          keep_falls=keep_falls, demo_actions=demo_actions)
    os.makedirs(os.path.dirname(cached), exist_ok=True)
    save_demos(cached, demos)
    print("  " + describe_demos(demo_summary(demos)), file=sys.stderr, flush=True)
    return demos


@functools.lru_cache(maxsize=None)  # stable static arguments for collect_demos' jit
def _steered_ant_actor(physics: str, policy_kind: str, hidden: tuple):
    """(multigoal_ant with the full observation, an actor: the ant expert's mean action on its
    observation in the frame facing the east goal, `MultiGoalAnt.ant_observation`)."""
    env = envs_mjx.make("multigoal_ant", observation="full", **envs_mjx.physics_params("multigoal_ant", physics))
    u = env.unwrapped
    policy = make_policy(Config(env="ant", policy=policy_kind, hidden=hidden), env.action_size)
    east = tuple(float(v) for v in np.asarray(u.goals)[0])

    def act(params, ep_key, step_key, obs):
        policy_params, stats = params
        ant_obs = u.ant_observation(obs, toward=east)
        return policy_act(policy, policy_params, normalization.normalize(stats, ant_obs[None]), step_key, "mean")[0]

    return env, act


def turned_ant_demos(key, num_episodes: int, physics: str | None = None, expert_file: str | None = None,
                     observation: str = "paper") -> Demos:
    """multigoal_ant's demos from the shipped ant expert, four goals from one policy: a quarter of
    `num_episodes` (divisible by 4) are the expert, steered to the east goal (its observation in the
    frame facing it; it walks +x but drifts), in episodes that end at that goal, falls and misses
    dropped; the other three quarters are those episodes turned by 90, 180 and 270 degrees, Ant's
    four-fold symmetry (`MultiGoalAnt.turn_obs`), which makes them episodes to N, W and S. Recorded
    in multigoal_ant's `observation`: "paper" ([torso xy, joint angles], 10) or "full" (29, what the
    expert acts on). The paper merges 8 trained uni-modal experts instead (App. C.1).
    Cached on disk like `expert_demos`."""
    if num_episodes < 4 or num_episodes % 4:
        raise ValueError(f"multigoal_ant's turned demos need a multiple of 4 episodes (one per goal), got {num_episodes}")
    if observation not in ("paper", "full"):
        raise ValueError(f"observation must be 'paper' or 'full', got {observation!r}")
    physics = physics or "fast"
    path = expert_file or expert_path("ant")
    _, _, params, stats, metadata = load_expert_policy("ant", path, "mean", physics)
    task = {**envs_mjx.params("multigoal_ant"), **envs_mjx.physics_params("multigoal_ant", physics), "observation": observation}
    env, act = _steered_ant_actor(physics, metadata["policy"], tuple(metadata["hidden"]))
    u = env.unwrapped
    width = u.observation_size if observation == "full" else u.paper_observation_size  # the actor's env is "full"
    kind = "" if observation == "paper" else f"{observation}-"  # the paper's keeps its cache name
    digest, cached = _demo_cache(f"multigoal_ant-turned-{kind}{physics}", path, key, num_episodes)
    if os.path.isfile(cached):
        return load_demos(cached, width, u.action_size)
    print(f"generating {num_episodes // 4} episodes of the ant expert {path} steered to multigoal_ant's east goal, "
          f"then turned onto the other three (cached in {cached})", file=sys.stderr, flush=True)
    source = f"{os.path.basename(path)} (sha256 {digest}) steered east"
    east = collect_demos(env, act, jax.tree_util.tree_map(jnp.asarray, (params, stats)), key, num_episodes // 4,
                         "multigoal_ant", task, source=source, keep_falls=False, demo_actions="mean", goal=0)
    parts = [map_demos(east, obs_fn=lambda o: o[:, :width])]
    turn_obs, turn_action = jax.jit(u.turn_obs), jax.jit(u.turn_action)
    for quarter in (1, 2, 3):
        turned = map_demos(parts[-1], obs_fn=turn_obs, action_fn=turn_action, goal_fn=u.turn_goal,
                           source=f"{source}, turned {90 * quarter} degrees")
        # nothing more was rolled out: the record of what was stays with the east part alone
        parts.append(turned._replace(metadata={k: v for k, v in turned.metadata.items() if k != "collected"}))
    demos = merge_demos(parts, "multigoal_ant", task)
    os.makedirs(os.path.dirname(cached), exist_ok=True)
    save_demos(cached, demos)
    print("  " + describe_demos(demo_summary(demos)), file=sys.stderr, flush=True)
    return demos


def expert_in_envs(source: str, envs: dict, episodes: int, seed: int, actions: str = "mean",
                   physics: str = "fast") -> dict:
    """{role: summary} of task `source`'s shipped expert acting in each env of `envs` ({role: task name},
    e.g. {"source": "hopper", "target": "slope_hopper"}: the expert unadapted in a transfer task) under
    `physics`, with its mean or sampled `actions`: `evaluation.episode_summary` of `episodes` episodes
    (every true terminal before the limit a fall) with the distance's std, the env, actions and physics."""
    _, policy, params, stats, _ = load_expert_policy(source)
    out = {}
    for role, name in envs.items():
        env = envs_mjx.make(name, physics=physics)
        # One program per env: resets and the scan compile together instead of running op by op.
        evaluate = jax.jit(lambda p, s, k, env=env: rollout.evaluate(env, policy, p, s, k, episodes,
                                                                     env.episode_length, actions))
        ev = jax.device_get(evaluate(params, stats, jax.random.PRNGKey(seed)))
        out[role] = {"env": name, **evaluation.episode_summary({**ev, "fell": np.asarray(ev["terminated"])}),
                     "distance_std": float(np.std(ev["x_position"])), "actions": actions, "physics": physics}
    return out


def task_demos(env_name: str, key, num_episodes: int, demos_file: str | None = None,
               action_bound: float | None = None, demo_actions: str = "mean", keep_falls: bool = False,
               physics: str | None = None, task_params: dict | None = None):
    """Expert demos for training in `env_name`: (Transition [N] as device arrays, Demos).

    demos_file: a demo .npz to use instead (validated against the env's sizes; a file recorded under
    another physics preset than `physics` is used with a warning naming both). Otherwise goal tasks
    use the scripted expert, and the others the shipped expert of their source task acting with
    `demo_actions`, its falls dropped unless `keep_falls`, under `physics` (`expert_demos`, cached on disk).
    task_params: goal tasks, the `envs_mjx.make` params the scripted expert acts under (episode_length,
    goal_radius, walls).
    action_bound: the training Transition's actions are clipped to +-action_bound
    (`demos.bound_actions`; default: the env's "demo_action_bound"). Demos keeps the recorded actions.
    """
    if demos_file is not None:
        env = envs_mjx.make(env_name, **envs_mjx.physics_params(env_name, physics), **task_params or {})
        demos = load_demos(demos_file, env.observation_size, env.action_size)
        warn_physics_mismatch(demos_file, demos.metadata, physics, env_name)
    elif env_name in tasks.GOAL_TASKS:
        demos = collect_multigoal_demos(env_name, key, num_episodes, **(task_params or {}))
    elif "expert" in tasks.env_defaults(env_name):  # multigoal_ant: another task's expert, steered and turned
        demos = turned_ant_demos(key, num_episodes, physics, observation=(task_params or {}).get("observation", "paper"))
    else:
        demos = expert_demos(tasks.env_defaults(env_name)["source"], key, num_episodes, demo_actions=demo_actions,
                             keep_falls=keep_falls, physics=physics)
    bound = tasks.env_defaults(env_name)["demo_action_bound"] if action_bound is None else action_bound
    return bound_actions(jax.tree_util.tree_map(jnp.asarray, demos.transitions), bound), demos
