"""Each value of a finished `experiments.run --grid` run as a finished run folder of its own.

    python -m experiments.split_grid runs/hopper_gail_lanes                 # beside it: <name>_demos4, <name>_demos100
    python -m experiments.split_grid runs/hopper_gail_lanes --out cells/

A grid run trains seeds x values lanes as one program (the fastest layout on a GPU:
docs/results/table4/throughput.md). The tools that read run folders one cell at a time
(`experiments.table4 --from-runs`, `experiments.scoring`, `experiments.evaluate`) read a value's folder
as a run of `--seeds` seeds at that value (`cairl_jax.grid_runs`): config.json with the value set and
`split_from` naming the grid run, eval.json with the value's summary, seeds and last quarter, its lanes'
metrics, evaluations, policies and rewards as seeds 0..S-1. A run whose value folder exists already is not
split (exit 2, naming it; runs before it on the command line are); nor is a grid over the task's parameter.
"""
from __future__ import annotations

import argparse
import sys

from cairl_jax.grid_runs import split


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.split_grid", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", nargs="+", metavar="RUN_DIR", help="finished experiments.run --grid directories")
    p.add_argument("--out", default=None, help="where the folders go (default: beside each run)")
    args = p.parse_args(argv)
    for run_dir in args.run:
        try:
            for dest in split(run_dir, args.out):
                print(f"wrote {dest}")
        except ValueError as e:
            p.error(str(e))
    return 0


if __name__ == "__main__":
    sys.exit(main())
