"""A grid of `experiments.run` calls at one budget, and what the result tables share.

`run_cells` runs each cell (its seeds one vmapped program) one after the other and reads back
its eval.json and learning curve; `experiments.transfer` (Fig. 5) and `experiments.table4`
(Table 4) are grids of (env, algo[, demos]) cells.
"""
from __future__ import annotations

import datetime
import json
import os
import platform
import sys

# Flags of a grid command passed through unchanged to every run when given.
PASSED_FLAGS = ("iterations", "num_envs", "unroll_length", "demo_action_bound", "activation_coef")


def run_flags(args, env: str, algo: str, name: str, extra=()) -> list:
    """The `experiments.run` argv of one cell: the env, algo, seeds and budget of the grid's args."""
    flags = ["--env", env, "--algo", algo, "--seeds", str(args.seeds), "--seed", str(args.seed),
             "--eval-episodes", str(args.eval_episodes), "--out", args.runs, "--name", name, "--no-plots",
             *extra]
    for flag in PASSED_FLAGS:
        if getattr(args, flag, None) is not None:
            flags += ["--" + flag.replace("_", "-"), str(getattr(args, flag))]
    return flags


def run_cells(cells, runs_dir: str):
    """cells: [(key, flags)] -> ({key: eval.json + run_dir, flags}, {key: [S, iterations] returns}),
    or the non-zero exit code of the first run that failed (the later cells are not run)."""
    from experiments import run

    results, curves = {}, {}
    for key, flags in cells:
        print(f"== {' / '.join(map(str, key))}: python -m experiments.run {' '.join(flags)}", file=sys.stderr, flush=True)
        code = run.main(flags)
        if code != 0:
            print(f"error: the run {' / '.join(map(str, key))} exited {code}; stopping", file=sys.stderr)
            return code
        run_dir = os.path.join(runs_dir, flags[flags.index("--name") + 1])
        with open(os.path.join(run_dir, "eval.json")) as f:
            ev = json.load(f)
        results[key] = {**ev, "run_dir": run_dir, "flags": flags}
        curves[key] = run._read_history(os.path.join(run_dir, "metrics.jsonl"))["episode_return"]
    return results, curves


def stamp() -> str:
    """A timestamp for run names, so that a second grid does not collide with the first."""
    return datetime.datetime.now().strftime("%Y%m%d-%H%M%S")


def meta(prog: str, argv) -> dict:
    """Command, machine, device and date, for the header of a result table."""
    import jax

    d = jax.devices()[0]
    return {"command": f"python -m {prog} " + " ".join(sys.argv[1:] if argv is None else argv),
            "machine": f"{platform.node()} ({platform.processor() or platform.machine()})",
            "device": f"{d.platform}: {d.device_kind}", "date": datetime.date.today().isoformat()}
