"""Expert demonstrations: collection from any actor, statistics, and versioned .npz files.

`collect_demos` rolls out an actor in parallel episodes (vmap over episodes, scan over steps, no
auto-reset) and keeps each episode's steps up to and including the one that ended it, flattened
in episode order. Each episode ends in one of `END_REASONS`: the time limit, a goal, or a fall (a
true terminal state that is no goal: the body became unhealthy). With `keep_falls=False` the
episodes that fell are dropped and more are rolled out until `num_episodes` did not fall. `collect_multigoal_demos` does so with the scripted multi-goal expert,
with a trained policy file (`cairl_jax.load_policy`'s format) the command line's demos; `merge_demos`
joins several sets into one (the multi-goal Ant's, from one expert per goal), and `check_goal_coverage`
checks that a goal task's set reaches every goal.

File format (`FORMAT_VERSION` 2), one .npz with exactly these fields:
    obs [N, obs_size], actions [N, action_size], next_obs [N, obs_size], rewards [N],
    terminations [N], truncations [N] (float32; termination = true terminal, truncation = time
    limit), episode_ids [N] (int32, 0..E-1 non-decreasing), episode_lengths [E], episode_returns [E],
    episode_goals [E] (int32; goal index for goal tasks, -1 = none / not reached),
    format_version (int), metadata (JSON: env, env_params, observation_size, action_size,
    num_transitions, num_episodes, expert_return, source; and, in files written since the demo
    modes exist, `RECORD_KEYS`: demo_actions ("mean", "sample" or "scripted"), falls_kept, and
    `collected`, every episode rolled out -- kept or dropped -- with its return, length and end reason).
`load_demos` checks every field before anything is built and names the file and field.
"""
from __future__ import annotations

import functools
import json
import os
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

import envs_mjx
from envs_mjx import multigoal as mg
from cairl_jax.distributions import log_uniform_density
from cairl_jax.npz_io import open_npz
from cairl_jax.types import Transition

FORMAT_VERSION = 2

# file field -> Transition field
_TRANSITION_FIELDS = {"obs": "obs", "actions": "action", "next_obs": "next_obs", "rewards": "reward",
                      "terminations": "terminated", "truncations": "truncated"}
_EPISODE_FIELDS = ("episode_lengths", "episode_returns", "episode_goals")
FIELDS = tuple(_TRANSITION_FIELDS) + ("episode_ids",) + _EPISODE_FIELDS + ("format_version", "metadata")
METADATA_KEYS = ("env", "env_params", "observation_size", "action_size", "num_transitions", "num_episodes",
                 "expert_return", "source")
# How the episodes were chosen; optional on reading (files written before them say nothing).
RECORD_KEYS = ("demo_actions", "falls_kept", "collected")
# How an episode ended: at the time limit, at a goal (goal tasks), or in a fall (any other true terminal).
END_REASONS = ("time_limit", "goal", "fall")
# How an expert policy acts in demos: its deterministic mean action, or a sample (with its noise).
DEMO_ACTIONS = ("mean", "sample")
# With keep_falls=False, collection gives up after this many episodes per one wanted.
MAX_ATTEMPTS_PER_EPISODE = 20


class Demos(NamedTuple):
    """A flat set of expert transitions and per-episode bookkeeping (numpy arrays).

    transitions: Transition with leading axis [N] (log_prob zeros, extras {}).
    episode_id: [N] int32, the episode each transition belongs to (0..E-1, non-decreasing).
    episode_length: [E] int32, steps of each episode; sum(episode_length) == N.
    episode_return: [E] float32, the sum of each episode's env rewards.
    episode_goal: [E] int32, index of the goal the episode reached; -1 if none (or no goals).
    env_name: the `envs_mjx.make` name of the task the demos were recorded in.
    metadata: dict (METADATA_KEYS), written to and read from the file.
    """

    transitions: Transition
    episode_id: np.ndarray
    episode_length: np.ndarray
    episode_return: np.ndarray
    episode_goal: np.ndarray
    env_name: str
    metadata: dict


