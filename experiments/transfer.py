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
import sys

from cairl_jax import console, tasks
from experiments import grid

TRANSFER_ENVS = ("slope_hopper", "slope_walker2d", "crippled_ant")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.transfer", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    grid.add_flags(p, envs=TRANSFER_ENVS, envs_default="slope_hopper,crippled_ant",
                   algos_default="cairl_softplus,gail,airl", seeds_default=2)
    return p


def parse(argv=None):
    p = build_parser()
    args = p.parse_args(argv)
    grid.check_flags(p, args, envs=TRANSFER_ENVS, expert_of=lambda env: tasks.env_defaults(env)["source"])
    return args


def main(argv=None) -> int:
    args = parse(argv)
    stamp = grid.stamp()
    cells = [((env, algo), grid.cell_spec(args, env, algo, f"transfer-{env}-{algo}-{stamp}"))
             for env in args.envs for algo in args.algos]
    done = grid.run_cells(cells, args.runs)
    if isinstance(done, int):
        return done
    results, curves = done
    meta = grid.meta("experiments.transfer", argv)
    base = grid.write_outputs(
        args, "transfer", {"meta": meta, "runs": [{"env": e, "algo": a, **r} for (e, a), r in results.items()]},
        _table(args, results, meta), {f"{e} / {a}": c for (e, a), c in curves.items()})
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
    sys.exit(console.command_status(main))
