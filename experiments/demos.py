"""Write expert demonstrations to a versioned .npz file (format: cairl_jax/demos.py).

    python -m experiments.demos --env hopper --n 1000            # from experts/hopper.npz
    python -m experiments.demos --env multigoal_asym --n 500     # the scripted multi-goal expert
    python -m experiments.demos --env multigoal_ant --n 2000     # the ant expert, steered east and turned
    python -m experiments.demos --env multigoal_ant --n 2000 --observation full   # the same in the full observation
    # merged evenly from uni-modal experts (App. C.1), one --expert per file:
    python -m experiments.demos --env multigoal_ant --n 2000 --expert experts/multigoal_ant-goal0-seed0.npz ...

MuJoCo tasks roll out the shipped expert policy (experts/<env>.npz, or --expert) acting with its
deterministic mean action (--demo-actions mean, the default) or sampled actions (sample), under a
physics preset (--physics); episodes that end in a fall are dropped and more are rolled out, unless
--keep-falls. The file's metadata records the mode, the preset and every episode rolled out (its
return, length and how it ended). The point-mass goal tasks use the scripted multi-modal expert.
multigoal_ant by default takes a quarter of --n from the shipped ant expert steered to the east goal and
turns those episodes onto the other three goals (Ant's four-fold symmetry; `experts.turned_ant_demos`);
with --expert files it merges --n episodes evenly from uni-modal experts instead (one --expert each,
trained with `experiments.expert --env multigoal_ant --goal G`). Either set is recorded in the
multi-goal task itself and refused if a goal ends fewer than --min-goal-share of the episodes. The file is
written atomically, only after every episode has been collected; an existing file is replaced only
with --overwrite.
"""
from __future__ import annotations

import argparse
import os
import sys

import jax

import envs_mjx
from cairl_jax.demos import (check_goal_coverage, collect_multigoal_demos, demo_summary, describe_demos, goal_counts,
                             merge_demos, save_demos)
from cairl_jax import console, experts, tasks
from experiments import common, flags
from experiments.expert import EXPERT_ENVS, GOAL_EXPERT_ENVS