# act(actor_params, episode_key, step_key, obs [obs_size]) -> action [action_size]; the episode key
# is fixed per episode (e.g. the goal a scripted expert heads for), the step key fresh each step.
# actor_params (a pytree, e.g. policy params and normaliser) is a traced argument, not a constant.
Actor = Callable[[object, jax.Array, jax.Array, jax.Array], jax.Array]


@functools.partial(jax.jit, static_argnames=("env", "act"))
def _rollout(episode_keys, actor_params, env, act: Actor) -> dict:
    """One episode of `env` under `act` per key of episode_keys [E, 2]; outputs [E, T, ...], T = episode_length."""

    def one_episode(ep_key):
        k_reset, k_act, k_steps = jax.random.split(ep_key, 3)
        state0 = env.reset(k_reset)

        def body(carry, step_key):
            state, alive = carry
            action = act(actor_params, k_act, step_key, state.obs)
            nxt = env.step(state, action)
            truncated = nxt.info["truncation"]
            out = dict(obs=state.obs, action=action, reward=nxt.reward, next_obs=nxt.obs,
                       terminated=nxt.done * (1.0 - truncated), truncated=truncated,
                       goal_index=nxt.metrics.get("goal_index", jnp.full((), -1, jnp.int32)), valid=alive)
            return (nxt, alive * (1.0 - nxt.done)), out

        _, outs = jax.lax.scan(body, (state0, jnp.ones((), jnp.float32)),
                               jax.random.split(k_steps, env.episode_length))
        return outs

    return jax.vmap(one_episode)(episode_keys)


def collect_demos(env, act: Actor, actor_params, key: jax.Array, num_episodes: int, env_name: str,
                  env_params: dict | None = None, source: str = "", max_batch: int = 250,
                  on_batch: Callable[[int, int], None] | None = None, keep_falls: bool = True,
                  demo_actions: str = "sample", goal: int | None = None) -> Demos:
    """Roll out episodes of `env` (a TimeLimit-wrapped task) under `act(actor_params, ...)` until
    `num_episodes` are kept: every one (`keep_falls`), or only those that did not end in a fall;
    with `goal`, only those that ended at that goal (a uni-modal expert's episodes).

    Episode i runs with key fold_in(key, i), so the set is deterministic in `key` and not in
    `max_batch`. Episodes run `max_batch` at a time: memory, and on a 2-core CPU 1000 walker2d
    episodes in one batch never returned. terminations = 1 at each true terminal step,
    truncations = 1 at the last step of each time-limited episode. demo_actions is recorded in the
    metadata (how `act` chooses its actions). on_batch(kept, wanted), if given, is called after
    each batch (progress). Raises ValueError if every episode fell, or if fewer than num_episodes
    count within MAX_ATTEMPTS_PER_EPISODE * num_episodes episodes.
    """
    if num_episodes < 1:
        raise ValueError(f"num_episodes must be >= 1, got {num_episodes}")
    outs, reason, counts = _roll_until_kept(env, act, actor_params, key, num_episodes, max_batch, on_batch,
                                            keep_falls, goal)
    valid_all = outs["valid"] > 0
    ep_len_all = valid_all.sum(axis=1).astype(np.int32)
    ep_ret_all = np.where(valid_all, outs["reward"], 0.0).sum(axis=1).astype(np.float32)
    keep = _kept_episodes(reason, counts, num_episodes, keep_falls, goal, env_name, source)
    outs = {k: v[keep] for k, v in outs.items()}
    valid = outs["valid"] > 0  # [E, T], a prefix of each row
    ep_len = valid.sum(axis=1).astype(np.int32)  # [E], >= 1
    rows, last = np.arange(num_episodes), ep_len - 1
    reached = outs["terminated"][rows, last] > 0
    ep_goal = np.where(reached, outs["goal_index"][rows, last], -1).astype(np.int32)
    flat = {k: np.asarray(outs[k], np.float32)[valid] for k in _TRANSITION_FIELDS.values()}
    transitions = Transition(log_prob=np.zeros(int(ep_len.sum()), np.float32), extras={}, **flat)
    ep_ret = np.where(valid, outs["reward"], 0.0).sum(axis=1).astype(np.float32)
    collected = {"return": [round(float(r), 3) for r in ep_ret_all], "length": [int(n) for n in ep_len_all],
                 "end": [END_REASONS[i] for i in reason], "kept": [bool(k) for k in keep]}
    metadata = {"env": env_name, "env_params": env_params if env_params is not None else envs_mjx.params(env_name),
                "observation_size": int(env.observation_size), "action_size": int(env.action_size),
                "num_transitions": int(ep_len.sum()), "num_episodes": int(num_episodes),
                "expert_return": float(ep_ret.mean()), "source": source,
                "demo_actions": demo_actions, "falls_kept": bool(keep_falls) and goal is None, "collected": collected}
    return Demos(transitions, np.repeat(np.arange(num_episodes, dtype=np.int32), ep_len), ep_len, ep_ret, ep_goal,
                 env_name, metadata)


