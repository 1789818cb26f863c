"""The table of `docs/probes/multigoal_leads.sh`'s sweeps: one row per (setting, method), with the
pooled and per-seed goal shares, from docs/results/multimodal/asym_<name>.json.

    python docs/probes/multigoal_leads_table.py   # writes docs/results/multimodal/leads.md
"""
import itertools
import json
import os
import re
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
from experiments.table2 import seed_label  # noqa: E402  (the goal a seed commits to, as table2.md names it)

HERE = os.path.dirname(os.path.abspath(__file__))
DIR = os.path.join(HERE, "..", "results", "multimodal")
SETTINGS = {  # name -> what differs from our defaults
    "default": "our defaults: 64 envs x 32 steps, batch advantages, plain value loss, h_bar once per update",
    "step": "h_bar(s') from the current parameters at every gradient step (App. D.2)",
    "timeouts": "time-limit cuts as true terminals (value 0, h_bar = 0), as PPO2 does",
    "ppo2": "PPO2's shape: 1 env x 2048 steps, per-minibatch advantages, clipped value loss",
    "ppo2_step": "ppo2 + h_bar(s') from the current parameters at every gradient step (App. D.2)",
    "nowalls": "no walls (an unbounded plane)",
    "limit100": "time limit 100 steps (ours: 400)",
    "radius2": "goal radius 2 (ours: 0.5)",
    "timeouts10": "timeouts as terminals, 10 seeds (other keys than the 5-seed rows: split(PRNGKey(0), 10))",
    "ppo2_timeouts": "PPO2's shape and timeouts as terminals together",
    "ppo2_timeouts10": "PPO2's shape and timeouts as terminals, 10 seeds (keys split(PRNGKey(0), 10))",
    "ppo2_timeouts_step": "ppo2_timeouts + h_bar(s') from the current parameters at every gradient step (App. D.2)",
    "ppo2_timeouts_pooled": "ppo2_timeouts + the observation normaliser over the rollout and the expert rows (--obs-norm pooled)",
    "symmetric": "the symmetric `multigoal` task (Fig. 2, left), timeouts as terminals",
    "state_bonus": "our defaults, CAIRL (linear) with d_phi(s) added to PPO's reward (docs/probes/cairl_state_bonus.py; not in the paper)",
    "ppo2_timeouts_bc500": "ppo2_timeouts after 500 iterations of behavioural cloning (--bc-warm-start 500; not in the paper)",
}
LINE = re.compile(r"^(\S+)\s+-\s+len\s+([\d.]+) ±\s+([\d.]+)\s+right ([\d.]+) ± [\d.]+\s+success ([\d.]+)\s+goals "
                  r"([\d. ]+?)\s+by seed (.*)$")
WALL = re.compile(r"^(\S+): \d+ lanes x \d+ iterations in ([\d.]+) s")


def rows_from_log(path):
    """{algo: (row, wall)} from a sweep's printed lines (a run stopped before it wrote its JSON)."""
    rows, walls = {}, {}
    for line in open(path):
        m, w = LINE.match(line.strip()), WALL.match(line.strip())
        if m:
            rows[m[1]] = {"episode_length_mean": float(m[2]), "episode_length_std": float(m[3]),
                          "right_ratio": float(m[4]), "success": float(m[5]),
                          "goal_shares": [float(g) for g in m[6].split()],
                          "seed_goal_shares": [[float(g) for g in seed.split("/")] for seed in m[7].split()]}
        if w:
            walls[w[1]] = float(w[2])
    return {a: (r, walls.get(a, float("nan"))) for a, r in rows.items()}


def subset_reading(seed_shares, seed_lengths=None, k=4):
    """The paper's numbers may pool a few seeds, each on its own goal (the issue on multi-modality): over
    every k-seed subset of a run's seeds, the share of subsets whose pooled right-side share lies in
    Table 2's 0.25 +- 0.05, whose success is >= 0.95, whose episode length is <= 60 (where the run
    recorded per-seed lengths), and all of them. Seeds have equal episode counts, so pooling is a mean."""
    shares = np.asarray(seed_shares, np.float64)  # [S, G]
    subsets = [list(c) for c in itertools.combinations(range(shares.shape[0]), k)]
    right = np.array([shares[c, 0].mean() for c in subsets])
    success = np.array([shares[c].sum(1).mean() for c in subsets])
    ok = {"right 0.20-0.30": (right >= 0.2) & (right <= 0.3), "success >= 0.95": success >= 0.95}
    if seed_lengths is not None:
        ok["length <= 60"] = np.array([np.mean(np.asarray(seed_lengths)[c]) for c in subsets]) <= 60
    ok["all"] = np.logical_and.reduce(list(ok.values()))
    return len(subsets), {name: float(v.mean()) for name, v in ok.items()}, float(np.median(right)), float(np.median(success))


