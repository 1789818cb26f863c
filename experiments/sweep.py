"""Seed x hyperparameter sweeps as one vmapped program per method.

    python -m experiments.sweep --env multigoal --algo cairl --seeds 32
    python -m experiments.sweep --env multigoal_asym --algo cairl,airl --seeds 5 --grid alpha=0.1,1,10
    python -m experiments.sweep --env multigoal --seeds 32 --shard seeds   # lanes over all local devices
    python -m experiments.sweep --env slope_hopper --algo cairl_softplus --seeds 5 --grid theta=1,5,10,15

Every (seed, grid value) pair is one lane of a single `jax.vmap`ped training program; each lane
trains at the task's `experiments.run` defaults (envs, unroll, iterations) unless a flag says
otherwise. A grid over a task parameter (theta, k) trains each lane in its own tilted / crippled
env, still one compiled program: the env takes the value as data (`envs_mjx` `with_task_param`).
Prints a line per grid value (goal tasks: episode length, right-side ratio, success; MuJoCo tasks: return,
per-seed returns, episode length, normalised return, distance) and writes --json if given.
"""
from __future__ import annotations

import argparse
import datetime
import sys

import jax
import jax.numpy as jnp
import numpy as np

import envs_mjx
from cairl_jax import evaluation, experts, multiseed, outputs, sharding, tasks
from cairl_jax.config import Config, HParams
from cairl_jax.methods import METHODS, resolve
from cairl_jax.train import check_method
from experiments import common, flags


# Task parameters a grid may vary as data, one value per lane in one program (HParams.task_param).
TASK_FIELDS = ("theta", "k")
SWEEPABLE = tuple(f for f in HParams._fields if f != "task_param") + TASK_FIELDS


def _resolve_methods(p, names) -> dict:
    """{name: Method} for --algo's names, shipped or package.module:name; exits 2 naming --algo otherwise."""
    methods = {}
    for a in names:
        try:
            methods[a] = resolve(a)
        except ValueError as e:
            p.error(f"--algo: {e}")
        if methods[a].estimator is None:  # behavioural cloning: no PPO loop to sweep
            p.error(f"--algo: {a!r} learns no reward (behavioural cloning), so it has no sweep; "
                    f"valid: {', '.join(m for m in METHODS if m != 'bc')}")
    return methods


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.sweep", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="multigoal", help=f"task; one of {', '.join(tasks.ENV_DEFAULTS)} (default multigoal)")
    p.add_argument("--algo", default="cairl", help=f"comma-separated methods from: {', '.join(a for a in METHODS if a != 'bc')}, "
                   "or package.module:name of a cairl_jax.methods.Method (as experiments.run takes) (default cairl)")
    flags.add(p, "seeds", 4, what="seeds per grid value, all lanes one vmapped program")
    p.add_argument("--grid", default=None,
                   help="one float hyperparameter and its values, e.g. alpha=0.1,1,10, or a task parameter (theta on "
                        "slope_hopper / slope_walker2d, k on crippled_ant), each lane in its own env of one program; "
                        f"fields: {', '.join(SWEEPABLE)} (default none: seeds only)")
    flags.add(p, "iterations", None, "per env, as experiments.run")
    flags.add(p, "num_envs", None, "per env, as experiments.run", what="parallel envs per lane")
    flags.add(p, "unroll_length", None, "per env, as experiments.run")
    flags.add(p, "chunk", 10)
    flags.add(p, "eval_episodes", 200, what="evaluation episodes per lane")
    flags.add(p, "physics", None, "fast; the demos are generated under it too")
    common.add_training_flags(p)
    p.add_argument("--json", default=None, help="write the results to this JSON file (default: print only)")
    p.add_argument("--shard", choices=("none", "seeds", "envs"), default="none",
                   help="run over all local devices: 'seeds' splits the lanes (seeds x grid values) over them, "
                        "'envs' each lane's env batch (parameters replicated); the count must divide evenly. "
                        "Same results as one device up to reduction order (default none)")
    return p