def _roll_until_kept(env, act, actor_params, key, num_episodes, max_batch, on_batch, keep_falls, goal=None):
    """(episodes' step outputs [attempts, T], end reasons [attempts], [attempts] whether each counts):
    batches of episodes until `num_episodes` count (all of them, those without a fall, or those that
    ended at `goal`), at most MAX_ATTEMPTS_PER_EPISODE * num_episodes episodes."""
    limit = num_episodes if keep_falls and goal is None else MAX_ATTEMPTS_PER_EPISODE * num_episodes
    parts, reasons, counts, kept, attempts = [], [], [], 0, 0
    while kept < num_episodes and attempts < limit:
        size = min(max_batch, num_episodes, limit - attempts)  # one shape for every batch but a last one: one compile
        ids = jnp.arange(attempts, attempts + size)
        keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(ids)
        part = jax.device_get(_rollout(keys, actor_params, env, act))
        part_reasons = _end_reasons(part)
        part_counts = np.ones(size, bool) if keep_falls else part_reasons != END_REASONS.index("fall")
        if goal is not None:
            last = (part["valid"] > 0).sum(axis=1) - 1
            part_counts &= (part_reasons == END_REASONS.index("goal")) & (
                np.asarray(part["goal_index"])[np.arange(size), last] == goal)
        parts.append(part)
        reasons.append(part_reasons)
        counts.append(part_counts)
        attempts += size
        kept += int(part_counts.sum())
        if on_batch is not None:
            on_batch(min(kept, num_episodes), num_episodes)
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}, np.concatenate(reasons), np.concatenate(counts)


def _kept_episodes(reason, counts, num_episodes, keep_falls, goal, env_name, source) -> np.ndarray:
    """[attempts] bool: the first `num_episodes` episodes that count; ValueError if too few do."""
    fell = reason == END_REASONS.index("fall")
    attempts, kept = reason.size, int(counts.sum())
    if goal is not None and kept < num_episodes:
        raise ValueError(f"only {kept} of {attempts} episodes of {env_name} ended at goal {goal} ({source}); "
                         f"{num_episodes} were asked for: ask for fewer, or use an expert that reaches it")
    if goal is None and not keep_falls and not np.any(~fell):
        raise ValueError(f"every one of the {attempts} episodes of {env_name} ended in a fall ({source}); "
                         "a demo set made only of falls teaches falling: use a stronger expert, or keep them "
                         "on purpose (keep_falls / --keep-falls)")
    if kept < num_episodes:
        raise ValueError(f"only {kept} of {attempts} episodes of {env_name} ended without a fall "
                         f"({100 * np.mean(fell):.0f}% fell; {source}); {num_episodes} were asked for: ask for "
                         "fewer, use a stronger expert, or keep the falls (keep_falls / --keep-falls)")
    return counts & (np.cumsum(counts) <= num_episodes)  # the first num_episodes that count


