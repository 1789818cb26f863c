"""Train an imitation learner from expert demonstrations, evaluate it, and write a run directory.

    python -m experiments.run --env multigoal --algo cairl --seeds 4

Seeds are one vmapped program. Outputs (runs/<name>/): config.json, metrics.jsonl, metrics.csv,
eval.json, report.md, learning_curves.png, trajectories.png (Fig. 2) and reward.png (Fig. 10/11).
The directory appears only when the run has finished; until then it is runs/.<name>.partial.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import sys
import time

from cairl_jax.config import Config, HParams
from cairl_jax.estimators import ALGOS

import envs_mjx
from experiments import common

CHOICE_ENVS = tuple(common.ENV_DEFAULTS)


def env_table() -> str:
    """Every registered task with its parameters; those without expert demos yet are marked."""
    lines = ["registered tasks (envs_mjx.make(name, **params)):"]
    for name in envs_mjx.ENV_NAMES:
        ps = ", ".join(f"{k}={v}" for k, v in envs_mjx.params(name).items())
        mark = "" if name in CHOICE_ENVS else "  [no expert demos yet: not trainable by this command]"
        lines.append(f"  {name:16s} {envs_mjx.describe(name)} ({ps}){mark}")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m experiments.run", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=env_table())
    algos = "; ".join(f"{k}: {v.description}" for k, v in ALGOS.items())
    p.add_argument("--env", default="multigoal", help=f"task; one of {', '.join(CHOICE_ENVS)} (default multigoal)")
    p.add_argument("--algo", default="cairl", help=f"method (default cairl); one of: {algos}")
    p.add_argument("--seeds", type=int, default=1, help="number of seeds, trained as one vmapped program (default 1)")
    p.add_argument("--seed", type=int, default=0, help="base random seed; seed i uses split(PRNGKey(seed))[i] (default 0)")
    p.add_argument("--iterations", type=int, default=None, help="training iterations (default: per env, see README)")
    p.add_argument("--num-envs", type=int, default=64, help="parallel envs per seed (default 64)")
    p.add_argument("--unroll-length", type=int, default=32,
                   help="steps per env per iteration; num_envs*unroll_length = rollout batch (default 32 -> 2048)")
    p.add_argument("--alpha", type=float, default=None, help="temperature alpha (default: per env, Table 3)")
    p.add_argument("--policy-lr", type=float, default=1e-4, help="policy/value learning rate (default 1e-4)")
    p.add_argument("--disc-lr", type=float, default=4e-4, help="discriminator learning rate (default 4e-4)")
    p.add_argument("--gp-coef", type=float, default=1e-4, help="gradient penalty eta (default 1e-4)")
    p.add_argument("--shaping-coef", type=float, default=1e-4, help="CAIRL shaping regulariser lambda (default 1e-4)")
    p.add_argument("--demos", type=int, default=None, help="expert episodes to collect (default: per env)")
    p.add_argument("--eval-episodes", type=int, default=500, help="evaluation episodes per seed (default 500)")
    p.add_argument("--chunk", type=int, default=10, help="iterations per jitted chunk between progress updates (default 10)")
    p.add_argument("--out", default="runs", help="parent directory of run directories (default runs)")
    p.add_argument("--name", default=None, help="run directory name (default <env>-<algo>-<timestamp>)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run directory of the same name")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    return p


def parse(argv=None):
    """Parse and validate every flag; exits with status 2 and a message before anything is built."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.env in envs_mjx.ENV_NAMES and args.env not in CHOICE_ENVS:
        parser.error(f"--env: {args.env!r} has no expert demonstrations yet; trainable now: {', '.join(CHOICE_ENVS)}")
    if args.env not in CHOICE_ENVS:
        parser.error(f"--env: unknown env {args.env!r}; valid choices: {', '.join(CHOICE_ENVS)}")
    if args.algo not in ALGOS:
        parser.error(f"--algo: unknown algo {args.algo!r}; valid choices: {', '.join(ALGOS)}")
    defaults = common.env_defaults(args.env)
    args.iterations = defaults["iterations"] if args.iterations is None else args.iterations
    args.alpha = defaults["alpha"] if args.alpha is None else args.alpha
    args.demos = defaults["demos"] if args.demos is None else args.demos
    for flag in ("seeds", "iterations", "num_envs", "unroll_length", "demos", "eval_episodes", "chunk"):
        if getattr(args, flag) < 1:
            parser.error(f"--{flag.replace('_', '-')} must be >= 1, got {getattr(args, flag)}")
    for flag in ("alpha", "policy_lr", "disc_lr"):
        if not getattr(args, flag) > 0:
            parser.error(f"--{flag.replace('_', '-')} must be > 0, got {getattr(args, flag)}")
    for flag in ("gp_coef", "shaping_coef"):
        if not getattr(args, flag) >= 0:
            parser.error(f"--{flag.replace('_', '-')} must be >= 0, got {getattr(args, flag)}")
    config = Config(env=args.env, algo=args.algo, num_envs=args.num_envs, unroll_length=args.unroll_length,
                    num_iterations=args.iterations, policy=defaults["policy"])
    try:
        config.validate()
    except ValueError as e:
        parser.error(str(e))
    hparams = HParams(alpha=args.alpha, policy_lr=args.policy_lr, disc_lr=args.disc_lr, gp_coef=args.gp_coef,
                      shaping_coef=args.shaping_coef)
    name = args.name or f"{args.env}-{args.algo}-{time.strftime('%Y%m%d-%H%M%S')}"
    if os.sep in name or name.startswith("."):
        parser.error(f"--name: {name!r} must be a plain directory name")
    final_dir = os.path.join(args.out, name)
    if os.path.exists(final_dir) and not args.overwrite:
        parser.error(f"run directory {final_dir} exists; pass --overwrite or choose another --name")
    return args, config, hparams, final_dir