def parse(argv=None):
    p = build_parser()
    args = p.parse_args(argv)
    if args.env not in tasks.ENV_DEFAULTS:
        p.error(f"--env: unknown {args.env!r}; valid: {', '.join(tasks.ENV_DEFAULTS)}")
    args.algo = [a.strip() for a in args.algo.split(",") if a.strip()]
    args.methods = _resolve_methods(p, args.algo)
    common.check_physics_flag(p, args.physics, args.env)
    args.task_params = common.task_params(p, args)
    if args.json is not None:  # before training, not after it
        common.check_output_file(p, "json", args.json)
    defaults = tasks.env_defaults(args.env)
    for flag in ("iterations", "num_envs", "unroll_length"):
        if getattr(args, flag) is None:
            setattr(args, flag, defaults[flag])
    shape = [f for f in tasks.UPDATE_SHAPE if getattr(args, f) is not None]
    for flag in ("seeds", "eval_episodes", "iterations", "num_envs", "unroll_length", "chunk", *shape):
        if getattr(args, flag) < 1:
            p.error(f"--{flag.replace('_', '-')} must be >= 1, got {getattr(args, flag)}")
    args.field, args.values, args.label = None, [None], None
    if args.grid:
        field, _, vals = args.grid.partition("=")
        if field not in SWEEPABLE:
            p.error(f"--grid: unknown field {field!r}; valid: {', '.join(SWEEPABLE)}")
        try:
            args.values = [float(v) for v in vals.split(",")]
        except ValueError:
            p.error(f"--grid: values must be comma-separated floats, got {vals!r}")
        if not args.values or any(not (0 <= v < float("inf")) for v in args.values):
            p.error(f"--grid: need at least one value, each finite and non-negative, got {vals!r}")
        args.field, args.label = field, field
        if field in TASK_FIELDS:
            _check_task_grid(p, args, field)
            args.field = "task_param"
    _check_methods(p, args)
    return args


def _check_methods(p, args) -> None:
    """Each method's shapes, before anything compiles (`check_method`); exit 2 naming it otherwise."""
    env = envs_mjx.make(args.env, **envs_mjx.physics_params(args.env, args.physics))
    for name, method in args.methods.items():
        try:
            check_method(Config(env=args.env, algo=name, **common.ppo_config_fields(args, args.env)), env, method)
        except ValueError as e:
            p.error(f"--algo: {e}")


def _check_task_grid(p, args, field) -> None:
    """--grid theta=... / k=...: the env has that parameter, each value is valid for it, --theta /
    --k is not also given; exits 2 naming the flag otherwise."""
    built = envs_mjx.make(args.env, **{**envs_mjx.physics_params(args.env, args.physics), **args.task_params})
    if built.task_param_name != field:
        has = {"theta": "slope_hopper, slope_walker2d", "k": "crippled_ant"}[field]
        p.error(f"--grid: {args.env} has no task parameter {field!r} to vary (it has: {built.task_param_name}); "
                f"{field} belongs to {has}")
    if getattr(args, field, None) is not None:
        p.error(f"--grid {field}=... and --{field} exclude each other (the grid sets {field} per lane)")
    for v in args.values:
        try:
            envs_mjx.make(args.env, **{field: v})
        except ValueError as e:
            p.error(f"--grid {field}={v:g}: {e}")


def _lanes(args):
    """(hparams, their vmap axes, keys) of the lanes: every (grid value, seed) pair, value-major; the
    seeds' keys are the same for every value."""
    base = tasks.default_hparams(args.env)
    keys = jnp.tile(jax.random.split(jax.random.PRNGKey(0), args.seeds), (len(args.values), 1))
    if not args.field:
        return base.as_arrays(), None, keys
    vals = jnp.repeat(jnp.asarray(args.values, jnp.float32), args.seeds)
    axes = HParams(*[0 if f == args.field else None for f in HParams._fields])
    return base.as_arrays()._replace(**{args.field: vals}), axes, keys


def _expert_summary(args, demos):
    """(the expert's summary, the return a MuJoCo lane is normalised by): the expert's own mean-action
    return where it was evaluated, as experiments.run does, else the demos'; NaN for a transfer task,
    whose reward is its own; None on goal tasks."""
    if args.env in tasks.GOAL_TASKS:
        return evaluation.multigoal_summary(demos.episode_length[None], demos.episode_goal[None]), None
    summary = evaluation.mujoco_expert_summary(demos)
    if tasks.env_defaults(args.env)["source"] != args.env:
        summary["reference_return"], summary["reference"] = None, "none (a transfer task's own reward)"
        return summary, float("nan")
    summary["reference_return"], summary["reference"] = (
        common.expert_reference_return(args.env, args.physics) or (summary["return_mean"], "the demos' mean return"))
    return summary, summary["reference_return"]