def _end_reasons(outs: dict) -> np.ndarray:
    """[E] index into END_REASONS of how each rolled-out episode ([E, T] outputs of _rollout) ended."""
    valid = outs["valid"] > 0
    last = valid.sum(axis=1) - 1
    rows = np.arange(valid.shape[0])
    terminal = outs["terminated"][rows, last] > 0
    goal = np.asarray(outs["goal_index"])[rows, last] >= 0
    return np.where(terminal & goal, END_REASONS.index("goal"),
                    np.where(terminal, END_REASONS.index("fall"), END_REASONS.index("time_limit")))


def episode_end_reasons(demos: "Demos") -> list:
    """How each of the demos' episodes ended (END_REASONS), from the transitions themselves."""
    ends = np.cumsum(demos.episode_length) - 1
    terminal = np.asarray(demos.transitions.terminated)[ends] > 0
    goal = np.asarray(demos.episode_goal) >= 0
    return ["goal" if t and g else "fall" if t else "time_limit" for t, g in zip(terminal, goal)]


def demo_summary(demos: "Demos") -> dict:
    """What a demo set holds, for printing and reports: return and length (mean, std), falls among the
    kept episodes, and how the episodes were chosen (actions, falls dropped of those rolled out)."""
    m = demos.metadata
    ret, length = np.asarray(demos.episode_return, np.float64), np.asarray(demos.episode_length, np.float64)
    collected = m.get("collected")
    return {"env": demos.env_name, "episodes": int(length.size),
            "return_mean": float(ret.mean()), "return_std": float(ret.std()),
            "length_mean": float(length.mean()), "length_std": float(length.std()),
            "falls": int(sum(r == "fall" for r in episode_end_reasons(demos))),
            "demo_actions": m.get("demo_actions", "unrecorded"), "falls_kept": m.get("falls_kept"),
            "episodes_rolled_out": len(collected["end"]) if collected else None,
            "falls_dropped": (sum(e == "fall" and not k for e, k in zip(collected["end"], collected["kept"]))
                              if collected else None),
            "physics": (m.get("env_params") or {}).get("physics")}


def describe_demos(summary: dict) -> str:
    """One line of `demo_summary`: e.g. '100 episodes of hopper (mean actions): return 3554.1 ± 12.0, ...'."""
    s = summary
    dropped = "" if s["falls_dropped"] in (None, 0) else \
        f"; {s['falls_dropped']} of {s['episodes_rolled_out']} rolled out fell and were dropped"
    physics = f", {s['physics']} physics" if s.get("physics") else ""
    return (f"{s['episodes']} episodes of {s['env']} ({s['demo_actions']} actions{physics}): return "
            f"{s['return_mean']:.1f} ± {s['return_std']:.1f}, length {s['length_mean']:.0f} ± {s['length_std']:.0f}, "
            f"{s['falls']} falls{dropped}")


def collect_multigoal_demos(env_name: str, key: jax.Array, num_episodes: int,
                            episode_length: int | None = None, **env_params) -> Demos:
    """`num_episodes` episodes of the scripted multi-goal expert, each to its own uniform goal, in
    `envs_mjx.make(env_name, episode_length=..., **env_params)` (e.g. goal_radius, walls)."""
    length = envs_mjx.episode_length(env_name) if episode_length is None else int(episode_length)
    env = _cached_env(env_name, length, tuple(sorted(env_params.items())))
    num_goals = env.unwrapped.num_goals
    return collect_demos(env, _multigoal_actor(env, num_goals), (), key, num_episodes, env_name,
                         {**envs_mjx.params(env_name), **env_params, "episode_length": length},
                         source="scripted multi-goal expert", demo_actions="scripted")


@functools.lru_cache(maxsize=None)  # the same env object each time: one compilation per task
def _cached_env(env_name: str, episode_length: int, env_params: tuple = ()):
    return envs_mjx.make(env_name, episode_length=episode_length, **dict(env_params))


