"""Shared by the CLI commands: per-task defaults, the shared flags' parsing, the demos of a task, exit statuses
and output checks."""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import sys
import tempfile
import threading

import jax
import jax.numpy as jnp

import envs_mjx
from cairl_jax import console, experts, outputs
from cairl_jax.config import Config, HParams
from cairl_jax.demos import bound_actions, collect_multigoal_demos, load_demos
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


def env_defaults(env: str) -> dict:
    if env not in ENV_DEFAULTS:
        raise ValueError(f"unknown env {env!r}; valid: {', '.join(ENV_DEFAULTS)}")
    return ENV_DEFAULTS[env]


def default_hparams(env: str, **overrides) -> HParams:
    """The task's float hyperparameters: Table 3's alpha and our activation_coef, the rest HParams' defaults."""
    d = env_defaults(env)
    return HParams(**{"alpha": d["alpha"], "activation_coef": d["activation_coef"], **overrides})


def check_physics_flag(parser, physics: str | None, env_name: str | None = None) -> None:
    """parser.error (exit 2) for a --physics that is no preset, or one given for a goal task."""
    if physics is not None and physics not in envs_mjx.PHYSICS_PRESETS:
        parser.error(f"--physics: unknown preset {physics!r}; valid choices: {', '.join(envs_mjx.PHYSICS_PRESETS)}")
    if physics is not None and env_name in GOAL_TASKS:
        parser.error(f"--physics: {env_name} is a point-mass task with no physics presets (they are for the MuJoCo tasks)")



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
        env = envs_mjx.make(env_name, **envs_mjx.physics_params(env_name, physics), **task_params or {})
        demos = load_demos(demos_file, env.observation_size, env.action_size)
        experts.warn_physics_mismatch(demos_file, demos.metadata, physics, env_name)
    elif env_name in GOAL_TASKS:
        demos = collect_multigoal_demos(env_name, key, num_episodes, **(task_params or {}))
    elif "expert" in env_defaults(env_name):  # multigoal_ant: another task's expert, steered and turned
        demos = experts.turned_ant_demos(key, num_episodes, physics, observation=(task_params or {}).get("observation", "paper"))
    else:
        demos = experts.expert_demos(env_defaults(env_name)["source"], key, num_episodes, demo_actions=demo_actions,
                             keep_falls=keep_falls, physics=physics)
    bound = env_defaults(env_name)["demo_action_bound"] if action_bound is None else action_bound
    return bound_actions(jax.tree_util.tree_map(jnp.asarray, demos.transitions), bound), demos


def exit_status(code: int) -> int:
    """A command's exit status, for `sys.exit(exit_status(main()))`. A command stopped by a signal
    (130, 143), or one whose interrupted `interruptibly` worker still runs, leaves with `os._exit`
    (output flushed, further signals ignored): finalising the interpreter while XLA still compiles or
    runs aborts it (exit 134, not `code`), and a second Ctrl-C in JAX's exit handlers prints a traceback."""
    interrupted = code in (128 + signal.SIGINT, 128 + signal.SIGTERM)
    if interrupted or any(t.name == console.WORKER_THREAD and t.is_alive() for t in threading.enumerate()):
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


def eval_actions(env_name: str) -> str:
    """How a task's runs are scored: the final policy's deterministic mean action on the MuJoCo tasks
    (the paper's scoring, and how the experts' reference returns are measured), sampled actions on the
    goal tasks, whose figures read which goals the stochastic policy reaches."""
    return "sample" if env_name in GOAL_TASKS + ("multigoal_ant",) else "mean"


def config_dict(config: Config, hparams: HParams) -> dict:
    # None for a NaN (task_param: the env as built), so that the file is standard JSON
    return {"config": dataclasses.asdict(config), "hparams": {k: None if v is None else outputs.finite_or_none(v) for k, v in hparams._asdict().items()}}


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


