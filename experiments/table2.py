"""Reproduce the paper's Table 2: asymmetric multi-goal, episode timesteps and right-side ratio.

    python -m experiments.table2 [--seeds 5] [--iterations N] [--methods airl,cairl,...]

Each method trains `--seeds` seeds as one vmapped program on CPU, then runs `--eval-episodes`
stochastic evaluation episodes per seed. Writes docs/results/table2.md and table2.json (and the
per-method curves into table2_curves.png).
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys

from cairl_jax.config import Config
from experiments import common

ENV = "multigoal_asym"
# Paper row name -> our algo name.
ROWS = {
    "AIRL": "airl",
    "AIRL+absorb": "airl_absorb",
    "AIRL+softplus": "airl_softplus",
    "CAIRL+no KL": "cairl_nokl",
    "CAIRL+linear": "cairl",
    "CAIRL+softplus": "cairl_softplus",
}
PAPER = {  # Table 2 of the paper: (episode timesteps mean, std, right-side ratio)
    "Expert": (42.61, 18.51, 0.25), "AIRL": (70.11, 80.35, 0.24), "AIRL+absorb": (87.22, 108.0, 0.33),
    "AIRL+softplus": (52.33, 52.08, 0.31), "CAIRL+no KL": (40.9, 19.3, 0.23),
    "CAIRL+linear": (41.07, 17.47, 0.24), "CAIRL+softplus": (42.05, 19.46, 0.25),
}


def parse(argv=None):
    p = argparse.ArgumentParser(prog="python -m experiments.table2", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=5, help="seeds per method (default 5)")
    p.add_argument("--iterations", type=int, default=None, help="iterations per run (default: the env's, see README)")
    p.add_argument("--eval-episodes", type=int, default=200, help="evaluation episodes per seed (default 200)")
    p.add_argument("--methods", default=",".join(ROWS), help=f"comma-separated paper row names (default all: {','.join(ROWS)})")
    p.add_argument("--out", default="docs/results", help="output directory (default docs/results)")
    args = p.parse_args(argv)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [m for m in methods if m not in ROWS]
    if unknown:
        p.error(f"--methods: unknown {unknown}; valid: {', '.join(ROWS)}")
    for flag in ("seeds", "eval_episodes"):
        if getattr(args, flag) < 1:
            p.error(f"--{flag.replace('_', '-')} must be >= 1")
    if args.iterations is not None and args.iterations < 1:
        p.error("--iterations must be >= 1")
    args.methods = methods
    return args


def main(argv=None) -> int:
    args = parse(argv)
    import jax
    import numpy as np

    from experiments import plots

    defaults = common.env_defaults(ENV)
    iterations = args.iterations or defaults["iterations"]
    expert, demos = common.make_expert(ENV, jax.random.PRNGKey(10_000), defaults["demos"])
    rows = {"Expert": common.multigoal_summary(demos.episode_length[None], demos.episode_goal[None])}
    curves = {}
    timings = {}
    for row in args.methods:
        algo = ROWS[row]
        config = Config(env=ENV, algo=algo, num_iterations=iterations, policy=defaults["policy"])
        hp = common.default_hparams(ENV)
        lengths = []
        trainer, states, wall = common.train_seeds(
            config, hp, expert, args.seeds, 0, 25, lambda first, m: lengths.append(np.asarray(m["episode_length"])),
            label=f"{row:15s}")
        ev = common.evaluate_seeds(trainer, states, jax.random.PRNGKey(20_000), args.eval_episodes)
        rows[row] = common.multigoal_summary(ev["length"], ev["goal_index"])
        curves[row] = np.concatenate(lengths, axis=1)
        timings[row] = wall
        print(f"{row}: {rows[row]['episode_length_mean']:.2f} ± {rows[row]['episode_length_std']:.2f}, "
              f"right {rows[row]['right_ratio']:.3f}, success {rows[row]['success']:.3f} ({wall:.0f} s)", flush=True)

    os.makedirs(args.out, exist_ok=True)
    meta = {
        "command": "python -m experiments.table2 " + " ".join(sys.argv[1:] if argv is None else argv),
        "date": datetime.date.today().isoformat(),
        "machine": f"{jax.devices()[0].device_kind} ({jax.default_backend()}), host {platform.machine()} with "
                   f"{os.cpu_count()} cores, jax {jax.__version__}",
        "seeds": args.seeds, "iterations": iterations, "eval_episodes_per_seed": args.eval_episodes,
        "train_seconds": timings,
    }
    common.write_json(os.path.join(args.out, "table2.json"), {"meta": meta, "rows": rows, "paper": PAPER})
    lines = [
        "# Table 2: asymmetric multi-goal (ours vs the paper)", "",
        f"Command: `{meta['command']}`  ", f"Machine: {meta['machine']}  ", f"Date: {meta['date']}  ",
        f"{args.seeds} seeds per method, {iterations} iterations of 2048 env steps, "
        f"{args.eval_episodes} stochastic evaluation episodes per seed.", "",
        "| method | ep. timesteps (ours) | right-side (ours) | success (ours) | ep. timesteps (paper) | right-side (paper) |",
        "|---|---|---|---|---|---|",
    ]
    for row, s in rows.items():
        pm, ps, pr = PAPER[row]
        lines.append(f"| {row} | {s['episode_length_mean']:.2f} ± {s['episode_length_std']:.2f} | "
                     f"{s['right_ratio']:.3f} ± {s['right_ratio_seed_std']:.3f} | {s['success']:.3f} | "
                     f"{pm} ± {ps} | {pr} |")
    lines += ["", "Right-side ratio: share of evaluation episodes that end at the east goal (60, 0), pooled over",
              "seeds, ± its standard deviation over seeds. Episodes that hit the 400-step limit count as",
              "400 timesteps and as not right-side. Raw numbers: table2.json; curves: table2_curves.png.", ""]
    common.write_atomic(os.path.join(args.out, "table2.md"), "\n".join(lines))
    if curves:
        plots.learning_curves({f"{r} episode length": c for r, c in curves.items()},
                              os.path.join(args.out, "table2_curves.png"),
                              keys=[f"{r} episode length" for r in curves])
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