@functools.lru_cache(maxsize=None)  # one actor per env: a stable static argument for the jit
def _multigoal_actor(env, num_goals: int) -> Actor:
    def act(params, ep_key, step_key, obs):
        return mg.expert_action(env, step_key, obs, mg.expert_goal(ep_key, num_goals))
    return act


def multigoal_optimal_reward(demos: Demos, env, bandwidth: float = 0.5, max_states: int = 4000) -> Callable:
    """Eq. 5's optimum for the scripted multi-goal expert, r*(s, a) = log pi_E(a|s) - log u, as a batched
    function (obs [B, 2], action [B, 2]) -> [B] (`envs_mjx.multigoal.expert_log_density`).

    The goal the expert heads for at s is not in the state; its posterior p(g|s) is proportional to
    sum_{i in g} K(s - s_i), a Gaussian kernel (`bandwidth`; the expert's step noise is ~0.5 a coordinate)
    over the demo states of the episodes that reached g (at most `max_states` of them, drawn evenly).
    """
    n = len(demos.episode_id)
    rows = np.linspace(0, n - 1, min(max_states, n)).astype(np.int64)
    states = jnp.asarray(np.asarray(demos.transitions.obs)[rows])  # [N, 2]
    goal_of_row = np.asarray(demos.episode_goal)[np.asarray(demos.episode_id)][rows]
    log_member = jnp.log(jnp.asarray(goal_of_row[:, None] == np.arange(env.unwrapped.num_goals)[None], jnp.float32))
    log_u = log_uniform_density(2)

    def reward(obs, action):
        log_k = -jnp.sum((obs[:, None, :] - states[None]) ** 2, axis=-1) / (2 * bandwidth ** 2)  # [B, N]
        log_mass = jax.nn.logsumexp(log_k[:, :, None] + log_member[None], axis=1)  # [B, G]
        log_post = log_mass - jax.nn.logsumexp(log_mass, axis=1, keepdims=True)
        return mg.expert_log_density(env, obs, action, log_post) - log_u

    return reward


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


def merge_demos(parts, env_name: str, env_params: dict) -> Demos:
    """One demo set of the episodes of `parts` (Demos recorded in tasks with the same observation
    and action sizes), in order, as a set of `env_name` with `env_params`.

    The multi-goal Ant's demos (App. C.1: 2000 trajectories merged evenly from 8 uni-modal experts)
    are made so. metadata["parts"] lists each part's source, env params and episode count;
    "collected" is the parts' concatenated; demo_actions is the parts' common mode ("mixed" if they
    differ). Raises ValueError if there are no parts or their sizes differ.
    """
    parts = list(parts)
    if not parts:
        raise ValueError("merge_demos needs at least one demo set")
    sizes = {(int(p.metadata["observation_size"]), int(p.metadata["action_size"])) for p in parts}
    if len(sizes) != 1:
        raise ValueError(f"demo sets with different (observation, action) sizes cannot be merged: {sorted(sizes)}")
    (obs_size, act_size), = sizes
    cat = lambda xs: np.concatenate([np.asarray(x) for x in xs])
    transitions = jax.tree_util.tree_map(lambda *xs: cat(xs), *[p.transitions for p in parts])
    lengths = cat([p.episode_length for p in parts]).astype(np.int32)
    returns = cat([p.episode_return for p in parts]).astype(np.float32)
    collected = {k: sum((p.metadata.get("collected", {}).get(k, []) for p in parts), [])
                 for k in ("return", "length", "end", "kept")}
    modes = {p.metadata.get("demo_actions", "unrecorded") for p in parts}
    metadata = {"env": env_name, "env_params": dict(env_params), "observation_size": obs_size, "action_size": act_size,
                "num_transitions": int(lengths.sum()), "num_episodes": int(lengths.size),
                "expert_return": float(returns.mean()), "source": "; ".join(p.metadata["source"] for p in parts),
                "demo_actions": modes.pop() if len(modes) == 1 else "mixed",
                "falls_kept": any(bool(p.metadata.get("falls_kept")) for p in parts), "collected": collected,
                "parts": [{"source": p.metadata["source"], "env": p.env_name, "env_params": p.metadata["env_params"],
                           "episodes": int(p.episode_length.size)} for p in parts]}
    return Demos(transitions, np.repeat(np.arange(lengths.size, dtype=np.int32), lengths), lengths, returns,
                 cat([p.episode_goal for p in parts]).astype(np.int32), env_name, metadata)


