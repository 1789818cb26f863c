"""Shared by the CLI commands: per-env defaults, vmapped multi-seed training with progress, summaries."""
from __future__ import annotations

import argparse
import dataclasses
import functools
import hashlib
import json
import math
import os
import signal
import sys
import tempfile
import threading
import time

import jax
import jax.numpy as jnp
import numpy as np

import envs_mjx
from envs_mjx import multigoal as mg
from cairl_jax import normalization, sharding
from cairl_jax.config import Config, HParams
from cairl_jax.demos import (DEMO_ACTIONS, Demos, bound_actions, collect_demos, collect_multigoal_demos, demo_summary,
                             describe_demos, episode_stats, load_demos, map_demos, merge_demos, save_demos)
from cairl_jax.methods import resolve as resolve_method
from cairl_jax.networks import act as policy_act
from cairl_jax.policy_io import read_policy
from cairl_jax.train import make_policy, make_trainer
from cairl_jax.types import Transition
from experiments import flags

# Table 3 (alpha) and our budgets. "demos": expert episodes; "source": the task the expert acted in
# (the transfer tasks learn in the target env from the source env's demos, App. C.2).
# "algo": the default method. MuJoCo tasks use the paper's softplus r_theta (App. D.2): with a linear
# r_theta the early, negative learned reward makes ending an episode attractive (the policy learnt
# to fall: docs/method_notes.md); goal tasks use the linear one (Table 2).
# "demo_action_bound": expert actions are clipped to +-bound before training (demos.bound_actions): the
# MuJoCo experts act at the tanh bounds, where the learner's log pi(a_E|s) swamps Eq. 7 (method_notes.md).
# "activation_coef": HParams.activation_coef, the L2 on r_theta's pre-softplus output that keeps the softplus
# unit alive on MuJoCo tasks (without it, half the slope_hopper seeds lost their reward: method_notes.md).
# The update's shape (UPDATE_SHAPE): ppo_epochs x ppo_minibatches PPO gradient steps per rollout of
# num_envs x unroll_length steps; disc_steps discriminator steps of disc_minibatch rows of each side.
# The discriminators draw from disc_rollouts rollouts (Config.disc_rollouts).
UPDATE_SHAPE = ("ppo_epochs", "ppo_minibatches", "disc_steps", "disc_minibatch", "disc_rollouts")
_SHAPE = dict(ppo_epochs=3, ppo_minibatches=5, disc_steps=15, disc_minibatch=512, disc_rollouts=1)
_GOAL = dict(_SHAPE, policy="gmm", num_envs=64, unroll_length=32, demos=500, algo="cairl", demo_action_bound=1.0,
             activation_coef=0.0)
_LOCO = dict(_SHAPE, policy="gaussian", num_envs=512, unroll_length=32, iterations=300, demos=100, algo="cairl_softplus",
             demo_action_bound=0.97, activation_coef=1e-4)
# Table 3's rollout of 2048 samples with 10 PPO epochs of 8 minibatches and the three discriminator
# rollouts: 15 PPO steps per 16,384 samples (_LOCO's) starved PPO (the hopper oracle at 0.14 of the
# expert); at this shape CAIRL reached 0.94 of the hopper expert and the halfcheetah oracle 1.2 of its
# expert (docs/results/learner.md, with every shape tried).
_TABLE3 = dict(_LOCO, num_envs=64, unroll_length=32, ppo_epochs=10, ppo_minibatches=8, disc_rollouts=3,
               iterations=1500)
ENV_DEFAULTS = {
    "multigoal": dict(_GOAL, alpha=1.0, iterations=150, source="multigoal"),
    "multigoal_asym": dict(_GOAL, alpha=1.0, iterations=500, source="multigoal_asym"),
    "hopper": dict(_TABLE3, alpha=1e-2, source="hopper"),
    "walker2d": dict(_TABLE3, alpha=1e-3, source="walker2d"),
    "halfcheetah": dict(_TABLE3, alpha=1e-2, source="halfcheetah", iterations=900),
    "ant": dict(_LOCO, alpha=1e-2, source="ant"),
    "humanoid": dict(_LOCO, alpha=1e-3, source="humanoid"),
    "slope_hopper": dict(_TABLE3, alpha=1e-2, source="hopper", demos=1000),
    # 900 iterations (14.7M steps): at 300, CAIRL's return was still 272.5 on one H100; at 900, 3516.2
    # (docs/results/README.md, Fig. 5, slope_walker2d).
    "slope_walker2d": dict(_LOCO, alpha=1e-3, source="walker2d", demos=1000, iterations=900),
    "crippled_ant": dict(_LOCO, alpha=1e-2, source="ant", demos=1000),
    # App. C.1: 2000 episodes, a 4-mode GMM policy, alpha 1e-2 (Table 3). The paper merges 8 uni-modal
    # experts; by default ours come from one, "expert": the shipped ant expert steered to the east goal,
    # its episodes turned onto the other three by Ant's symmetry (`turned_ant_demos`). Goal experts'
    # merged demos (experiments.demos --expert ...) go in with --demos-file.
    "multigoal_ant": dict(_LOCO, alpha=1e-2, source="multigoal_ant", expert="ant", demos=2000, policy="gmm"),
}
GOAL_TASKS = ("multigoal", "multigoal_asym")
EXPERTS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "experts")