def main() -> int:
    lines = ["# Multi-modality leads on multigoal_asym (Table 2's task), and the symmetric multigoal", "",
             "Made by `bash docs/probes/multigoal_leads.sh`, tabulated by `python docs/probes/multigoal_leads_table.py`.",
             "Each row: 5 seeds (10 where it says so) trained as one vmapped program, 300 iterations of 2048 env steps, 200 stochastic",
             "evaluation episodes per seed. Expert (the scripted one, 500 demos): see each JSON's `expert`.", "",
             "| setting | method | ep. length | right-side | success | pooled E/W/N/S | by seed | wall s | date, machine |",
             "|---|---|---|---|---|---|---|---|---|"]
    found, readings = 0, []
    for name, what in SETTINGS.items():
        # asym_<name>.json, or the parts of a setting run one method at a time: asym_<name>_<part>.json,
        # and asym_<name>_<part>.log (a sweep's printed lines, where it stopped before writing its JSON)
        # (a longer setting's files, asym_ppo2_timeouts.json for ppo2, are that setting's, not parts)
        longer = [other for other in SETTINGS if other != name and other.startswith(f"{name}_")]
        parts = sorted(f for f in os.listdir(DIR) if f == f"asym_{name}.json" or (
            f.startswith(f"asym_{name}_") and f.endswith((".json", ".log"))
            and not any(f.startswith(f"asym_{other}") for other in longer)))
        if not parts:
            lines.append(f"| {name}: {what} | - | not run | | | | | | |")
            continue
        done = {}
        for part in parts:
            if part.endswith(".log"):
                done.update({a: (r, wall, f"see {part}") for a, (r, wall) in rows_from_log(os.path.join(DIR, part)).items()})
                continue
            with open(os.path.join(DIR, part)) as f:
                d = json.load(f)
            when = f"{d['meta']['date']}, {d['meta']['device']}"
            done.update({algo: (res["rows"][0], res["wall_s_incl_compile"], when) for algo, res in d["results"].items()})
        found += 1
        for algo, (r, wall, when) in done.items():
            if len(r["seed_goal_shares"]) >= 8:
                readings.append((name, algo, r))
            lines.append(
                f"| {name}: {what} | {algo} | {r['episode_length_mean']:.1f} ± {r['episode_length_std']:.1f} | "
                f"{r['right_ratio']:.3f} | {r['success']:.3f} | {'/'.join(f'{g:.2f}' for g in r['goal_shares'])} | "
                f"{' '.join(seed_label(s) for s in r['seed_goal_shares'])} | {wall:.0f} | {when} |")
    lines += ["", "Right-side: share of episodes ending at the east goal (60, 0); the expert's is 0.25. By seed: the",
              "goal a seed sends >= 95% of its episodes to, else its four shares. Episodes cut by the time limit",
              "count at the limit's length and reach no goal.", ""]
    if readings:
        lines += ["## The pooled reading: four seeds at a time", "",
                  "Table 2's figures fit a few seeds pooled, each on its own goal. Over every 4-seed subset of a run "
                  "with >= 8 seeds (`subset_reading`), the share of subsets inside each of Table 2's targets:", "",
                  "| setting | method | subsets | right 0.20-0.30 | success >= 0.95 | length <= 60 | all | median right | "
                  "median success |", "|---|---|---|---|---|---|---|---|---|"]
        for name, algo, r in readings:
            n, ok, right, success = subset_reading(r["seed_goal_shares"], r.get("seed_episode_length_mean"))
            length = f"{ok['length <= 60']:.3f}" if "length <= 60" in ok else "not recorded"
            lines.append(f"| {name} | {algo} | {n} | {ok['right 0.20-0.30']:.3f} | {ok['success >= 0.95']:.3f} | "
                         f"{length} | {ok['all']:.3f} | {right:.3f} | {success:.3f} |")
        lines.append("")
    with open(os.path.join(DIR, "leads.md"), "w") as f:
        f.write("\n".join(lines))
    print("\n".join(lines))
    return 0 if found else 1


if __name__ == "__main__":
    sys.exit(main())
