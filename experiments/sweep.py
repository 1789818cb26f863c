"""Seed x hyperparameter sweeps: for each method, one `experiments.run` whose lanes are every
(grid value, seed) pair of a single `jax.vmap`ped training program.

    python -m experiments.sweep --env multigoal --algo cairl --seeds 32
    python -m experiments.sweep --env multigoal_asym --algo cairl,airl --seeds 5 --grid alpha=0.1,1,10
    python -m experiments.sweep --env multigoal --seeds 32 --shard seeds   # lanes over all local devices
    python -m experiments.sweep --env slope_hopper --algo cairl_softplus --seeds 5 --grid theta=1,5,10,15

Each method's lanes are `experiments.run(RunSpec(..., grid=...))` (`python -m experiments.run --grid`
is the same for one method): they train at the task's run defaults (envs, unroll, iterations) unless a
flag says otherwise, and each leaves a run directory (--out/<sweep name>-<algo>: eval.json with a
summary per grid value, each lane's policy and reward, report.md). A grid over a task parameter
(theta, k) trains each lane in its own tilted / crippled env, still one compiled program: the env
takes the value as data (`envs_mjx` `with_task_param`). Prints a line per grid value (goal tasks:
episode length, right-side ratio, success; MuJoCo tasks: return, per-seed returns, episode length,
normalised return, distance) and writes --json if given.
"""
from __future__ import annotations

import argparse
import datetime
import signal
import sys
import time

import jax

import envs_mjx
from cairl_jax import console, multiseed, outputs, report, tasks
from cairl_jax.config import Config
from cairl_jax.methods import METHODS, resolve_adversarial
from cairl_jax.train import check_method
from experiments import common, flags
from experiments.run import RunFailed, run
from experiments.spec import RunSpec


def _resolve_methods(p, names) -> dict:
    """{name: Method} for --algo's names (`methods.resolve_adversarial`); exits 2 naming --algo otherwise."""
    try:
        return {a: resolve_adversarial(a) for a in names}
    except ValueError as e:
        p.error(f"--algo: {e}")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.sweep", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="multigoal", help=f"task; one of {', '.join(tasks.ENV_DEFAULTS)} (default multigoal)")
    p.add_argument("--algo", default="cairl", help=f"comma-separated methods from: {', '.join(a for a in METHODS if a != 'bc')}, "
                   "or package.module:name of a cairl_jax.methods.Method (as experiments.run takes) (default cairl)")
    flags.add(p, "seeds", 4, what="seeds per grid value, all lanes one vmapped program")
    flags.add(p, "grid", None, "none: seeds only")
    flags.add(p, "iterations", None, "per env, as experiments.run")
    flags.add(p, "num_envs", None, "per env, as experiments.run", what="parallel envs per lane")
    flags.add(p, "unroll_length", None, "per env, as experiments.run")
    flags.add(p, "chunk", 10)
    flags.add(p, "eval_episodes", 200, what="evaluation episodes per lane")
    flags.add(p, "physics", None, "fast; the demos are generated under it too")
    common.add_training_flags(p)
    p.add_argument("--json", default=None, help="write the results to this JSON file (default: print only)")
    flags.add(p, "shard", "none")
    flags.add(p, "out", "runs")
    p.add_argument("--name", default=None, help="the sweep's name: each method's run directory is --out/NAME-<algo> "
                   "(default sweep-<env>-<timestamp>)")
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
    flags.check(p, args, ("seeds", "eval_episodes", "iterations", "num_envs", "unroll_length", "chunk",
                          *tasks.UPDATE_SHAPE))
    grid = common.parse_grid(p, args)
    if grid.field == common.DEMOS_FIELD:
        p.error("--grid demos=...: a sweep's methods share one demo set; vary the demos with "
                "python -m experiments.run --grid demos=...")
    args.field, args.label, args.values = grid.hparam, grid.field, list(grid.values) or [None]
    common.check_output_dir(p, "out", args.out)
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


def _lanes(args):
    """(hparams, their vmap axes, keys) of the lanes: every (grid value, seed) pair, value-major, as
    `experiments.run --grid` trains them (`multiseed.lanes`)."""
    return multiseed.lanes(tasks.default_hparams(args.env), args.seeds, 0, args.field,
                           args.values if args.field else ())


def _spec(args, algo: str, name: str) -> RunSpec:
    """The run of one method's lanes."""
    shape = {f: getattr(args, f) for f in (*flags.CONFIG_FLAGS, *tasks.UPDATE_SHAPE)}
    return RunSpec(env=args.env, algo=algo, seeds=args.seeds, iterations=args.iterations, num_envs=args.num_envs,
                   unroll_length=args.unroll_length, chunk=args.chunk, eval_episodes=args.eval_episodes,
                   physics=args.physics, theta=args.theta, k=args.k, grid=args.grid or None, shard=args.shard,
                   env_param=tuple(args.env_param) if args.env_param else None, out=args.out, name=name,
                   no_plots=True, **shape)


def _rows(evaluation: dict) -> list:
    """The sweep's rows of a run: eval.json's one per grid value, or its pooled summary as one row."""
    if "grid" in evaluation:
        return evaluation["grid"]
    row = {"value": None, **evaluation["summary"]}
    if "return_mean" in row:
        row["seed_returns"] = [s["return_mean"] for s in evaluation["per_seed"]]
    return [row]


def main(argv=None) -> int:
    args = parse(argv)
    name = args.name or f"sweep-{args.env}-{time.strftime('%Y%m%d-%H%M%S')}"
    out = {"env": args.env, "iterations": args.iterations, "num_envs": args.num_envs, "unroll_length": args.unroll_length,
           "seeds": args.seeds, "field": args.label, "physics": args.physics, "env_params": args.task_params,
           **common.ppo_config_fields(args, args.env), "values": args.values, "results": {}}
    goal_task = args.env in tasks.GOAL_TASKS
    for algo in args.algo:
        try:
            result = run(_spec(args, algo, f"{name}-{algo.replace(':', '.')}"))
        except RunFailed as e:
            if e.code in (128 + signal.SIGINT, 128 + signal.SIGTERM):
                print(f"{signal.Signals(e.code - 128).name}: stopped; {algo}'s lanes are kept in {e.run_dir} "
                      f"(python -m experiments.run --resume {e.run_dir})", file=sys.stderr)
            return e.code
        out["expert"] = result.evaluation["expert"]
        rows = _rows(result.evaluation)
        for row in rows:
            where = f"{args.label}={row['value']:g}" if args.field else "-"
            print(f"{algo:15s} {where:14s} {report.grid_row_text(row, goal_task)}", flush=True)
        lanes = len(result.evaluation["per_seed"])
        out["results"][algo] = {"rows": rows, "wall_s_incl_compile": result.evaluation["train_seconds"],
                                "lanes": lanes}
        out.setdefault("run_dirs", {})[algo] = result.run_dir
        print(f"{algo}: {lanes} lanes x {args.iterations} iterations in {result.evaluation['train_seconds']:.1f} s "
              "(compile included)", flush=True)
    out["meta"] = {"date": datetime.date.today().isoformat(), "jax": jax.__version__,
                   "device": jax.devices()[0].device_kind, "shard": args.shard,
                   "devices_used": 1 if args.shard == "none" else jax.local_device_count(),
                   "command": "python -m experiments.sweep " + " ".join(sys.argv[1:] if argv is None else argv)}
    if args.json:
        outputs.write_json(args.json, out)
    return 0


if __name__ == "__main__":
    sys.exit(console.command_status(main))
