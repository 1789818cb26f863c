"""Shared by the CLI commands: the task flags' parsing and help (the defaults are `cairl_jax.tasks`'),
the experts' reference returns, exit statuses and output checks."""
from __future__ import annotations

import argparse
import json
import os
import tempfile
from typing import NamedTuple

import envs_mjx
from cairl_jax import grid_runs, tasks
from cairl_jax.config import HParams
from cairl_jax.methods import METHODS
from experiments import flags


def check_physics_flag(parser, physics: str | None, env_name: str | None = None) -> None:
    """parser.error (exit 2) for a --physics that is no preset, or one given for a goal task."""
    if physics is not None and physics not in envs_mjx.PHYSICS_PRESETS:
        parser.error(f"--physics: unknown preset {physics!r}; valid choices: {', '.join(envs_mjx.PHYSICS_PRESETS)}")
    if physics is not None and env_name in tasks.GOAL_TASKS:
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


# The transfer tasks' parameters (flags of their own), and what --grid may vary: an HParams float or
# one of them (its value as data, HParams.task_param).
TASK_FIELDS = ("theta", "k")
# --grid demos=4,100: each lane learns from its own number of expert episodes (`demos.lane_transitions`).
DEMOS_FIELD = grid_runs.DEMOS
GRID_FIELDS = tuple(f for f in HParams._fields if f != "task_param") + TASK_FIELDS + (DEMOS_FIELD,)


def task_params(parser, args) -> dict:
    """The task parameters `add_training_flags`' flags give for args.env (--theta, --k, then each
    --env-param), checked by building the env once; parser.error (exit 2) naming the flag otherwise."""
    params = {}
    for name in TASK_FIELDS:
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


class Grid(NamedTuple):
    """--grid FIELD=V1,V2,...: `field` as written, `hparam` the HParams field it sets ("task_param" for
    theta / k; None for demos, whose lanes differ in their expert batch), `values` in order. The empty
    grid (no --grid) has field None and no values."""

    field: str | None = None
    hparam: str | None = None
    values: tuple = ()

    def lanes(self, seeds: int) -> int:
        return seeds * max(len(self.values), 1)


def parse_grid(parser, args) -> Grid:
    """args.grid as a `Grid` for args.env (task parameters built once per value, args.task_params and
    args.physics read); parser.error (exit 2) naming --grid otherwise."""
    if not args.grid:
        return Grid()
    field, _, text = args.grid.partition("=")
    if field not in GRID_FIELDS:
        parser.error(f"--grid: unknown field {field!r}; valid: {', '.join(GRID_FIELDS)}")
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        parser.error(f"--grid: values must be comma-separated floats, got {text!r}")
    if not values or any(not (0 <= v < float("inf")) for v in values):
        parser.error(f"--grid: need at least one value, each finite and non-negative, got {text!r}")
    if field == DEMOS_FIELD:
        if any(v < 1 or v != int(v) for v in values) or len(set(values)) != len(values):
            parser.error(f"--grid demos=...: numbers of expert episodes, distinct whole numbers >= 1, got {text!r}")
        return Grid(field, None, tuple(int(v) for v in values))
    if field not in TASK_FIELDS:
        return Grid(field, field, values)
    built = envs_mjx.make(args.env, **{**envs_mjx.physics_params(args.env, args.physics), **args.task_params})
    if built.task_param_name != field:
        has = {"theta": "slope_hopper, slope_walker2d", "k": "crippled_ant"}[field]
        parser.error(f"--grid: {args.env} has no task parameter {field!r} to vary (it has: {built.task_param_name}); "
                     f"{field} belongs to {has}")
    if getattr(args, field, None) is not None:
        parser.error(f"--grid {field}=... and --{field} exclude each other (the grid sets {field} per lane)")
    for v in values:
        try:
            envs_mjx.make(args.env, **{field: v})
        except ValueError as e:
            parser.error(f"--grid {field}={v:g}: {e}")
    return Grid(field, "task_param", values)


def add_training_flags(parser, transfer_params: bool = True) -> None:
    """The task parameters and the PPO / CAIRL-target choices of `Config` shared by run, sweep and
    table2: --theta and --k (unless not `transfer_params`), --env-param, --advantage-norm,
    --value-clip, --target-potential, --timeouts-as-terminals, --obs-norm, --obs-norm-stats, --bc-warm-start, --lr-decay,
    --reward-norm, --policy-std, --ppo-target-kl, --ppo-adam, and the
    update's shape (tasks.UPDATE_SHAPE: --ppo-epochs, --ppo-minibatches, --disc-steps, --disc-minibatch,
    --disc-rollouts; default None, the task's: `ppo_config_fields`)."""
    if transfer_params:
        flags.add(parser, "theta", None, "5")
        flags.add(parser, "k", None, "0.5")
    for name in flags.CONFIG_FLAGS:
        flags.add(parser, name, flags.config_default(name))
    for field in tasks.UPDATE_SHAPE:
        flags.add(parser, field, None, "per task, " + task_default_text(field))
    flags.add(parser, "env_param", None, "none")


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
    (tasks.UPDATE_SHAPE) where a flag was not given is task `env`'s default."""
    defaults = tasks.env_defaults(env)
    shape = {f: defaults[f] if getattr(args, f, None) is None else getattr(args, f) for f in tasks.UPDATE_SHAPE}
    return {**shape, **{name: getattr(args, name) for name in flags.CONFIG_FLAGS}}


def task_default_text(field: str) -> str:
    """The per-task defaults of a tasks.ENV_DEFAULTS field for --help, grouped by value: "64: multigoal, hopper; 512: ant"."""
    groups = {}
    for env, d in tasks.ENV_DEFAULTS.items():
        groups.setdefault(d[field], []).append(env)
    if len(groups) == 1:
        return str(next(iter(groups)))
    return "; ".join(f"{v}: {', '.join(envs)}" for v, envs in groups.items())


def method_default_text(field: str) -> str:
    """The default of an `HParams` field for --help where a method has its own (`Method.hparams`):
    "1e-4 (Table 3); 1: gail, fairl"."""
    groups = {}
    for name, method in METHODS.items():
        if field in dict(method.hparams):
            groups.setdefault(dict(method.hparams)[field], []).append(name)
    shared = f"{HParams._field_defaults[field]:g} (Table 3)"
    return "; ".join([shared] + [f"{v:g}: {', '.join(names)}" for v, names in groups.items()])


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


