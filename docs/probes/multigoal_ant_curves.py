"""Per-iteration means over seeds of multigoal_ant runs -> curves.csv, episode_length.png, episode_return.png,
expert_log_prob.png.

Usage: python -m docs.probes.multigoal_ant_curves OUT_DIR LABEL=RUN_DIR/metrics.csv ...
"""
import sys
import pandas as pd
from experiments.plots import curves_against_steps

runs = dict(a.split("=") for a in sys.argv[2:])  # label=metrics.csv
out = sys.argv[1]
rows = []
lengths, returns, logp = {}, {}, {}
for label, path in runs.items():
    d = pd.read_csv(path).groupby("iteration").mean(numeric_only=True)
    d = d[(d.index % 10 == 1) | (d.index == d.index.max())]
    steps = d.index * 2048 * 32
    lengths[label] = (steps, d["episode_length"])
    returns[label] = (steps, d["episode_return"])
    logp[label] = (steps, d["expert_log_prob"])
    rows.append(pd.DataFrame({"run": label, "iteration": d.index, "env_steps_per_seed": steps,
                              "episode_length": d["episode_length"], "episode_return": d["episode_return"],
                              "expert_log_prob": d["expert_log_prob"], "entropy": d["entropy"]}))
pd.concat(rows).round(4).to_csv(f"{out}/curves.csv", index=False)
curves_against_steps(lengths, f"{out}/episode_length.png", "training episode length (mean of 3 seeds)",
                     "multigoal_ant, 2048 envs per seed (H100)")
curves_against_steps(returns, f"{out}/episode_return.png", "episode return (3-seed mean)",
                     "multigoal_ant, 2048 envs per seed (H100)")
curves_against_steps(logp, f"{out}/expert_log_prob.png", "log pi(a_E | s_E) on the demos",
                     "multigoal_ant, 2048 envs per seed (H100)")