CHOICES = EXPERT_ENVS + GOAL_EXPERT_ENVS + tasks.GOAL_TASKS


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.demos", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", required=True, help=f"task the expert acts in; one of {', '.join(CHOICES)}")
    p.add_argument("--n", type=int, default=1000, help="number of episodes (default 1000)")
    flags.add(p, "seed", 0, what="random seed of the episodes")
    p.add_argument("--expert", action="append", default=None, metavar="PATH",
                   help="expert policy file for MuJoCo tasks (default experts/<env>.npz); for "
                        f"{', '.join(GOAL_EXPERT_ENVS)}, one per uni-modal expert, repeated (--n is split evenly over "
                        "them; default: the ant expert steered east, its episodes turned onto every goal)")
    p.add_argument("--min-goal-share", type=flags.finite_float, default=0.1, metavar="SHARE",
                   help=f"{', '.join(GOAL_EXPERT_ENVS)}: each goal must end at least this share of the merged episodes "
                        "(default 0.1)")
    flags.add(p, "demo_actions", "mean")
    flags.add(p, "keep_falls", False, what=flags.SPECS["keep_falls"][1] + ", up to 20 per one asked for")
    flags.add(p, "physics", "fast")
    p.add_argument("--observation", default="paper", choices=("paper", "full"),
                   help=f"{', '.join(GOAL_EXPERT_ENVS)}'s turned demos (no --expert): record the paper's observation "
                        "([torso xy, joint angles], the default) or the full one (and height, orientation, velocities; "
                        "for training with --env-param observation=full)")
    p.add_argument("--out", default=None, help="output .npz (default demos/<env>-n<N>.npz)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.env not in CHOICES:
        parser.error(f"--env: no expert for {args.env!r}; valid choices: {', '.join(CHOICES)}")
    if args.n < 1:
        parser.error(f"--n must be >= 1, got {args.n}")
    if args.expert is not None and args.env in tasks.GOAL_TASKS:
        parser.error(f"--expert: {args.env} uses the scripted expert, not a policy file")
    _check_experts(parser, args)
    if args.observation != "paper" and (args.env not in GOAL_EXPERT_ENVS or args.expert):
        parser.error(f"--observation: only {', '.join(GOAL_EXPERT_ENVS)}'s turned demos (without --expert) take it")
    flags.check(parser, args, ("demo_actions",))
    common.check_physics_flag(parser, args.physics)
    if args.env in tasks.GOAL_TASKS and (args.physics != "fast" or args.demo_actions != "mean"):
        parser.error(f"--physics/--demo-actions: {args.env} uses the scripted expert of a point mass (no presets, no modes)")
    out = args.out or os.path.join("demos", f"{args.env}-n{args.n}.npz")
    if os.path.exists(out) and not args.overwrite:
        parser.error(f"--out: {out} exists; pass --overwrite to replace it")
    common.check_output_file(parser, "out", out, make_parent=True)
    if args.env not in tasks.GOAL_TASKS:
        turned = args.env in GOAL_EXPERT_ENVS and not args.expert  # the ant expert's, steered and turned
        if turned and (args.demo_actions != "mean" or args.keep_falls):
            parser.error(f"--demo-actions/--keep-falls: {args.env}'s turned demos take the ant expert's mean actions "
                         "in episodes that reach the goal (pass --expert files for other choices)")
        for path in args.expert or [None]:
            try:
                experts.load_expert_policy(tasks.env_defaults(args.env)["expert"] if turned else args.env, path)
            except ValueError as e:
                parser.error(f"--expert: {e}")
        try:
            envs_mjx.make(args.env, physics=args.physics)
        except ValueError as e:
            parser.error(f"--physics: {e}")
    key = jax.random.PRNGKey(args.seed)
    if args.env in tasks.GOAL_TASKS:
        demos = collect_multigoal_demos(args.env, key, args.n)
    else:
        try:
            demos = _expert_episodes(args, key)
        except ValueError as e:  # e.g. every episode fell, or a goal is missing: nothing is written
            print(f"error: {e}", file=sys.stderr)
            return 1
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    save_demos(out, demos)
    print(f"wrote {out}: {demos.metadata['num_transitions']} transitions; {describe_demos(demo_summary(demos))}")
    return 0


def _check_experts(parser, args) -> None:
    """--expert: one file at most for a MuJoCo task; one or more for a goal expert task, over which --n splits evenly."""
    if args.env in GOAL_EXPERT_ENVS:
        if not args.expert and args.n % 4:
            parser.error(f"--n {args.n}: the turned ant expert's demos need a multiple of 4 (a quarter per goal)")
        if args.expert and args.n % len(args.expert):
            parser.error(f"--n {args.n}: must split evenly over the {len(args.expert)} --expert files")
        if not 0 <= args.min_goal_share <= 1:
            parser.error(f"--min-goal-share must be in [0, 1], got {args.min_goal_share}")
    elif args.expert is not None and len(args.expert) > 1:
        parser.error(f"--expert: {args.env} takes one expert file, got {len(args.expert)}")


def _expert_episodes(args, key):
    """The demos of the policy file(s): one expert's, or the goal experts' merged and checked for every goal."""
    def episodes(path, part_key, n):
        return experts.expert_demos(args.env, part_key, n, path, demo_actions=args.demo_actions,
                                   keep_falls=args.keep_falls, physics=args.physics)

    if args.env not in GOAL_EXPERT_ENVS:
        return episodes(args.expert[0] if args.expert else None, key, args.n)
    num_goals = envs_mjx.make(args.env).unwrapped.num_goals
    if not args.expert:
        demos = experts.turned_ant_demos(key, args.n, args.physics, observation=args.observation)
        print(f"  episodes per goal: {check_goal_coverage(demos, num_goals, args.min_goal_share).tolist()}", file=sys.stderr)
        return demos
    parts = [episodes(path, jax.random.fold_in(key, i), args.n // len(args.expert)) for i, path in enumerate(args.expert)]
    for path, part in zip(args.expert, parts):
        print(f"  {path}: {describe_demos(demo_summary(part))}; episodes per goal "
              f"{goal_counts(part, num_goals).tolist()}", file=sys.stderr)
    demos = merge_demos(parts, args.env, {**envs_mjx.params(args.env), **envs_mjx.physics_params(args.env, args.physics)})
    counts = check_goal_coverage(demos, num_goals, args.min_goal_share)
    print(f"  merged: episodes per goal {counts.tolist()}, {int(demos.episode_length.size - counts.sum())} at no goal",
          file=sys.stderr)
    return demos


if __name__ == "__main__":
    sys.exit(console.command_status(main))
