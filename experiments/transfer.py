"""The transfer experiment of the paper's Fig. 5: learn in a target env from a source env's demos.

    python -m experiments.transfer                                  # the defaults below
    python -m experiments.transfer --envs slope_hopper --algos cairl_softplus,gail --seeds 2 --iterations 100

Every (env, algo) pair is one `experiments.run` (its seeds one vmapped program) with the same
budget; the run directories go under --runs. Then a table of the final evaluation -- return and
distance travelled along +x (Fig. 5's measure) per method, mean ± std over all evaluation
episodes of all seeds, and the spread of the seed means -- and a plot of the learning curves are
written to --out (transfer<tag>.md / .json / _curves.png), with the command, machine and date.
"""
from __future__ import annotations

import argparse
import os
import sys

from cairl_jax.estimators import ALGOS
from experiments import common

TRANSFER_ENVS = ("slope_hopper", "slope_walker2d", "crippled_ant")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.transfer", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", default="slope_hopper,crippled_ant",
                   help=f"comma-separated target envs, of {', '.join(TRANSFER_ENVS)} (default slope_hopper,crippled_ant)")
    p.add_argument("--algos", default="cairl_softplus,gail,airl",
                   help=f"comma-separated methods (default cairl_softplus,gail,airl); of {', '.join(ALGOS)}")
    p.add_argument("--seeds", type=int, default=2, help="seeds per run, vmapped (default 2)")
    p.add_argument("--seed", type=int, default=0,
                   help="base random seed of every run (experiments.run --seed); another value gives other seeds (default 0)")
    p.add_argument("--iterations", type=int, default=None, help="iterations per run (default: the env's, see README)")
    p.add_argument("--num-envs", type=int, default=None, help="envs per seed (default: the env's)")
    p.add_argument("--unroll-length", type=int, default=None, help="steps per env per iteration (default: the env's)")
    p.add_argument("--demo-action-bound", type=float, default=None, metavar="B",
                   help="passed to every run: clip expert actions to [-B, B] (default: the run's, 0.97 on MuJoCo tasks)")
    p.add_argument("--activation-coef", type=float, default=None,
                   help="passed to every run: CAIRL's L2 on r_theta's pre-softplus output (default: the run's, 1e-4 on MuJoCo tasks)")
    p.add_argument("--eval-episodes", type=int, default=20, help="evaluation episodes per seed (default 20)")
    p.add_argument("--runs", default="runs", help="parent of the run directories (default runs)")
    p.add_argument("--out", default="docs/results", help="where the table and plot go (default docs/results)")
    p.add_argument("--tag", default="", help="suffix of the output names, e.g. _cpu (default none)")
    return p


def parse(argv=None):
    p = build_parser()
    args = p.parse_args(argv)
    args.envs = [e.strip() for e in args.envs.split(",") if e.strip()]
    args.algos = [a.strip() for a in args.algos.split(",") if a.strip()]
    bad = [e for e in args.envs if e not in TRANSFER_ENVS]
    if bad or not args.envs:
        p.error(f"--envs: unknown {bad}; valid: {', '.join(TRANSFER_ENVS)}")
    bad = [a for a in args.algos if a not in ALGOS]
    if bad or not args.algos:
        p.error(f"--algos: unknown {bad}; valid: {', '.join(ALGOS)}")
    for flag in ("seeds", "eval_episodes", "iterations", "num_envs", "unroll_length"):
        v = getattr(args, flag)
        if v is not None and v < 1:
            p.error(f"--{flag.replace('_', '-')} must be >= 1, got {v}")
    if args.seed < 0:
        p.error(f"--seed must be >= 0, got {args.seed}")
    if args.demo_action_bound is not None and not 0 < args.demo_action_bound <= 1:
        p.error(f"--demo-action-bound must be in (0, 1], got {args.demo_action_bound}")
    if args.activation_coef is not None and not args.activation_coef >= 0:
        p.error(f"--activation-coef must be >= 0, got {args.activation_coef}")
    for env in args.envs:  # every source expert exists, before anything is trained
        source = common.env_defaults(env)["source"]
        try:
            common.load_expert_policy(source)
        except ValueError as e:
            p.error(f"--envs {env}: {e}")
    return args


def main(argv=None) -> int:
    args = parse(argv)
    from experiments import grid, plots

    stamp = grid.stamp()
    cells = [((env, algo), grid.run_flags(args, env, algo, f"transfer-{env}-{algo}-{stamp}"))
             for env in args.envs for algo in args.algos]
    done = grid.run_cells(cells, args.runs)
    if isinstance(done, int):
        return done
    results, curves = done
    meta = grid.meta("experiments.transfer", argv)
    os.makedirs(args.out, exist_ok=True)
    base = os.path.join(args.out, f"transfer{args.tag}")
    common.write_json(base + ".json", {"meta": meta, "runs": [
        {"env": e, "algo": a, **r} for (e, a), r in results.items()]})
    common.write_atomic(base + ".md", _table(args, results, meta))
    plots.transfer_curves({f"{e} / {a}": c for (e, a), c in curves.items()}, base + "_curves.png")
    for env in args.envs:
        best = max(args.algos, key=lambda a: results[(env, a)]["summary"]["return_mean"])
        print(f"{env}: " + ", ".join(f"{a} {results[(env, a)]['summary']['return_mean']:.1f}" for a in args.algos)
              + f" (best {best})")
    print(f"wrote {base}.md, .json, _curves.png")
    return 0


def _table(args, results, meta) -> str:
    lines = [f"# Transfer (Fig. 5): {', '.join(args.envs)}", "",
             f"`{meta['command']}` on {meta['device']} ({meta['machine']}), {meta['date']}.", "",
             "Each method learns in the target env from the source env's shipped expert demos, with the",
             "same budget. Return and final x position (distance travelled) over all evaluation episodes",
             "of all seeds, mean ± std; 'seed spread' is the std of the per-seed mean returns.", "",
             "| target env | method | return | seed spread | distance | episode length | iterations | env steps | wall s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for (env, algo), r in results.items():
        s = r["summary"]
        dist = s.get("distance_mean")
        lines.append(f"| {env} | {algo} | {s['return_mean']:.1f} ± {s['return_std']:.1f} | {s['return_seed_std']:.1f} | "
                     f"{'-' if dist is None else f'{dist:.2f}'} | {s['length_mean']:.0f} | {r['iterations_done']} | "
                     f"{r['env_steps']} | {r['train_seconds']:.0f} |")
    lines += ["", "Expert (source env, from its demos): " + "; ".join(sorted({
        f"{r['expert']['env']} {r['expert']['return_mean']:.1f} ± {r['expert']['return_std']:.1f}"
        for r in results.values()})), "",
        "Curves: transfer" + args.tag + "_curves.png (training episode return per iteration: mean over seeds per method, band = min..max).", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
