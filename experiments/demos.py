"""Write expert demonstrations to a versioned .npz file (format: cairl_jax/demos.py).

    python -m experiments.demos --env hopper --n 1000            # from experts/hopper.npz
    python -m experiments.demos --env multigoal_asym --n 500     # the scripted multi-goal expert

MuJoCo tasks roll out the shipped expert policy (experts/<env>.npz, or --expert) acting with its
deterministic mean action (--demo-actions mean, the default) or sampled actions (sample), under a
physics preset (--physics); episodes that end in a fall are dropped and more are rolled out, unless
--keep-falls. The file's metadata records the mode, the preset and every episode rolled out (its
return, length and how it ended). Goal tasks use the scripted multi-modal expert. The file is
written atomically, only after every episode has been collected; an existing file is replaced only
with --overwrite.
"""
from __future__ import annotations

import argparse
import os
import sys

import envs_mjx
from experiments import common, flags
from experiments.expert import EXPERT_ENVS


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.demos", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    choices = EXPERT_ENVS + common.GOAL_TASKS
    p.add_argument("--env", required=True, help=f"task the expert acts in; one of {', '.join(choices)}")
    p.add_argument("--n", type=int, default=1000, help="number of episodes (default 1000)")
    flags.add(p, "seed", 0, what="random seed of the episodes")
    p.add_argument("--expert", default=None, metavar="PATH",
                   help="expert policy file for MuJoCo tasks (default experts/<env>.npz)")
    p.add_argument("--demo-actions", default="mean", metavar="MODE",
                   help="MuJoCo experts: 'mean' (the deterministic mean action; default) or 'sample' (with its noise)")
    p.add_argument("--keep-falls", action="store_true",
                   help="keep episodes that ended in a fall (default: drop them and roll out more, up to 20 per one asked for)")
    flags.add(p, "physics", "fast")
    p.add_argument("--out", default=None, help="output .npz (default demos/<env>-n<N>.npz)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.env not in EXPERT_ENVS + common.GOAL_TASKS:
        parser.error(f"--env: no expert for {args.env!r}; valid choices: {', '.join(EXPERT_ENVS + common.GOAL_TASKS)}")
    if args.n < 1:
        parser.error(f"--n must be >= 1, got {args.n}")
    if args.expert is not None and args.env in common.GOAL_TASKS:
        parser.error(f"--expert: {args.env} uses the scripted expert, not a policy file")
    from cairl_jax.demos import DEMO_ACTIONS

    if args.demo_actions not in DEMO_ACTIONS:
        parser.error(f"--demo-actions: unknown mode {args.demo_actions!r}; valid choices: {', '.join(DEMO_ACTIONS)}")
    common.check_physics_flag(parser, args.physics)
    if args.env in common.GOAL_TASKS and (args.physics != "fast" or args.demo_actions != "mean"):
        parser.error(f"--physics/--demo-actions: {args.env} uses the scripted expert of a point mass (no presets, no modes)")
    out = args.out or os.path.join("demos", f"{args.env}-n{args.n}.npz")
    if os.path.exists(out) and not args.overwrite:
        parser.error(f"--out: {out} exists; pass --overwrite to replace it")
    if args.env not in common.GOAL_TASKS:
        try:
            common.load_expert_policy(args.env, args.expert)
        except ValueError as e:
            parser.error(f"--expert: {e}")
        try:
            envs_mjx.make(args.env, physics=args.physics)
        except ValueError as e:
            parser.error(f"--physics: {e}")
    import jax

    from cairl_jax.demos import collect_multigoal_demos, demo_summary, describe_demos, save_demos

    key = jax.random.PRNGKey(args.seed)
    if args.env in common.GOAL_TASKS:
        demos = collect_multigoal_demos(args.env, key, args.n)
    else:
        try:
            demos = common.expert_demos(args.env, key, args.n, args.expert, demo_actions=args.demo_actions,
                                        keep_falls=args.keep_falls, physics=args.physics)
        except ValueError as e:  # e.g. every episode fell: nothing is written
            print(f"error: {e}", file=sys.stderr)
            return 1
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    save_demos(out, demos)
    print(f"wrote {out}: {demos.metadata['num_transitions']} transitions; {describe_demos(demo_summary(demos))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
