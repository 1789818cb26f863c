"""Write expert demonstrations to a versioned .npz file (format: cairl_jax/demos.py).

    python -m experiments.demos --env hopper --n 1000            # from experts/hopper.npz
    python -m experiments.demos --env multigoal_asym --n 500     # the scripted multi-goal expert

MuJoCo tasks roll out the shipped expert policy (experts/<env>.npz, or --expert), with sampled
actions; goal tasks use the scripted multi-modal expert. The file is written atomically, only
after every episode has been collected; an existing file is replaced only with --overwrite.
"""
from __future__ import annotations

import argparse
import os
import sys

from experiments import common
from experiments.expert import EXPERT_ENVS


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.demos", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    choices = EXPERT_ENVS + common.GOAL_TASKS
    p.add_argument("--env", required=True, help=f"task the expert acts in; one of {', '.join(choices)}")
    p.add_argument("--n", type=int, default=1000, help="number of episodes (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--expert", default=None, metavar="PATH",
                   help="expert policy file for MuJoCo tasks (default experts/<env>.npz)")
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
    out = args.out or os.path.join("demos", f"{args.env}-n{args.n}.npz")
    if os.path.exists(out) and not args.overwrite:
        parser.error(f"--out: {out} exists; pass --overwrite to replace it")
    if args.env not in common.GOAL_TASKS:
        try:
            common.load_expert_policy(args.env, args.expert)
        except ValueError as e:
            parser.error(f"--expert: {e}")
    import jax

    from cairl_jax.demos import collect_multigoal_demos, save_demos

    key = jax.random.PRNGKey(args.seed)
    if args.env in common.GOAL_TASKS:
        demos = collect_multigoal_demos(args.env, key, args.n)
    else:
        demos = common.expert_demos(args.env, key, args.n, args.expert)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    save_demos(out, demos)
    m = demos.metadata
    print(f"wrote {out}: {m['num_episodes']} episodes, {m['num_transitions']} transitions of {args.env}; "
          f"return {demos.episode_return.mean():.1f} ± {demos.episode_return.std():.1f}, "
          f"length {demos.episode_length.mean():.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