def _summary_row(ev, sl, goal_task, reference):
    """(JSON row, printed text) of the lanes `sl` of an evaluation."""
    if goal_task:
        s = evaluation.multigoal_summary(np.asarray(ev["length"][sl]), np.asarray(ev["goal_index"][sl]))
        return s, (f"len {s['episode_length_mean']:7.2f} ± {s['episode_length_std']:6.2f}  right "
                   f"{s['right_ratio']:.3f} ± {s['right_ratio_seed_std']:.3f}  success {s['success']:.3f}  "
                   f"goals {' '.join(f'{g:.2f}' for g in s['goal_shares'])}  by seed "
                   + " ".join("/".join(f"{g:.2f}" for g in seed) for seed in s["seed_goal_shares"]))
    x = np.asarray(ev["x_position"][sl]) if "x_position" in ev else None
    s = evaluation.mujoco_summary(np.asarray(ev["return"][sl]), np.asarray(ev["length"][sl]), reference, x)
    s["seed_returns"] = [float(r) for r in np.asarray(ev["return"][sl]).mean(axis=1)]
    normalised = (f"normalised {s['normalized_return']:.3f}" if np.isfinite(s["normalized_return"])
                  else "not normalised (no expert return in this task)")
    return s, (f"return {s['return_mean']:8.1f} ± {s['return_std']:6.1f}  seeds "
               f"{' '.join(f'{r:.1f}' for r in s['seed_returns'])}  len {s['length_mean']:6.1f}  "
               f"{normalised}" + (f"  distance {s['distance_mean']:.2f}" if x is not None else ""))


def main(argv=None) -> int:
    args = parse(argv)
    defaults = tasks.env_defaults(args.env)
    expert, demos = experts.task_demos(args.env, jax.random.PRNGKey(10_000), defaults["demos"], physics=args.physics,
                                       task_params=args.task_params)
    lanes = len(args.values) * args.seeds
    hp, axes, keys = _lanes(args)
    goal_task = args.env in tasks.GOAL_TASKS
    expert_summary, reference = _expert_summary(args, demos)
    out = {"env": args.env, "iterations": args.iterations, "num_envs": args.num_envs, "unroll_length": args.unroll_length,
           "seeds": args.seeds, "field": args.label, "physics": args.physics, "env_params": args.task_params,
           **common.ppo_config_fields(args, args.env),
           "values": args.values, "expert": expert_summary, "results": {}}
    shard = None if args.shard == "none" else args.shard
    mesh = None
    if shard is not None:
        mesh = sharding.mesh()
        try:
            sharding.check_divisible(shard, mesh, seeds=lanes, num_envs=args.num_envs)
        except ValueError as e:
            print(f"error: --shard {shard}: {e} (here seeds = lanes = --seeds x grid values)", file=sys.stderr)
            return 2
    for algo in args.algo:
        config = Config(env=args.env, algo=algo, num_iterations=args.iterations, policy=defaults["policy"],
                        num_envs=args.num_envs, unroll_length=args.unroll_length, **common.ppo_config_fields(args, args.env),
                        env_params=tuple({**envs_mjx.physics_params(args.env, args.physics), **args.task_params}.items()),
                        vary_task_param=args.field == "task_param")
        # the training loop of experiments.run: jitted chunks of --chunk iterations with a progress line
        # (the trainer's state carries its keys, so the result is that of one call)
        functions = multiseed.make_seed_functions(config, lanes, shard=shard, method=args.methods[algo], keys=keys,
                                               hp_axes=axes)
        trainer = functions[0]
        _, states, wall = multiseed.train_seeds(config, hp, expert, lanes, chunk=args.chunk,
                                             label=f"{args.env}/{algo} {lanes} lanes", functions=functions)
        ev = multiseed.evaluate_seeds(trainer, states, jax.random.PRNGKey(20_000), args.eval_episodes,
                                   tasks.eval_actions(args.env))
        rows = []
        for i, v in enumerate(args.values):
            sl = slice(i * args.seeds, (i + 1) * args.seeds)
            row, text = _summary_row(ev, sl, goal_task, reference)
            rows.append({"value": v, **row})
            print(f"{algo:15s} {f'{args.label}={v:g}' if args.field else '-':14s} {text}", flush=True)
        out["results"][algo] = {"rows": rows, "wall_s_incl_compile": wall, "lanes": lanes}
        print(f"{algo}: {lanes} lanes x {args.iterations} iterations in {wall:.1f} s (compile included)", flush=True)
    out["meta"] = {"date": datetime.date.today().isoformat(), "jax": jax.__version__,
                   "device": jax.devices()[0].device_kind, "shard": args.shard,
                   "devices_used": 1 if shard is None else sharding.num_devices(mesh), "command": "python -m experiments.sweep " + " ".join(sys.argv[1:])}
    if args.json:
        outputs.write_json(args.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(common.command_status(main))