def map_demos(demos: Demos, obs_fn=None, action_fn=None, goal_fn=None, source: str | None = None) -> Demos:
    """The same episodes with obs and next_obs [N, obs_size] mapped by obs_fn (to [N, obs_size']),
    actions [N, action_size] by action_fn and episode goals [E] by goal_fn (each None: unchanged);
    rewards, terminations and lengths stay. For a symmetry of the task (multigoal_ant's quarter turn
    maps an episode to one goal onto an episode to the next) or a projection of the observation.
    source: the new metadata["source"] (default: the old one)."""
    same = lambda x: x
    obs_fn, action_fn, goal_fn = obs_fn or same, action_fn or same, goal_fn or same
    tr = demos.transitions
    tr = tr._replace(obs=np.asarray(obs_fn(tr.obs), np.float32), next_obs=np.asarray(obs_fn(tr.next_obs), np.float32),
                     action=np.asarray(action_fn(tr.action), np.float32))
    metadata = {**demos.metadata, "observation_size": int(tr.obs.shape[-1]), "action_size": int(tr.action.shape[-1]),
                "source": demos.metadata["source"] if source is None else source}
    return demos._replace(transitions=tr, episode_goal=np.asarray(goal_fn(demos.episode_goal), np.int32),
                          metadata=metadata)


def select_episodes(demos: Demos, keep) -> Demos:
    """The episodes whose entry of `keep` ([E] bool) is set, in order, renumbered 0..E'-1 (e.g.
    `demos.episode_goal == g`: the episodes that end at goal g). metadata's counts follow;
    ValueError if `keep` is not [E] or keeps no episode."""
    keep = np.asarray(keep)
    if keep.shape != demos.episode_length.shape or keep.dtype != bool:
        raise ValueError(f"keep must be a [{demos.episode_length.size}] bool mask of episodes, got "
                         f"{keep.dtype} {list(keep.shape)}")
    if not keep.any():
        raise ValueError("keep selects no episode")
    rows = keep[np.asarray(demos.episode_id)]
    lengths, returns = demos.episode_length[keep], demos.episode_return[keep]
    metadata = {**demos.metadata, "num_transitions": int(lengths.sum()), "num_episodes": int(lengths.size),
                "expert_return": float(np.mean(returns))}
    return demos._replace(transitions=jax.tree_util.tree_map(lambda x: np.asarray(x)[rows], demos.transitions),
                          episode_id=np.repeat(np.arange(lengths.size, dtype=np.int32), lengths),
                          episode_length=lengths, episode_return=returns, episode_goal=demos.episode_goal[keep],
                          metadata=metadata)


def goal_counts(demos: Demos, num_goals: int) -> np.ndarray:
    """[num_goals] int: how many of the demos' episodes ended at each goal."""
    goal = np.asarray(demos.episode_goal)
    return np.array([int(np.sum(goal == g)) for g in range(num_goals)], np.int64)


def check_goal_coverage(demos: Demos, num_goals: int, min_share: float) -> np.ndarray:
    """goal_counts(demos, num_goals), after checking that every goal ends at least `min_share` of the
    episodes; ValueError naming each goal short of it (with its count) otherwise. A multi-modal
    demo set that misses a goal cannot teach it (the multi-goal Ant's four)."""
    counts = goal_counts(demos, num_goals)
    total = int(np.asarray(demos.episode_length).size)
    short = [g for g in range(num_goals) if counts[g] < min_share * total]
    if short:
        raise ValueError(f"goals {short} end too few of the {total} episodes (per goal: {counts.tolist()}; "
                         f"each needs at least {min_share:.0%} of them): the demos do not cover every goal")
    return counts


