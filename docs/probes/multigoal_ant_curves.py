"""Per-iteration means over seeds of multigoal_ant runs -> curves.csv, episode_length.png, episode_return.png,
expert_log_prob.png, and episode_return_wall.png (the return against the run's wall time, compile and any
BC start included: the axis on which runs of different methods had equal compute). experiments.run spreads a
chunk's seconds evenly over its iterations, so iteration 1, whose chunk also holds the compile and any BC start,
is left out of that plot.

Usage: python -m docs.probes.multigoal_ant_curves OUT_DIR LABEL=RUN_DIR/metrics.csv ...
"""
import sys
import pandas as pd
from cairl_jax.plots import curves_against_steps

runs = dict(a.split("=", 1) for a in sys.argv[2:])  # label=metrics.csv
out = sys.argv[1]
rows = []
lengths, returns, logp, by_wall = {}, {}, {}, {}
seeds = set()
for label, path in runs.items():
    raw = pd.read_csv(path)
    seeds.add(raw["seed"].nunique())
    d = raw.groupby("iteration").mean(numeric_only=True)
    d = d[(d.index % 10 == 1) | (d.index == d.index.max())]
    steps = d.index * 2048 * 32
    lengths[label] = (steps, d["episode_length"])
    returns[label] = (steps, d["episode_return"])
    logp[label] = (steps, d["expert_log_prob"])
    by_wall[label] = (d["wall_s"][d.index > 1], d["episode_return"][d.index > 1])
    rows.append(pd.DataFrame({"run": label, "iteration": d.index, "env_steps_per_seed": steps,
                              "wall_s": d["wall_s"], "episode_length": d["episode_length"],
                              "episode_return": d["episode_return"],
                              "expert_log_prob": d["expert_log_prob"], "entropy": d["entropy"]}))
pd.concat(rows).round(4).to_csv(f"{out}/curves.csv", index=False)
mean = f"mean of {seeds.pop()} seeds" if len(seeds) == 1 else "mean over seeds"
title = "multigoal_ant, 2048 envs per seed"
curves_against_steps(lengths, f"{out}/episode_length.png", f"training episode length ({mean})", title)
curves_against_steps(returns, f"{out}/episode_return.png", f"episode return ({mean})", title)
curves_against_steps(logp, f"{out}/expert_log_prob.png", "log pi(a_E | s_E) on the demos", title)
curves_against_steps(by_wall, f"{out}/episode_return_wall.png", f"episode return ({mean})", title,
                     xlabel="wall time of the run, s")
