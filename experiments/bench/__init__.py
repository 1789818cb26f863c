"""Benchmarks that print figures (never run as tests).

    python -m experiments.bench seeds [--env multigoal] [--algo cairl] [--seeds 1,16] [--iterations 20]

    python -m experiments.bench envs [--envs hopper,brax:hopper] [--num-envs 2048,8192]
    python -m experiments.bench train [--envs hopper,ant,humanoid] [--num-envs 2048,8192,32768]
                                      [--algos cairl,gail,airl] [--shard none|seeds|envs] [--out PREFIX]
    python -m experiments.bench merge A.json B.json --out PREFIX
    python -m experiments.bench brax-ppo [--env hopper] [--num-envs 2048] [--timesteps 5000000] [--json PATH]

`seeds`: wall time of `--iterations` training iterations (after compiling) for each seed count,
as one vmapped program, its ratio to the first count, seed-iterations/s and total env-steps/s
against the first count (e.g. 8 seeds at x4 = half the per-seed speed); plus the wall time,
compile included, of one full default-length run of a single seed. Writes a JSON record with --json PATH.

`envs`: raw env-steps/s with uniform random actions, ours and brax's (mjx backend).

`train`: for each env, N and algo, training env-steps/s of the whole train step (rollout with
auto-resets, discriminator updates, PPO epochs; policy gaussian, a dummy expert of random
numbers), the ratio to raw stepping of the same env and N, compile time (first call minus a
steady one), peak device memory and XLA's memory account of the program. Prints a markdown
table; writes PREFIX.json and PREFIX.md (card, versions, date, command) after every row.
`--quick` is a CPU smoke run. `merge A.json B.json --out PREFIX` joins records of separate
commands (e.g. one per env, to stay inside a time limit) into one table.

`brax-ppo`: brax's own PPO (`brax.training.agents.ppo`) on brax's env on the mjx backend, the
reference of issue 6 and DESIGN.md section 5, in the same process and on the same card as our
figures: its train-steps/s between evaluations (brax's `training/sps`), the wall time with
compilation, and the final evaluation return. brax.training calls `jax.device_put_replicated`,
which newer JAX removed; where it is missing we supply a one-line equivalent.

One module per subcommand (seeds, envs, train and merge, brax_ppo), their shared pieces in timing.
"""
from __future__ import annotations

import argparse
import sys

from experiments.bench import brax_ppo, envs, seeds, train


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="what", required=True)
    for module in (seeds, envs, train):
        module.add_parser(sub)
    brax_ppo.add_parser(sub)
    train.add_merge_parser(sub)
    args = p.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    return args.run(args, p)