def main(argv=None) -> int:
    args, config, hparams, final_dir = parse(argv)
    import jax
    import numpy as np

    from experiments import plots

    work_dir = os.path.join(args.out, f".{os.path.basename(final_dir)}.partial")
    shutil.rmtree(work_dir, ignore_errors=True)
    os.makedirs(work_dir)
    try:
        common.write_json(os.path.join(work_dir, "config.json"),
                    {**common.config_dict(config, hparams), "seeds": args.seeds, "seed": args.seed,
                     "demos": args.demos, "argv": sys.argv[1:] if argv is None else list(argv)})
        expert, demos = common.make_expert(args.env, jax.random.PRNGKey(10_000 + args.seed), args.demos)
        history = {}
        with open(os.path.join(work_dir, "metrics.jsonl"), "w") as jl:
            def on_chunk(first, metrics):
                for k, v in metrics.items():
                    history.setdefault(k, []).append(np.asarray(v))
                names = sorted(metrics)
                for i in range(next(iter(metrics.values())).shape[1]):
                    for s in range(args.seeds):
                        row = {"iteration": first + i + 1, "seed": s,
                               **{k: common.finite_or_none(metrics[k][s, i]) for k in names}}
                        jl.write(json.dumps(row) + "\n")
                jl.flush()

            trainer, states, wall = common.train_seeds(config, hparams, expert, args.seeds, args.seed, args.chunk,
                                                       on_chunk, label=f"{args.env}/{args.algo} x{args.seeds}")
        history = {k: np.concatenate(v, axis=1) for k, v in history.items()}
        _write_csv(os.path.join(work_dir, "metrics.csv"), history)

        ev = common.evaluate_seeds(trainer, states, jax.random.PRNGKey(20_000 + args.seed), args.eval_episodes)
        summary = common.multigoal_summary(ev["length"], ev["goal_index"])
        expert_stats = common.multigoal_summary(demos.episode_length[None], demos.episode_goal[None])
        result = {"summary": summary, "expert": expert_stats, "train_seconds": wall,
                  "per_seed": [common.multigoal_summary(ev["length"][s:s + 1], ev["goal_index"][s:s + 1])
                               for s in range(args.seeds)]}
        common.write_json(os.path.join(work_dir, "eval.json"), result)

        if not args.no_plots:
            env = envs_mjx.make(args.env)
            first = jax.tree_util.tree_map(lambda x: x[0], states)
            title = f"{args.algo} on {args.env} (seed 0)"
            plots.trajectories(env, ev["positions"][0], ev["length"][0], os.path.join(work_dir, "trajectories.png"), title)
            plots.learning_curves(history, os.path.join(work_dir, "learning_curves.png"))
            if first.estimator_state is not None:
                est = ALGOS[args.algo].build(config, hparams.as_arrays())
                plots.reward_field(env, est, first.estimator_state, trainer.policy, first.params["policy"],
                                   first.obs_stats, os.path.join(work_dir, "reward.png"), f"learned reward: {title}")
        _write_report(os.path.join(work_dir, "report.md"), args, result)
        if os.path.exists(final_dir):
            shutil.rmtree(final_dir)
        os.replace(work_dir, final_dir)
    except BaseException:
        shutil.rmtree(work_dir, ignore_errors=True)
        raise
    s = result["summary"]
    print(f"{args.env}/{args.algo}, {args.seeds} seed(s), {wall:.1f}s: episode length "
          f"{s['episode_length_mean']:.2f} ± {s['episode_length_std']:.2f} (expert {expert_stats['episode_length_mean']:.2f} "
          f"± {expert_stats['episode_length_std']:.2f}), right-side ratio {s['right_ratio']:.3f} "
          f"(expert {expert_stats['right_ratio']:.3f}), success {s['success']:.3f}")
    print(f"wrote {final_dir}")
    return 0


def _write_csv(path, history):
    names = sorted(history)
    seeds, iters = next(iter(history.values())).shape[:2]
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["iteration", "seed", *names])
        for i in range(iters):
            for s in range(seeds):
                w.writerow([i + 1, s, *(f"{float(history[k][s, i]):.6g}" for k in names)])
    os.replace(tmp, path)


def _write_report(path, args, result):
    s, e = result["summary"], result["expert"]
    lines = [
        f"# {args.algo} on {args.env}", "",
        f"{args.seeds} seed(s), {args.iterations} iterations, {result['train_seconds']:.1f} s of training "
        f"(compile included), {args.eval_episodes} evaluation episodes per seed.", "",
        "| | episode length | right-side ratio | success | goal shares |", "|---|---|---|---|---|",
        f"| expert | {e['episode_length_mean']:.2f} ± {e['episode_length_std']:.2f} | {e['right_ratio']:.3f} | "
        f"{e['success']:.3f} | {', '.join(f'{g:.2f}' for g in e['goal_shares'])} |",
        f"| {args.algo} | {s['episode_length_mean']:.2f} ± {s['episode_length_std']:.2f} | {s['right_ratio']:.3f} "
        f"(± {s['right_ratio_seed_std']:.3f} over seeds) | {s['success']:.3f} | "
        f"{', '.join(f'{g:.2f}' for g in s['goal_shares'])} |", "",
        "Figures: trajectories.png (evaluation paths), reward.png (learned reward, averaged over actions),",
        "learning_curves.png. Raw numbers: metrics.jsonl / metrics.csv (per iteration and seed), eval.json.", "",
    ]
    common.write_atomic(path, "\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