def bound_actions(transitions: Transition, bound: float) -> Transition:
    """Expert transitions with each action component clipped to [-bound, bound].

    a_E <- clip(a_E, -bound, bound), elementwise over actions [N, action_size]; nothing else changes.

    Why: a confident tanh-Gaussian expert acts at the bounds (the shipped hopper expert: 70% of its
    action components have |a| > 0.995, median |atanh a| = 4.7). The learner's density at such an
    action, log pi(a_E|s), is then -10^1..-10^3, and every estimator that scores expert rows with it
    (CAIRL's Eq. 7 scaffold, AIRL's f - log pi, BC) sees mostly that term instead of the reward
    A bound of 0.97 (atanh = 2.1) changes the actions by at most 3%.
    bound = 1.0 returns the transitions unchanged.
    """
    if not 0.0 < bound <= 1.0:
        raise ValueError(f"action bound must be in (0, 1], got {bound}")
    if bound == 1.0:
        return transitions
    return transitions._replace(action=jnp.clip(transitions.action, -bound, bound))


def lane_transitions(sets, seeds: int) -> Transition:
    """Demo sets of different sizes as one expert batch per lane: [L = len(sets) x seeds, N, ...],
    value-major (lane l holds set l // seeds), N the largest set's rows.

    Row i of a lane is row i mod n_k of its set k (n_k rows), so every lane has N rows and the train
    step, which draws expert rows uniformly from its batch, runs unchanged. That draw is uniform over set
    k exactly when n_k divides N (episodes of one length, e.g. the MuJoCo demos, whose falls are
    dropped); otherwise the first N mod n_k rows are drawn (q + 1) / q times as often, q = N // n_k.
    The set's own rows stay in its order, so no row of another set enters a lane.
    """
    sets = [jax.tree_util.tree_map(jnp.asarray, s._replace(extras={})) for s in sets]
    rows = max(int(s.obs.shape[0]) for s in sets)
    tiled = [jax.tree_util.tree_map(lambda x, n=int(s.obs.shape[0]): x[jnp.arange(rows) % n], s) for s in sets]
    return jax.tree_util.tree_map(lambda *xs: jnp.repeat(jnp.stack(xs), seeds, axis=0), *tiled)


def save_demos(path: str | os.PathLike, demos: Demos) -> None:
    """Write `demos` to an .npz at exactly `path` (format 2), through a temporary file and a rename."""
    tr = demos.transitions
    arrays = {f: np.asarray(getattr(tr, t), np.float32) for f, t in _TRANSITION_FIELDS.items()}
    arrays.update(episode_ids=np.asarray(demos.episode_id, np.int32),
                  episode_lengths=np.asarray(demos.episode_length, np.int32),
                  episode_returns=np.asarray(demos.episode_return, np.float32),
                  episode_goals=np.asarray(demos.episode_goal, np.int32))
    path = os.fspath(path)
    tmp = f"{path}.{os.getpid()}.tmp.npz"  # per process: concurrent writers of one cache file
    with open(tmp, "wb") as f:
        np.savez(f, format_version=np.int64(FORMAT_VERSION), metadata=np.str_(json.dumps(demos.metadata)), **arrays)
    os.replace(tmp, path)


