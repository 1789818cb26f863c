"""Fig. 5-style learning curves of the GPU runs in this directory, from `curves.csv` (each run's training
episode return per seed and iteration, a column of its metrics.csv; these runs did not record wall time):
    python docs/results/fig5_gpu/make_curves.py   (writes docs/results/fig5_gpu/curves.png)"""
import csv
import json
import os

import numpy as np

from cairl_jax import plots

HERE = os.path.dirname(os.path.abspath(__file__))
PANELS = {"slope_hopper, 300 it, 5 seeds": ["slope_hopper_cairl_softplus_5seeds", "slope_hopper_gail_5seeds",
                                             "slope_hopper_airl_5seeds"],
          "slope_walker2d, 300 it": ["slope_walker2d_cairl_softplus", "slope_walker2d_gail", "slope_walker2d_airl"],
          "slope_walker2d, 900 it": ["slope_walker2d_cairl_softplus_900", "slope_walker2d_gail_900",
                                     "slope_walker2d_airl_900_partial"],  # AIRL stopped at 880,
          "crippled_ant, 300 it": ["crippled_ant_cairl_softplus", "crippled_ant_gail", "crippled_ant_airl"]}


ROWS = list(csv.DictReader(open(os.path.join(HERE, "curves.csv"))))


def curve(run: str) -> dict:
    """One run's {"return": [S, N] training episode returns (NaN where no episode ended), "env_steps": [N]
    per seed}."""
    rows = [r for r in ROWS if r["run"] == run]
    seeds = sorted({int(r["seed"]) for r in rows})
    first = [r for r in rows if int(r["seed"]) == seeds[0]]
    config = json.load(open(os.path.join(HERE, run, "config.json")))["config"]
    per_iteration = config["num_envs"] * config["unroll_length"]
    return {"return": np.array([[float(r["episode_return"] or "nan") for r in rows if int(r["seed"]) == s]
                                for s in seeds]),
            "env_steps": np.array([int(r["iteration"]) * per_iteration for r in first])}


def algo(panel: str, run: str) -> str:
    """'slope_walker2d_cairl_softplus_900' in panel 'slope_walker2d, ...' -> 'cairl_softplus'."""
    name = run[len(panel.split(",")[0]) + 1:]
    for suffix in ("_5seeds", "_partial", "_900"):
        name = name.removesuffix(suffix)
    return name


curves = {f"{panel} / {algo(panel, run)}": curve(run) for panel, runs in PANELS.items() for run in runs}
plots.transfer_curves(curves, os.path.join(HERE, "curves.png"))
print("wrote", os.path.join(HERE, "curves.png"))