def env_defaults(env: str) -> dict:
    if env not in ENV_DEFAULTS:
        raise ValueError(f"unknown env {env!r}; valid: {', '.join(ENV_DEFAULTS)}")
    return ENV_DEFAULTS[env]


def default_hparams(env: str, **overrides) -> HParams:
    """The task's float hyperparameters: Table 3's alpha and our activation_coef, the rest HParams' defaults."""
    d = env_defaults(env)
    return HParams(**{"alpha": d["alpha"], "activation_coef": d["activation_coef"], **overrides})


def expert_path(source: str) -> str:
    """The shipped expert policy of a source task: experts/<source>.npz."""
    return os.path.join(EXPERTS_DIR, f"{source}.npz")


def cache_dir() -> str:
    """Where generated demos are cached: $CAIRL_JAX_CACHE, else ~/.cache/cairl_jax."""
    return os.environ.get("CAIRL_JAX_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "cairl_jax")


class Progress:
    """A one-line progress bar with elapsed time and ETA on stderr. The first chunk's time includes
    compiling: until a second chunk has run, the ETA is the bound it gives ("ETA <= ...")."""

    def __init__(self, total: int, label: str = "", stream=None, width: int = 30, start: int = 0):
        # sys.stderr looked up now, not at import: it may have been replaced since (tests, redirects)
        self.total, self.label, self.width = total, label, width
        self.stream = sys.stderr if stream is None else stream
        self.start = time.perf_counter()
        self.start_n = start
        self.first_done_at = None
        self.first_done_n = 0

    def update(self, done: int, extra: str = "") -> None:
        now = time.perf_counter()
        if self.first_done_at is None:
            self.first_done_at, self.first_done_n = now, done
        rate_n = done - self.first_done_n
        if rate_n > 0:
            eta = (now - self.first_done_at) / rate_n * (self.total - done)
            eta_s = f"ETA {eta:6.1f}s"
        elif done < self.total:
            bound = (now - self.start) / max(done - self.start_n, 1) * (self.total - done)
            eta_s = f"ETA <= {bound:.1f}s"
        else:
            eta_s = ""
        filled = int(self.width * done / max(self.total, 1))
        bar = "#" * filled + "." * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {done}/{self.total} it  {now - self.start:6.1f}s  {eta_s}  {extra}   ")
        if done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


def check_physics_flag(parser, physics: str | None, env_name: str | None = None) -> None:
    """parser.error (exit 2) for a --physics that is no preset, or one given for a goal task."""
    if physics is not None and physics not in envs_mjx.PHYSICS_PRESETS:
        parser.error(f"--physics: unknown preset {physics!r}; valid choices: {', '.join(envs_mjx.PHYSICS_PRESETS)}")
    if physics is not None and env_name in GOAL_TASKS:
        parser.error(f"--physics: {env_name} is a point-mass task with no physics presets (they are for the MuJoCo tasks)")


def env_params(env_name: str, physics: str | None) -> dict:
    """The `envs_mjx.make` params that select `physics` for task `env_name` ({} for none or a goal task)."""
    return {"physics": physics} if physics is not None and envs_mjx.has_physics(env_name) else {}


def parse_env_params(parser, env_name: str, items) -> dict:
    """`--env-param NAME=VALUE` items -> `envs_mjx.make` params of `env_name`, each typed like its
    default (bool: true/false/1/0); parser.error (exit 2) naming the item otherwise. The physics
    preset has its own flag and is refused here."""
    valid = {k: v for k, v in envs_mjx.params(env_name).items() if k != "physics"}
    out = {}
    for item in items or ():
        name, sep, text = item.partition("=")
        if not sep or name not in valid:
            parser.error(f"--env-param: {item!r} is not NAME=VALUE with NAME one of {env_name}'s params: "
                         f"{', '.join(valid)}" + (" (the physics preset is --physics)" if name == "physics" else ""))
        default = valid[name]
        try:
            if isinstance(default, bool):
                if text.lower() not in ("true", "false", "1", "0"):
                    raise ValueError(text)
                value = text.lower() in ("true", "1")
            elif isinstance(default, int):
                value = int(text)
            elif isinstance(default, str):
                value = text
            else:
                value = flags.finite_float(text)
        except (ValueError, argparse.ArgumentTypeError):
            parser.error(f"--env-param {name}: {text!r} is not a {type(default).__name__} (default {default!r})")
        # sizes, radii and lengths (positive defaults) must stay positive; an index such as
        # multigoal_ant's goal (default -1) is checked by the env itself (task_params builds it)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and default > 0 and not value > 0:
            parser.error(f"--env-param {name}: must be > 0, got {text}")
        out[name] = value
    return out


def task_params(parser, args) -> dict:
    """The task parameters `add_training_flags`' flags give for args.env (--theta, --k, then each
    --env-param), checked by building the env once; parser.error (exit 2) naming the flag otherwise."""
    params = {}
    for name in ("theta", "k"):
        value = getattr(args, name, None)
        if value is not None:
            if name not in envs_mjx.params(args.env):
                parser.error(f"--{name}: {args.env} has no parameter {name!r}; its parameters: "
                             f"{', '.join(envs_mjx.params(args.env))}")
            params[name] = value
    params.update(parse_env_params(parser, args.env, args.env_param))
    if params:
        try:
            envs_mjx.make(args.env, **params)
        except ValueError as e:
            flags = ", ".join(f"--{k}" if k in ("theta", "k") else f"--env-param {k}" for k in params)
            parser.error(f"{flags}: {e}")
    return params


def add_training_flags(parser, transfer_params: bool = True) -> None:
    """The task parameters and the PPO / CAIRL-target choices of `Config` shared by run, sweep and
    table2: --theta and --k (unless not `transfer_params`), --env-param, --advantage-norm,
    --value-clip, --target-potential, --timeouts-as-terminals, --obs-norm, --bc-warm-start, --lr-decay,
    --reward-norm, --policy-std, --ppo-target-kl, and the
    update's shape (UPDATE_SHAPE: --ppo-epochs, --ppo-minibatches, --disc-steps, --disc-minibatch,
    --disc-rollouts; default None, the task's: `ppo_config_fields`)."""
    if transfer_params:
        parser.add_argument("--theta", type=flags.finite_float, default=None, metavar="DEG",
                            help="slope_hopper / slope_walker2d: the floor's tilt in degrees, in [1, 15] (default 5)")
        parser.add_argument("--k", type=flags.finite_float, default=None,
                            help="crippled_ant: the front legs' joint and control ranges scaled by k, one of 0.01, "
                                 "0.25, 0.5, 0.75, 1 (the paper's; default 0.5)")
    for name in flags.CONFIG_FLAGS:
        flags.add(parser, name, flags.config_default(name))
    for field in UPDATE_SHAPE:
        flags.add(parser, field, None, "per task, " + task_default_text(field))
    parser.add_argument("--env-param", action="append", default=None, metavar="NAME=VALUE",
                        help="a task parameter of envs_mjx.make, repeatable, e.g. episode_length=100, "
                             "goal_radius=2, walls=false (the multi-goal tasks), observation=full "
                             "(multigoal_ant: the whole state, not the paper's [torso xy, joint angles]); "
                             "the demos use it too")


def changed_training_flags(args) -> list:
    """`add_training_flags`' PPO / CAIRL flags (`flags.CONFIG_FLAGS`) whose value in `args` is not
    Config's default, as they are typed ("--bc-warm-start 200", "--value-clip"), for a run's report."""
    changed = []
    for name in flags.CONFIG_FLAGS:
        value = getattr(args, name, flags.config_default(name))
        if value == flags.config_default(name):
            continue
        flag = "--" + name.replace("_", "-")
        changed.append(flag if isinstance(value, bool) else f"{flag} {value}")
    return changed


def ppo_config_fields(args, env: str) -> dict:
    """The `Config` fields that `add_training_flags`' PPO / CAIRL flags set; the update shape
    (UPDATE_SHAPE) where a flag was not given is task `env`'s default."""
    defaults = env_defaults(env)
    shape = {f: defaults[f] if getattr(args, f, None) is None else getattr(args, f) for f in UPDATE_SHAPE}
    return {**shape, **{name: getattr(args, name) for name in flags.CONFIG_FLAGS}}


def task_default_text(field: str) -> str:
    """The per-task defaults of an ENV_DEFAULTS field for --help, grouped by value: "64: multigoal, hopper; 512: ant"."""
    groups = {}
    for env, d in ENV_DEFAULTS.items():
        groups.setdefault(d[field], []).append(env)
    if len(groups) == 1:
        return str(next(iter(groups)))
    return "; ".join(f"{v}: {', '.join(envs)}" for v, envs in groups.items())


# Where each shipped expert's evaluation lives: `python -m experiments.evaluate experts/<task>.npz --physics
# fast,standard --gymnasium --episodes 20 --out docs/results/experts_eval/<task>_cpu.json`.
EXPERT_EVAL = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "results",
                           "experts_eval", "{task}_cpu.json")