def _check_shapes(fields, observation_size, action_size, fail):
    """(transitions, episodes) of a demo file's arrays, each checked against the others and the env's
    widths; fail(field, message) raises."""
    n = fields["obs"].shape[0] if fields["obs"].ndim else 0
    if n == 0:
        fail("obs", "is empty: the file holds no transitions")
    widths = {"obs": observation_size, "next_obs": observation_size, "actions": action_size}
    for k in tuple(_TRANSITION_FIELDS) + ("episode_ids",):
        v = fields[k]
        want_ndim = 2 if k in widths else 1
        if v.ndim != want_ndim or v.shape[0] != n:
            fail(k, f"has shape {v.shape}, expected {n} rows{' of vectors' if want_ndim == 2 else ''}")
        if k in widths and widths[k] is not None and v.shape[1] != widths[k]:
            fail(k, f"has width {v.shape[1]}, but the env's {'action' if k == 'actions' else 'observation'} "
                    f"size is {widths[k]}")
        if np.issubdtype(v.dtype, np.floating) and not np.all(np.isfinite(v)):
            fail(k, f"has {int(np.sum(~np.isfinite(v)))} non-finite (NaN/Inf) values")
    lengths = fields["episode_lengths"]
    num_episodes = lengths.shape[0] if lengths.ndim == 1 else -1
    for k in _EPISODE_FIELDS:
        if fields[k].shape != (num_episodes,) or num_episodes < 1:
            fail(k, f"has shape {fields[k].shape}, expected one entry per episode ({lengths.shape})")
    if not np.all(np.isfinite(fields["episode_returns"])):
        fail("episode_returns", "has non-finite (NaN/Inf) values")
    if np.any(lengths < 1) or int(lengths.sum()) != n:
        fail("episode_lengths", f"must be >= 1 and sum to the {n} transitions (sums to {int(lengths.sum())})")
    if not np.array_equal(fields["episode_ids"], np.repeat(np.arange(num_episodes), lengths)):
        fail("episode_ids", "does not match episode_lengths (expected 0..E-1 in runs of each length)")
    return n, num_episodes


def load_demos(path: str | os.PathLike, observation_size: int | None = None, action_size: int | None = None) -> Demos:
    """Read and validate a demo file; raises ValueError naming the file and the field.

    Checked: the file exists and is an .npz; exactly the fields FIELDS; a known format_version;
    metadata JSON with METADATA_KEYS; at least one transition; consistent lengths and episode
    bookkeeping; finite values; and, if given, obs/action widths equal to the env's.
    """
    name = os.fspath(path)
    data = open_npz(name, "demo")

    def fail(field, msg):
        raise ValueError(f"{name}: field {field!r} {msg}")

    with data:
        files = set(data.files)
        if "format_version" not in files:
            fail("format_version", "is missing")
        version = int(data["format_version"])
        if version != FORMAT_VERSION:
            fail("format_version", f"is {version}; this version of cairl_jax reads {FORMAT_VERSION}")
        missing = [k for k in FIELDS if k not in files]
        if missing:
            fail(missing[0], "is missing" + (f" (also: {', '.join(missing[1:])})" if missing[1:] else ""))
        extra = sorted(files - set(FIELDS))
        if extra:
            fail(extra[0], f"is not part of format {FORMAT_VERSION} (valid fields: {', '.join(FIELDS)})")
        fields = {k: data[k] for k in FIELDS if k != "metadata"}
        try:
            metadata = json.loads(str(data["metadata"]))
        except ValueError as e:
            fail("metadata", f"is not JSON ({e})")
    if not isinstance(metadata, dict) or any(k not in metadata for k in METADATA_KEYS):
        fail("metadata", f"must be a JSON object with keys {', '.join(METADATA_KEYS)}")
    n, num_episodes = _check_shapes(fields, observation_size, action_size, fail)
    lengths = fields["episode_lengths"]
    transitions = Transition(log_prob=np.zeros(n, np.float32), extras={},
                             **{t: np.asarray(fields[f], np.float32) for f, t in _TRANSITION_FIELDS.items()})
    demos = Demos(transitions, fields["episode_ids"].astype(np.int32), lengths.astype(np.int32),
                  fields["episode_returns"].astype(np.float32), fields["episode_goals"].astype(np.int32),
                  str(metadata["env"]), metadata)
    if all(r == "fall" for r in episode_end_reasons(demos)):
        fail("terminations", f"ends every one of its {num_episodes} episodes in a fall (a true terminal state that "
                             "is no goal): a demo set made only of falls teaches falling; record it again from an "
                             "expert that stays up")
    return demos
