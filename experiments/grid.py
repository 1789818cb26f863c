"""A grid of `experiments.run` calls at one budget, and what the result tables share.

`run_cells` runs each cell (its seeds one vmapped program) one after the other and reads back
its eval.json and learning curve; `experiments.transfer` (Fig. 5) and `experiments.table4`
(Table 4) are grids of (env, algo[, demos]) cells.
"""
from __future__ import annotations

import datetime
import os
import platform
import sys

import jax

from cairl_jax.methods import METHODS
from cairl_jax import evaluation, experts, outputs, tasks
from experiments import common, flags, run
from experiments.spec import RunSpec

# The oracle cell: PPO on the task's own reward (which no imitation method sees) at the grid's budget
# and PPO settings, the reward scaled by 0.1 as the shipped experts were trained (experiments.expert).
ORACLE = "oracle"
ORACLE_METHOD = (("algo", "cairl_jax.methods:ENV_REWARD"), ("alpha", 0.1))

# Flags of a grid command passed through unchanged to every run when given.
PASSED_FLAGS = ("iterations", "num_envs", "unroll_length", *tasks.UPDATE_SHAPE, "demo_action_bound", "activation_coef",
                "physics", "demo_actions", "keep_falls")


def add_flags(p, *, envs, envs_default: str, algos_default: str, seeds_default: int) -> None:
    """The flags every grid command has: envs and methods, seeds, the budget, outputs."""
    p.add_argument("--envs", default=envs_default,
                   help=f"comma-separated tasks, of {', '.join(envs)} (default {envs_default})")
    p.add_argument("--algos", default=algos_default,
                   help=f"comma-separated methods (default {algos_default}); of {', '.join(METHODS)}, or "
                        f"'{ORACLE}' (PPO on the task's true reward, same budget: the reference a method should reach)")
    flags.add(p, "seeds", seeds_default, what="seeds per run, one vmapped program")
    flags.add(p, "seed", 0, what="base random seed of every run (experiments.run --seed); another value gives other seeds")
    flags.add(p, "iterations", None, "the env's, see README", what="iterations per run")
    flags.add(p, "num_envs", None, "the env's")
    flags.add(p, "unroll_length", None, "the env's")
    for field in tasks.UPDATE_SHAPE:
        flags.add(p, field, None, "per task, " + common.task_default_text(field))
    passed = "passed to every run: "
    flags.add(p, "demo_action_bound", None, "the run's, 0.97 on MuJoCo tasks", what=passed + flags.SPECS["demo_action_bound"][1])
    flags.add(p, "activation_coef", None, "the run's, 1e-4 on MuJoCo tasks", what=passed + flags.SPECS["activation_coef"][1])
    flags.add(p, "physics", None, "the run's, fast")
    flags.add(p, "demo_actions", None, "the run's, mean", what=passed + flags.SPECS["demo_actions"][1])
    flags.add(p, "keep_falls", False, what=passed + flags.SPECS["keep_falls"][1])
    flags.add(p, "eval_episodes", 20)
    p.add_argument("--runs", default="runs", help="parent of the run directories (default runs)")
    p.add_argument("--out", default="results", help="where the table and plot go (default results)")
    p.add_argument("--tag", default="", help="suffix of the output names, e.g. _cpu (default none)")


def check_flags(p, args, *, envs, expert_of) -> None:
    """Split --envs / --algos into lists and check every flag of `add_flags`, and that the expert
    `expert_of(env)` of each env is shipped, before anything is trained (p.error: exit 2)."""
    args.envs = [e.strip() for e in args.envs.split(",") if e.strip()]
    args.algos = [a.strip() for a in args.algos.split(",") if a.strip()]
    bad = [e for e in args.envs if e not in envs]
    if bad or not args.envs:
        p.error(f"--envs: unknown {bad}; valid: {', '.join(envs)}")
    bad = [a for a in args.algos if a not in METHODS and a != ORACLE]
    if bad or not args.algos:
        p.error(f"--algos: unknown {bad}; valid: {', '.join(METHODS)}, {ORACLE}")
    flags.check(p, args, ("seeds", "seed", "eval_episodes", "iterations", "num_envs", "unroll_length",
                          *tasks.UPDATE_SHAPE, "demo_action_bound", "activation_coef", "demo_actions"))
    common.check_physics_flag(p, args.physics)
    for flag in ("runs", "out"):  # before the experts, which take seconds to load
        if getattr(args, flag, None) is not None:
            common.check_output_dir(p, flag, getattr(args, flag))
    for env in args.envs:
        try:
            experts.load_expert_policy(expert_of(env))
        except ValueError as e:
            p.error(f"--envs {env}: {e}")