def expert_reference_return(task: str, physics: str | None = None):
    """(return, description) of task's shipped expert acting with its mean action in our env under
    `physics` (default fast), from its evaluation file (EXPERT_EVAL: 20 episodes); None where that
    file or row is missing. The score a learner's return is normalised by, never the demos'."""
    path = EXPERT_EVAL.format(task=task)
    if not os.path.isfile(path):
        return None
    with open(path) as f:
        d = json.load(f)
    where = f"mjx, {physics or 'fast'} physics"
    for row in d.get("rows", ()):
        if row.get("where") == where and row.get("actions") == "mean":
            s = row["summary"]
            return float(s["return_mean"]), f"{d['policy']} with mean actions, {s['episodes']} episodes ({where}, {d['date']})"
    return None


def make_env(config: Config):
    """The env a config trains in: envs_mjx.make(config.env, **config.env_params)."""
    return envs_mjx.make(config.env, **dict(config.env_params))


def make_expert(env_name: str, key, num_episodes: int, demos_file: str | None = None,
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
        env = envs_mjx.make(env_name, **env_params(env_name, physics), **task_params or {})
        demos = load_demos(demos_file, env.observation_size, env.action_size)
        warn_physics_mismatch(demos_file, demos.metadata, physics, env_name)
    elif env_name in GOAL_TASKS:
        demos = collect_multigoal_demos(env_name, key, num_episodes, **(task_params or {}))
    elif "expert" in env_defaults(env_name):  # multigoal_ant: another task's expert, steered and turned
        demos = turned_ant_demos(key, num_episodes, physics, observation=(task_params or {}).get("observation", "paper"))
    else:
        demos = expert_demos(env_defaults(env_name)["source"], key, num_episodes, demo_actions=demo_actions,
                             keep_falls=keep_falls, physics=physics)
    bound = env_defaults(env_name)["demo_action_bound"] if action_bound is None else action_bound
    return bound_actions(jax.tree_util.tree_map(jnp.asarray, demos.transitions), bound), demos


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
    env = envs_mjx.make(env_name, **env_params(env_name, physics))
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
        raise ValueError(f"{path}: no expert policy for {source!r}; train one with "
                         f"`python -m experiments.expert --env {source}` (GPU recommended)")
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
              "(the first batch includes compilation)".ljust(STATUS_WIDTH), file=sys.stderr, flush=True)

    demos = collect_demos(env, act, actor_params, key, num_episodes, source,
                          # the env acted in, as built here (a goal expert's own goal was its training task's)
                          {**envs_mjx.params(source), **env_params(source, physics or "fast")},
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
    env = envs_mjx.make("multigoal_ant", observation="full", **env_params("multigoal_ant", physics))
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
    task = {**envs_mjx.params("multigoal_ant"), **env_params("multigoal_ant", physics), "observation": observation}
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


def make_seed_functions(config: Config, seeds: int, base_seed: int = 0, shard: str | None = None, devices=None,
                        env=None, method=None, keys=None, hp_axes=None):
    """(trainer, per-seed keys, jitted vmapped init, jitted vmapped run) for `seeds` seeds of `config`.

    shard: None (default: one device, as JAX places it), "seeds" (the [S] axis split over all local
    devices, or `devices`) or "envs" (each seed's env batch split over them, parameters
    replicated); see cairl_jax.sharding. seeds resp. config.num_envs must be divisible by the
    device count (ValueError naming the field otherwise). env: the built env (default
    make_env(config)). method: the `cairl_jax.methods.Method` to train (default: config.algo's).
    keys: the seeds' PRNG keys [S] (default: split(PRNGKey(base_seed), seeds)); hp_axes: see
    `sharding.jit_functions` (e.g. a sweep's lanes, each with its own value of one field).
    """
    env = make_env(config) if env is None else env
    trainer = make_trainer(config, env, resolve_method(config.algo) if method is None else method)
    keys = jax.random.split(jax.random.PRNGKey(base_seed), seeds) if keys is None else keys
    mesh = None if shard is None else sharding.mesh(devices)
    init, run = sharding.jit_functions(trainer, shard, mesh, seeds=seeds, num_envs=config.num_envs, hp_axes=hp_axes)
    return trainer, keys, init, run


def state_template(config: Config, hparams: HParams, expert, seeds: int, base_seed: int = 0):
    """The vmapped TrainState's shapes and dtypes (jax.eval_shape of init; nothing is computed)."""
    trainer, keys, init, _ = make_seed_functions(config, seeds, base_seed)
    return jax.eval_shape(init, keys, hparams.as_arrays(), expert)


# The name of `interruptibly`'s worker threads: `exit_status` looks for ones still running.
WORKER_THREAD = "cairl-jax-worker"
STATUS_WIDTH = 100  # a status line is padded to cover the progress line it replaces


def interruptibly(fn, *args, cancelled=None, status: str | None = None, stream=None):
    """fn(*args), run in a worker thread while this thread waits in short joins, raising
    KeyboardInterrupt as soon as `cancelled()` (e.g. set by a signal handler) is true. Python runs
    signal handlers only in the main thread between bytecodes, so without this a Ctrl-C during a
    compilation of minutes waits for it to end; abandoned work ends with its daemon thread (see
    `exit_status`). status: what the work is, shown on stderr (`stream`) with the seconds it has
    taken, from its second second on (each second on a terminal, every 10 s into a file), and once
    more when it ends."""
    box = {}

    def target():
        try:
            box["out"] = fn(*args)
        except BaseException as e:  # handed to the caller's thread
            box["error"] = e

    stream = sys.stderr if stream is None else stream
    every = 1.0 if getattr(stream, "isatty", lambda: False)() else 10.0  # a log file gets a line per 10 s
    worker = threading.Thread(target=target, daemon=True, name=WORKER_THREAD)
    start = shown = time.perf_counter()
    worker.start()
    while worker.is_alive():
        worker.join(0.1)
        if cancelled is not None and cancelled():
            raise KeyboardInterrupt
        now = time.perf_counter()
        if status is not None and now - shown >= (1.0 if shown == start else every):
            stream.write(f"\r{status}: {now - start:.0f} s".ljust(STATUS_WIDTH))
            stream.flush()
            shown = now
    if status is not None and shown > start:  # the line was shown: end it
        stream.write(f"\r{status}: done in {time.perf_counter() - start:.1f} s".ljust(STATUS_WIDTH) + "\n")
        stream.flush()
    if "error" in box:
        raise box["error"]
    return box["out"]


def exit_status(code: int) -> int:
    """A command's exit status, for `sys.exit(exit_status(main()))`. A command stopped by a signal
    (130, 143), or one whose interrupted `interruptibly` worker still runs, leaves with `os._exit`
    (output flushed, further signals ignored): finalising the interpreter while XLA still compiles or
    runs aborts it (exit 134, not `code`), and a second Ctrl-C in JAX's exit handlers prints a traceback."""
    interrupted = code in (128 + signal.SIGINT, 128 + signal.SIGTERM)
    if interrupted or any(t.name == WORKER_THREAD and t.is_alive() for t in threading.enumerate()):
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def command_status(main, argv=None) -> int:
    """main(argv)'s exit status, for a command's `sys.exit(command_status(main))`: a SIGINT or SIGTERM
    stops it at once with 130 or 143 and one line saying so, no traceback, whether it comes while
    making demos, compiling, training or evaluating, once or twice. `experiments.run` and `expert`
    train inside `rundir.RunDirectory`, whose own handlers stop after a chunk with a checkpoint; this
    one covers what comes before it (the set-up's checks compile too) and after."""
    received = []

    def on_signal(signum, frame):
        received.append(signum)
        if len(received) == 1:  # a second one while the first unwinds is only noted
            raise KeyboardInterrupt

    old = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        code = main(argv)
    except KeyboardInterrupt:
        signum = received[0] if received else signal.SIGINT
        print(f"\n{signal.Signals(signum).name}: stopped", file=sys.stderr, flush=True)
        code = 128 + int(signum)
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    return exit_status(code)


def train_seeds(config: Config, hparams: HParams, expert, seeds: int, base_seed: int = 0, chunk: int = 10,
                on_chunk=None, label: str = "", states=None, start: int = 0, after_chunk=None, after_init=None, functions=None,
                shard: str | None = None, progress_metric: str = "episode_length", cancelled=None):
    """Trains `seeds` seeds as one vmapped program, in jitted chunks of `chunk` iterations.

    on_chunk(first_iteration, metrics: dict of [S, chunk] numpy arrays) is called after each chunk.
    To continue a run, pass its `states` (leading [S] axis) and the iterations already `start`ed;
    chunks then run from `start` to config.num_iterations with the same boundaries as a run from 0
    (multiples of `chunk`, assuming `start` is one). after_init(states), if given, is called once
    with the initial states; after_chunk(done, states, metrics) after each chunk (after on_chunk) --
    a true return value stops training early. functions: make_seed_functions(config, seeds, base_seed)
    to reuse (and not recompile) across calls; build them with the same `shard`.
    shard: None | "seeds" | "envs", multi-device layout over all local devices (see
    make_seed_functions); given `states` are moved to it first. The default runs as before.
    progress_metric: the metric shown on the progress line. cancelled: () -> bool, polled while init
    and each chunk run (see `interruptibly`); when true, KeyboardInterrupt is raised at once.
    Returns (trainer, final states with a leading [S] axis, wall seconds).
    """
    if functions is None:  # (without shard=, as before, when there is none: tests patch make_seed_functions)
        functions = (make_seed_functions(config, seeds, base_seed) if shard is None
                     else make_seed_functions(config, seeds, base_seed, shard=shard))
    trainer, keys, init, run = functions
    hp = hparams.as_arrays()
    t0 = time.perf_counter()
    if states is None:
        states = interruptibly(init, keys, hp, expert, cancelled=cancelled, status=f"{label}: compiling and initialising")
        start = 0
    elif shard is not None:
        states = sharding.place(states, shard, sharding.mesh())
    if after_init is not None:
        after_init(states)
    progress = Progress(config.num_iterations, label, start=start)
    done = start
    while done < config.num_iterations:
        n = min(chunk, config.num_iterations - done)
        def chunk_on_host_metrics(states=states, n=n):  # the metrics come to the host; the state stays put
            new_states, metrics = run(states, hp, expert, n)
            return new_states, jax.device_get(metrics)

        first_chunk = done == start  # it compiles the train step first
        states, metrics = interruptibly(chunk_on_host_metrics, cancelled=cancelled,
                                        status=f"{label}: compiling the train step and its first {n} iterations"
                                        if first_chunk else None)
        if on_chunk is not None:
            on_chunk(done, metrics)
        done += n
        last = metrics[progress_metric][:, -1]
        last = last[np.isfinite(last)]
        progress.update(done, f"{progress_metric} {float(np.mean(last)):.1f}" if last.size else f"{progress_metric} -")
        if after_chunk is not None and after_chunk(done, states, metrics):
            break
    jax.block_until_ready(states)
    return trainer, states, time.perf_counter() - t0


def eval_actions(env_name: str) -> str:
    """How a task's runs are scored: the final policy's deterministic mean action on the MuJoCo tasks
    (the paper's scoring, and how the experts' reference returns are measured), sampled actions on the
    goal tasks, whose figures read which goals the stochastic policy reaches."""
    return "sample" if env_name in GOAL_TASKS + ("multigoal_ant",) else "mean"


def seed_evaluator(trainer, actions: str = "sample"):
    """evaluate(states, key, episodes) -> evaluation episodes for each seed of `states` (leading [S]
    axis), `actions` "sample" or "mean": dict of numpy arrays with a leading [S] axis. Compiled once
    per episode count."""
    run = jax.jit(jax.vmap(lambda state, key, episodes: trainer.evaluate(state, key, episodes, actions),
                           in_axes=(0, None, None)), static_argnums=2)
    return lambda states, key, episodes: jax.device_get(run(states, key, episodes))


def evaluate_seeds(trainer, states, key, episodes: int, actions: str = "sample"):
    """Evaluation episodes for each seed: dict of numpy arrays with a leading [S] axis."""
    return seed_evaluator(trainer, actions)(states, key, episodes)


NEAR_GOAL_RADII = 5.0  # "near a goal": within this many goal radii (5 m on multigoal_ant)


def closest_goal_distance(xy, goals) -> np.ndarray:
    """xy [L+1, E, 2] positions along each episode (frozen after its end), goals [G, 2] -> [E, G]:
    min_t ||xy[t, e] - goals[g]||, the closest each path came to each goal."""
    xy, goals = np.asarray(xy, np.float64), np.asarray(goals, np.float64)
    return np.sqrt(((xy[:, :, None, :] - goals[None, None]) ** 2).sum(-1)).min(axis=0)


def near_goal(distance, radius: float) -> np.ndarray:
    """distance [E, G] (`closest_goal_distance`) -> [E] int: the goal the path came nearest to, where it
    came within `radius` of it, else -1. Unlike ending at a goal, this does not hang on the env's
    goal radius: a path heading for a goal that misses its disc by a little still counts."""
    nearest = np.argmin(distance, axis=1)
    return np.where(distance[np.arange(len(distance)), nearest] <= radius, nearest, -1)


def near_summary(positions, goals, radius: float) -> dict:
    """positions [S, L+1, E, >=2] (each seed's evaluation paths, x, y first), goals [G, 2] -> the share
    of episodes passing within `radius` of each goal (`near_goal`), pooled and by seed."""
    near = np.stack([near_goal(closest_goal_distance(p[..., :2], goals), radius) for p in np.asarray(positions)])
    shares = lambda n: [float(np.mean(n == g)) for g in range(len(goals))]
    return {"near_radius": float(radius), "near_shares": shares(near), "seed_near_shares": [shares(n) for n in near]}


def multigoal_summary(lengths: np.ndarray, goals: np.ndarray, num_goals: int = mg.NUM_GOALS) -> dict:
    """lengths, goals: [S, E] (goal index per episode, -1 for none). Pooled episode-length mean/std,
    right-side ratio and its spread over seeds, success, and the share of episodes ending at each of
    the `num_goals` goals, in the tasks' goal order E, W, N, S, pooled and by seed (a seed that
    commits to one goal shows as a one-hot row, which the pooled shares cannot tell apart), and each
    seed's mean episode length (for readings that pool a few seeds)."""
    if np.max(goals, initial=-1) >= num_goals:
        raise ValueError(f"goal index {int(np.max(goals))} out of range for {num_goals} goals")
    pooled = episode_stats(lengths.reshape(-1), goals.reshape(-1).astype(np.int64))
    per_seed = [episode_stats(l, g.astype(np.int64))["right_ratio"] for l, g in zip(lengths, goals)]
    return {
        "episode_length_mean": float(pooled["episode_length_mean"]),
        "episode_length_std": float(pooled["episode_length_std"]),
        "right_ratio": float(pooled["right_ratio"]),
        "right_ratio_seed_std": float(np.std(per_seed)),
        "success": float(pooled["success"]),
        "goal_shares": [float(np.mean(goals == g)) for g in range(num_goals)],
        "seed_goal_shares": [[float(np.mean(seed == g)) for g in range(num_goals)] for seed in goals],
        "seed_episode_length_mean": [float(np.mean(seed)) for seed in lengths],
        "episodes": int(lengths.size),
    }


def mujoco_expert_summary(demos) -> dict:
    """The demos' own episode statistics (MuJoCo tasks), the reference for normalised returns."""
    return {"env": demos.env_name, "return_mean": float(np.mean(demos.episode_return)),
            "return_std": float(np.std(demos.episode_return)),
            "length_mean": float(np.mean(demos.episode_length)), "episodes": int(demos.episode_length.size)}


def mujoco_summary(returns: np.ndarray, lengths: np.ndarray, expert_return: float, x_position=None) -> dict:
    """returns, lengths (and x_position): [S, E]. Pooled return mean/std, the spread of the per-seed
    means, episode length, the return over the expert's, and the distance along +x where given."""
    ret, length = np.asarray(returns), np.asarray(lengths)
    out = {"return_mean": float(ret.mean()), "return_std": float(ret.std()),
           "return_seed_std": float(ret.mean(axis=1).std()), "length_mean": float(length.mean()),
           "normalized_return": float(ret.mean() / expert_return), "episodes": int(ret.size)}
    if x_position is not None:  # each episode starts near x = 0: the distance travelled, Fig. 5's measure
        out.update(distance_mean=float(np.mean(x_position)), distance_std=float(np.std(x_position)))
    return out


def config_dict(config: Config, hparams: HParams) -> dict:
    # None for a NaN (task_param: the env as built), so that the file is standard JSON
    return {"config": dataclasses.asdict(config), "hparams": {k: None if v is None else finite_or_none(v) for k, v in hparams._asdict().items()}}


def render_episode(env, act, key, png: str | None = None, gif: str | None = None, frames: int = 8) -> None:
    """One episode of MuJoCo task `env` acting with act(key, obs [o]) -> action [d]: `frames` frames
    spread over it, each labelled with its time step, to `png`; every 4th step to the animated `gif`.
    Needs an OpenGL backend (see `experiments.choose_gl_backend`)."""
    from envs_mjx import render  # mujoco rendering: only when a figure or video is drawn

    qpos = render.rollout_qpos(env, key, env.episode_length, act)
    moving = np.flatnonzero(np.any(np.diff(qpos, axis=0) != 0, axis=1))  # the state freezes once done
    qpos = qpos[: (moving[-1] + 2) if moving.size else 1]
    model = env.unwrapped.mj_model
    if png is not None:
        idx = np.linspace(0, len(qpos) - 1, min(frames, len(qpos))).round().astype(int)
        render.save_strip(render.render_frames(model, qpos[idx]), png, labels=[f"t = {i}" for i in idx])
    if gif is not None:
        render.save_gif(render.render_frames(model, qpos[::4]), gif, fps=round(1.0 / (4 * env.unwrapped.dt)))


def _writable_dir(path: str) -> bool:
    """Whether a file can be made in directory `path`: tried, not inferred from permission bits (root
    passes os.access everywhere, /proc included)."""
    try:
        os.rmdir(tempfile.mkdtemp(dir=path, prefix=".write-probe-"))
    except OSError:
        return False
    return True


def check_output_dir(parser, flag: str, path: str) -> None:
    """parser.error (exit 2) unless `path` is a directory, or can be made one, that we may write in."""
    if os.path.exists(path) and not os.path.isdir(path):
        parser.error(f"--{flag}: {path} exists and is not a directory")
    probe = os.path.abspath(path)
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe) or not _writable_dir(probe):
        parser.error(f"--{flag}: cannot create or write {path} ({probe} is not a writable directory)")


