"""Reproduce the paper's Table 2: asymmetric multi-goal, episode timesteps and right-side ratio.

    python -m experiments.table2 [--seeds 10] [--seed 0] [--iterations N] [--methods airl,cairl,...]

Each method trains `--seeds` seeds as one vmapped program on CPU, then runs `--eval-episodes`
stochastic evaluation episodes per seed. Writes results/table2.md and table2.json (--out; and the
per-method curves into table2_curves.png). The table gives the pooled shares and each seed's goal
shares: the paper's numbers fit seeds that each commit to one goal as well as seeds that each
split their episodes, and only the per-seed shares tell the two apart: it also counts the seeds that
commit to each goal, with binomial 95% (Wilson) intervals. The row PPO+r* is PPO with the KL to uniform
on Eq. 5's optimum in closed form (`cairl_jax.demos.multigoal_optimal_reward`), what CAIRL's reward
learns at best. --tag names another pair of files (table2_<tag>.md/json), so variants
(--advantage-norm, --env-param, ...) do not overwrite it.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys

import jax
import numpy as np

from cairl_jax.config import Config
from cairl_jax.demos import multigoal_optimal_reward
from cairl_jax.estimators.env_reward import env_reward
from cairl_jax.methods import Method, kl_to_uniform
from cairl_jax.reward_io import with_learned_reward
from cairl_jax import console, evaluation, experts, multiseed, outputs, tasks
from experiments import common, flags

ENV = "multigoal_asym"
# Paper row name -> our algo name.
ROWS = {
    "AIRL": "airl",
    "AIRL+absorb": "airl_absorb",
    "AIRL+softplus": "airl_softplus",
    "CAIRL+no KL": "cairl_nokl",
    "CAIRL+linear": "cairl",
    "CAIRL+softplus": "cairl_softplus",
    "PPO+r*": "ppo_optimal_reward",  # not a row of the paper's: PPO on the closed-form optimum
}
PAPER = {  # Table 2 of the paper: (episode timesteps mean, std, right-side ratio)
    "Expert": (42.61, 18.51, 0.25), "AIRL": (70.11, 80.35, 0.24), "AIRL+absorb": (87.22, 108.0, 0.33),
    "AIRL+softplus": (52.33, 52.08, 0.31), "CAIRL+no KL": (40.9, 19.3, 0.23),
    "CAIRL+linear": (41.07, 17.47, 0.24), "CAIRL+softplus": (42.05, 19.46, 0.25),
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.table2", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    flags.add(p, "seeds", 10, what="seeds per method, one vmapped program")
    flags.add(p, "seed", 0, what="base random seed: seed i of a method uses split(PRNGKey(seed), seeds)[i]")
    flags.add(p, "iterations", None, "the env's, see README")
    flags.add(p, "eval_episodes", 200)
    paper_rows = [r for r in ROWS if r in PAPER]
    p.add_argument("--methods", default=",".join(paper_rows),
                   help=f"comma-separated row names, of {', '.join(ROWS)} (default the paper's: {','.join(paper_rows)})")
    p.add_argument("--out", default="results", help="output directory (default results, as table4's: git-ignored; "
                   "the tables committed in docs/results/ name their --out)")
    p.add_argument("--tag", default=None, help="write table2_<tag>.md/.json/_curves.png instead of table2.*")
    flags.add(p, "num_envs", None, "the task's, 64")
    flags.add(p, "unroll_length", None, "the task's, 32; the paper's PPO: 1 x 2048")
    common.add_training_flags(p, transfer_params=False)
    return p


def parse(argv=None):
    p = build_parser()
    args = p.parse_args(argv)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [m for m in methods if m not in ROWS]
    if unknown:
        p.error(f"--methods: unknown {unknown}; valid: {', '.join(ROWS)}")
    flags.check(p, args, ("seeds", "seed", "eval_episodes"))
    for flag in ("iterations", "num_envs", "unroll_length", *tasks.UPDATE_SHAPE):
        if getattr(args, flag) is not None and getattr(args, flag) < 1:
            p.error(f"--{flag.replace('_', '-')} must be >= 1")
    if args.tag is not None and not args.tag.replace("_", "").replace("-", "").isalnum():
        p.error(f"--tag: {args.tag!r} must be letters, digits, '-' and '_'")
    common.check_output_dir(p, "out", args.out)
    args.env = ENV
    args.task_params = common.task_params(p, args)
    args.methods = methods
    return args


def _table_lines(args, meta, rows, stem) -> list:
    """table2.md: ours beside the paper's, then each method's goal shares by seed."""
    iterations, num_envs, unroll = meta["iterations"], meta["num_envs"], meta["unroll_length"]
    lines = [
        "# Table 2: asymmetric multi-goal (ours vs the paper)", "",
        f"Command: `{meta['command']}`  ", f"Machine: {meta['machine']}  ", f"Date: {meta['date']}  ",
        f"{args.seeds} seeds per method, {iterations} iterations of {num_envs} x {unroll} env steps, "
        f"{args.eval_episodes} stochastic evaluation episodes per seed.  ",
        f"Options: advantage norm {args.advantage_norm}, value clip {'on' if args.value_clip else 'off'}, "
        f"target potential {args.target_potential}, timeouts {'as terminals' if args.timeouts_as_terminals else 'bootstrap'}, "
        f"obs norm {args.obs_norm}, BC warm start {args.bc_warm_start or 'none'}, env params {args.task_params or 'the defaults'}.", "",
        "| method | ep. timesteps (ours) | right-side (ours) | success (ours) | ep. timesteps (paper) | right-side (paper) |",
        "|---|---|---|---|---|---|",
    ]
    for row, s in rows.items():
        pm, ps, pr = PAPER.get(row, ("-", "-", "-"))
        lines.append(f"| {row} | {s['episode_length_mean']:.2f} ± {s['episode_length_std']:.2f} | "
                     f"{s['right_ratio']:.3f} ± {s['right_ratio_seed_std']:.3f} | {s['success']:.3f} | "
                     f"{pm} ± {ps} | {pr} |")
    limit = dict(args.task_params).get("episode_length", 400)
    lines += ["", "Right-side ratio: share of evaluation episodes that end at the east goal (60, 0), pooled over",
              f"seeds, ± its standard deviation over seeds. Episodes that hit the {limit}-step limit count as",
              f"{limit} timesteps and as not right-side. Raw numbers: {stem}.json; curves: {stem}_curves.png.", "",
              "Goal shares by seed (E/W/N/S, the share of that seed's episodes ending at each goal; a seed that",
              "commits to one goal shows its letter):", "",
              "| method | pooled E/W/N/S | seeds on one goal | by seed |", "|---|---|---|---|"]
    for row, s in rows.items():
        if row == "Expert":
            continue
        lines.append(f"| {row} | {'/'.join(f'{g:.2f}' for g in s['goal_shares'])} | "
                     f"{sum(evaluation.committed(seed) is not None for seed in s['seed_goal_shares'])} of "
                     f"{len(s['seed_goal_shares'])} | {' '.join(evaluation.seed_label(seed) for seed in s['seed_goal_shares'])} |")
    lines += _commitment_lines(rows)
    return lines


def _commitment_lines(rows) -> list:
    """Seeds that commit to each goal (>= 0.95 of their episodes), of all seeds, with Wilson 95% intervals."""
    lines = ["", "Seeds that commit to each goal (>= 0.95 of their episodes there), with binomial 95% (Wilson) "
             "intervals:", "", "| method | seeds | E | W | N | S | split |", "|---|---|---|---|---|---|---|"]
    for row, s in rows.items():
        if row == "Expert":
            continue
        n, counts = len(s["seed_goal_shares"]), evaluation.commitment_counts(s["seed_goal_shares"])
        cells = [f"{counts[g]} ({lo:.2f}-{hi:.2f})" for g in (*evaluation.GOAL_LETTERS, "split")
                 for lo, hi in [evaluation.wilson_interval(counts[g], n)]]
        lines.append(f"| {row} | {n} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines


def _row_functions(config: Config, args, demos):
    """make_seed_functions for a row: the registered method, or, for PPO+r*, PPO with the KL to uniform
    in the env whose reward is the closed-form optimum r* of the scripted expert."""
    if config.algo != ROWS["PPO+r*"]:
        return multiseed.make_seed_functions(config, args.seeds, args.seed)
    env = multiseed.make_env(config)
    optimum = Method(lambda c, hp: env_reward(), kl_to_uniform, "PPO on r* = log pi_E / u, with the KL to uniform")
    return multiseed.make_seed_functions(config, args.seeds, args.seed, method=optimum,
                                      env=with_learned_reward(env, multigoal_optimal_reward(demos, env)))


def main(argv=None) -> int:
    args = parse(argv)
    from cairl_jax import plots  # matplotlib: only once the flags parse (not for --help)

    defaults = tasks.env_defaults(ENV)
    iterations = args.iterations or defaults["iterations"]
    num_envs, unroll = args.num_envs or defaults["num_envs"], args.unroll_length or defaults["unroll_length"]
    expert, demos = experts.task_demos(ENV, jax.random.PRNGKey(10_000), defaults["demos"], task_params=args.task_params)
    rows = {"Expert": evaluation.multigoal_summary(demos.episode_length[None], demos.episode_goal[None])}
    curves = {}
    timings = {}
    for row in args.methods:
        algo = ROWS[row]
        config = Config(env=ENV, algo=algo, num_iterations=iterations, policy=defaults["policy"], num_envs=num_envs,
                        unroll_length=unroll, env_params=tuple(args.task_params.items()), **common.ppo_config_fields(args, ENV))
        hp = tasks.default_hparams(ENV)
        lengths = []
        trainer, states, wall = multiseed.train_seeds(
            config, hp, expert, args.seeds, args.seed, 25, lambda first, m: lengths.append(np.asarray(m["episode_length"])),
            label=f"{row:15s}", functions=_row_functions(config, args, demos))
        ev = multiseed.evaluate_seeds(trainer, states, jax.random.PRNGKey(20_000), args.eval_episodes)
        rows[row] = evaluation.multigoal_summary(ev["length"], ev["goal_index"])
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
        "seeds": args.seeds, "seed": args.seed, "iterations": iterations, "eval_episodes_per_seed": args.eval_episodes,
        "num_envs": num_envs, "unroll_length": unroll, "env_params": args.task_params,
        **common.ppo_config_fields(args, ENV), "train_seconds": timings,
    }
    stem = "table2" if args.tag is None else f"table2_{args.tag}"
    outputs.write_json(os.path.join(args.out, f"{stem}.json"), {"meta": meta, "rows": rows, "paper": PAPER})
    lines = _table_lines(args, meta, rows, stem)
    outputs.write_atomic(os.path.join(args.out, f"{stem}.md"), "\n".join(lines))
    if curves:
        plots.learning_curves({f"{r} episode length": c for r, c in curves.items()},
                              os.path.join(args.out, f"{stem}_curves.png"),
                              keys=[f"{r} episode length" for r in curves])
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(console.command_status(main))
