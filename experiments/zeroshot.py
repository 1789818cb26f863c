"""The source expert acting, unadapted, in each transfer task: Fig. 5's no-learning reference.

    python -m experiments.zeroshot                                   # all three transfer tasks
    python -m experiments.zeroshot --envs crippled_ant --episodes 64 --out docs/results --tag _cpu

For each target env (slope_hopper, slope_walker2d, crippled_ant) the shipped expert of its source
env (hopper, walker2d, ant) runs `--episodes` stochastic episodes in the source env and in the
target env, with the same keys. It prints, and with --out writes as zeroshot<tag>.md / .json (with
the command, machine and date), each one's return, episode length and distance along +x (Fig. 5's
measure). A method trained in the target env adapts to it only if it beats the target row.
Returns are each env's own reward: the source envs pay a healthy bonus and a control cost, the
transfer tasks pay the x velocity only, so compare distances across the two, and returns only
within a target env.
"""
from __future__ import annotations

import argparse
import os
import sys

from cairl_jax import console, experts, outputs, tasks
from experiments import common, flags, grid
from experiments.transfer import TRANSFER_ENVS


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.zeroshot", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", default=",".join(TRANSFER_ENVS),
                   help=f"comma-separated target tasks, of {', '.join(TRANSFER_ENVS)} (default all)")
    p.add_argument("--episodes", type=int, default=20, help="evaluation episodes per env (default 20)")
    flags.add(p, "seed", 0, what="random seed of the episodes")
    p.add_argument("--actions", default="mean", metavar="MODE",
                   help="the expert's 'mean' action (default; as it acts in the demos) or 'sample'd actions")
    flags.add(p, "physics", "fast")
    p.add_argument("--out", default=None, help="directory for zeroshot<tag>.md / .json (default: print only)")
    p.add_argument("--tag", default="", help="suffix of the output names, e.g. _cpu (default none)")
    return p


def parse(argv=None):
    p = build_parser()
    args = p.parse_args(argv)
    args.envs = [e.strip() for e in args.envs.split(",") if e.strip()]
    bad = [e for e in args.envs if e not in TRANSFER_ENVS]
    if bad or not args.envs:
        p.error(f"--envs: unknown {bad}; valid: {', '.join(TRANSFER_ENVS)}")
    if args.episodes < 1:
        p.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.seed < 0:
        p.error(f"--seed must be >= 0, got {args.seed}")
    if args.actions not in ("mean", "sample"):
        p.error(f"--actions: unknown mode {args.actions!r}; valid choices: mean, sample")
    common.check_physics_flag(p, args.physics)
    if args.out is not None:
        common.check_output_dir(p, "out", args.out)
    for env in args.envs:
        try:
            experts.load_expert_policy(tasks.env_defaults(env)["source"])
        except ValueError as e:
            p.error(f"--envs {env}: {e}")
    return args


def _table(rows: dict, meta: dict) -> str:
    lines = ["# The source expert in each transfer task, unadapted (Fig. 5's no-learning reference)", "",
             f"`{meta['command']}` on {meta['device']} ({meta['machine']}), {meta['date']}.", "",
             "| target task | expert acting in | return | episode length | falls | distance (x) |", "|---|---|---|---|---|---|"]
    for target, r in rows.items():
        for role in ("source", "target"):
            s = r[role]
            lines.append(f"| {target} | {s['env']} | {s['return_mean']:.1f} ± {s['return_std']:.1f} | "
                         f"{s['length_mean']:.0f} | {s.get('falls', '-')}/{s['episodes']} | "
                         f"{s['distance_mean']:.2f} ± {s['distance_std']:.2f} |")
    first = next(iter(rows.values()))["source"]
    lines.insert(4, f"The expert acts with its {first.get('actions', 'sample')} actions under {first.get('physics', 'fast')} physics.")
    lines.insert(5, "")
    lines += ["", "Returns are each env's own reward (the transfer tasks pay the x velocity only), so compare "
              "returns within a target task and distances across the two rows."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    args = parse(argv)
    rows = {}
    for target in args.envs:
        source = tasks.env_defaults(target)["source"]
        rows[target] = r = experts.expert_in_envs(source, {"source": source, "target": target}, args.episodes,
                                                  args.seed, args.actions, args.physics)
        for role in ("source", "target"):
            s = r[role]
            print(f"{target}: {tasks.env_defaults(target)['source']} expert in {s['env']:<15} return "
                  f"{s['return_mean']:8.1f} ± {s['return_std']:7.1f}  length {s['length_mean']:5.0f}  "
                  f"distance {s['distance_mean']:6.2f}", flush=True)
    if args.out is not None:
        meta = grid.meta("experiments.zeroshot", argv)
        os.makedirs(args.out, exist_ok=True)
        base = os.path.join(args.out, f"zeroshot{args.tag}")
        outputs.write_json(base + ".json", {"meta": meta, "episodes": args.episodes, "seed": args.seed,
                                           "actions": args.actions, "physics": args.physics, "rows": rows})
        outputs.write_atomic(base + ".md", _table(rows, meta))
        print(f"wrote {base}.md, .json")
    return 0


if __name__ == "__main__":
    sys.exit(console.command_status(main))