def cell_spec(args, env: str, algo: str, name: str, **fields) -> RunSpec:
    """The run of one cell: the env, algo, seeds and budget of the grid's args, and `fields`."""
    method = dict(ORACLE_METHOD) if algo == ORACLE else {"algo": algo}
    passed = {f: getattr(args, f) for f in PASSED_FLAGS if getattr(args, f, None) is not None}
    return RunSpec(env=env, **method, seeds=args.seeds, seed=args.seed, eval_episodes=args.eval_episodes,
                   out=args.runs, name=name, no_plots=True, **passed, **fields)


def same_cell(flags_a, flags_b) -> bool:
    """Whether two cells' run command lines (`RunSpec.argv()`) ask for the same run: the same flags
    and values in any order, their --name (a timestamp) aside."""
    def settings(flags):
        given = run.explicit_flags(list(flags))
        given.pop("name", None)
        return given
    return settings(flags_a) == settings(flags_b)


def _scored_alike(prior: dict, spec) -> bool:
    """Whether a cell's earlier result was evaluated as a run of `spec` is now (`tasks.eval_actions`;
    results made before the mode was recorded sampled their actions)."""
    return prior.get("eval_actions", "sample") == tasks.eval_actions(spec.env)


def run_cells(cells, runs_dir: str, done=None, on_cell=None):
    """cells: [(key, RunSpec)] -> ({key: eval.json + run_dir, flags}, {key: `training_curve`}),
    or the non-zero exit code of the first run that failed (the later cells are not run).

    done: {key: result} of cells finished before (a grid's JSON): a cell whose result was made with
    the same flags (`same_cell` on `RunSpec.argv()`), scored with the same action mode, and whose run
    directory still holds its eval.json is not run again. on_cell(results, curves): called after every cell, e.g. to rewrite the table."""
    results, curves = {}, {}
    for key, spec in cells:
        flags = spec.argv()
        prior = (done or {}).get(key)
        if prior is not None and same_cell(prior.get("flags", ()), flags) and _scored_alike(prior, spec) and \
                os.path.isfile(os.path.join(prior["run_dir"], "eval.json")):
            print(f"== {' / '.join(map(str, key))}: done before ({prior['run_dir']}), skipped", file=sys.stderr, flush=True)
            results[key] = prior
            history = os.path.join(prior["run_dir"], "metrics.jsonl")
            if os.path.isfile(history):
                curves[key] = evaluation.training_curve(history, prior)
            if on_cell is not None:
                on_cell(results, curves)
            continue
        print(f"== {' / '.join(map(str, key))}: python -m experiments.run {' '.join(flags)}", file=sys.stderr, flush=True)
        try:
            result = run.run(spec)
        except run.RunFailed as e:
            print(f"error: the run {' / '.join(map(str, key))} exited {e.code}; stopping", file=sys.stderr)
            return e.code
        results[key] = {**result.evaluation, "run_dir": result.run_dir, "flags": flags}
        curves[key] = evaluation.training_curve(os.path.join(result.run_dir, "metrics.jsonl"), results[key])
        if on_cell is not None:
            on_cell(results, curves)
    return results, curves


def write_outputs(args, name: str, record: dict, markdown: str, curves: dict,
                  ylabel: str = evaluation.TRAINING_YLABEL) -> str:
    """Write <out>/<name><tag>.json (record), .md (markdown) and, where there are curves, _curves.png
    (curves: {label: `training_curve`}, or evaluation curves as `ylabel` says); returns the path without
    extension."""
    from cairl_jax import plots  # matplotlib, only when a table is written

    os.makedirs(args.out, exist_ok=True)
    base = os.path.join(args.out, f"{name}{args.tag}")
    outputs.write_json(base + ".json", record)
    outputs.write_atomic(base + ".md", markdown)
    if curves:  # none where the runs' metrics.jsonl stayed on the machine that trained them
        plots.transfer_curves(curves, base + "_curves.png", ylabel)
    return base


def stamp() -> str:
    """A timestamp for run names, so that a second grid does not collide with the first."""
    return datetime.datetime.now().strftime("%Y%m%d-%H%M%S")


def meta(prog: str, argv) -> dict:
    """Command, machine, device and date, for the header of a result table."""
    d = jax.devices()[0]
    return {"command": f"python -m {prog} " + " ".join(sys.argv[1:] if argv is None else argv),
            "machine": f"{platform.node()} ({platform.processor() or platform.machine()})",
            "device": f"{d.platform}: {d.device_kind}", "date": datetime.date.today().isoformat()}