def check_output_file(parser, flag: str, path: str, make_parent: bool = False) -> None:
    """parser.error (exit 2) unless a file can be written at `path`: its directory exists and is
    writable, or, with `make_parent` (for a writer that makes it), can be made."""
    if os.path.isdir(path):
        parser.error(f"--{flag}: {path} is a directory")
    parent = os.path.dirname(os.path.abspath(path))
    probe = parent
    while make_parent and not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe) or not _writable_dir(probe):
        parser.error(f"--{flag}: cannot write {path} ({probe} is not a writable directory)")


def available_memory() -> tuple[int, str]:
    """(bytes, what): the default device's memory limit (GPU), or the machine's physical memory (CPU)."""
    device = jax.devices()[0]
    stats = device.memory_stats() if device.platform != "cpu" else None
    if stats and stats.get("bytes_limit"):
        return int(stats["bytes_limit"]), f"{device.device_kind} memory"
    return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"), "this machine's memory"


def gib(n: float) -> str:
    return f"{n / 2**30:,.1f} GiB"


def training_memory(config: Config, seeds: int) -> int:
    """A lower bound on the bytes one training run of `config` x `seeds` holds: the training state
    (shapes from jax.eval_shape, nothing computed) and four copies of a rollout's transitions (raw,
    normalised, the discriminators' rows, the PPO batch)."""
    env = make_env(config)
    o, d = env.observation_size, env.action_size
    dummy = Transition(*(jax.ShapeDtypeStruct((2,) + s, jnp.float32) for s in [(o,), (d,), (), (o,), (), (), ()]),
                       extras={})
    trainer = make_trainer(config, env, resolve_method(config.algo))
    init = jax.vmap(trainer.init, in_axes=(0, None, None))
    state = jax.eval_shape(init, jax.random.split(jax.random.PRNGKey(0), seeds), HParams().as_arrays(), dummy)
    state_bytes = sum(x.size * x.dtype.itemsize for x in jax.tree_util.tree_leaves(state))
    row_bytes = 4 * (2 * o + d + 5)
    return state_bytes + 4 * seeds * config.batch_size * row_bytes


def artifact_name(kind: str, seed_index, seeds: int) -> str:
    """File name of a run's `kind` ("policy" or "reward") artifact for one seed: `policy.npz` in a
    one-seed run, `policy_seed<i>.npz` in a run of several seeds (seed_index "<i>" gives that pattern)."""
    return f"{kind}.npz" if seeds == 1 else f"{kind}_seed{seed_index}.npz"


def run_artifacts(run_dir: str, kind: str) -> list:
    """Paths of a finished run directory's `kind` artifacts, one per seed (from its config.json).
    Raises ValueError naming the directory or file when it is not a run or a file is missing."""
    path = os.path.join(run_dir, "config.json")
    if not os.path.isfile(path):
        raise ValueError(f"{run_dir}: not a run directory (no config.json)")
    with open(path) as f:
        seeds = int(json.load(f).get("seeds", 1))
    paths = [os.path.join(run_dir, artifact_name(kind, i, seeds)) for i in range(seeds)]
    missing = [p for p in paths if not os.path.isfile(p)]
    if missing:
        raise ValueError(f"{missing[0]}: no such file; runs write it since artifacts were added "
                         f"(a bc run has no reward file)")
    return paths


def write_atomic(path: str, text: str) -> None:
    """Write `text` to `path` through a temporary file and a rename, so a reader never sees half a file."""
    tmp = f"{path}.{os.getpid()}.tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def strict_json(obj):
    """`obj` with every NaN / Infinity (Python or numpy float) replaced by None, numpy scalars and
    arrays by Python values: what strict JSON parsers accept (null marks a value that was not finite)."""
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict_json(obj.tolist())
    if isinstance(obj, (float, np.floating)):
        return finite_or_none(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(path: str, obj) -> None:
    """`obj` as strict JSON (`strict_json`: no NaN or Infinity), written atomically."""
    write_atomic(path, json.dumps(strict_json(obj), indent=2, allow_nan=False))


def finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None
