"""Does behavioural cloning walk the multi-goal Ant? BC on the turned demos (`experts.turned_ant_demos`)
in the paper's observation ([torso xy, joint angles], 10) or the full one (29), from all four goals'
episodes or from the east goal's alone (`cairl_jax.demos.select_episodes`).

Usage: python -m docs.probes.ant_bc_probe OUT_DIR [ITERATIONS=400] [DEMOS=400] [NUM_ENVS=16] [SEED=0]
Four `experiments.run --algo bc --seed SEED` runs, each scored again with its mean action, of 1 seed in OUT_DIR/<obs>_<goals>[_s<SEED>]/ (a run whose
eval.json is there already is kept), then OUT_DIR/table[_s<SEED>].md. The demos are those `experiments.run`
makes for that seed.
"""
import csv
import json
import os
import sys

import jax

from cairl_jax.demos import save_demos, select_episodes
from cairl_jax import experts
from experiments import evaluate, run

out = sys.argv[1]
given = sys.argv[2:6]
iterations, num_demos, num_envs, seed = map(int, given + ["400", "400", "16", "0"][len(given):])
suffix = f"_s{seed}" if seed else ""
os.makedirs(out, exist_ok=True)
rows = []
for obs in ("paper", "full"):
    for goals in ("four", "east"):
        name = f"{obs}_{goals}{suffix}"
        flags = ["--env", "multigoal_ant", "--env-param", f"observation={obs}", "--algo", "bc", "--seeds", "1",
                 "--seed", str(seed), "--num-envs", str(num_envs), "--iterations", str(iterations), "--eval-episodes", "16",
                 "--out", out, "--name", name, "--overwrite", "--no-plots"]
        if goals == "east":
            demos = experts.turned_ant_demos(jax.random.PRNGKey(10_000 + seed), num_demos, observation=obs)
            path = os.path.join(out, f"east_{obs}{suffix}.npz")
            save_demos(path, select_episodes(demos, demos.episode_goal == 0))
            flags += ["--demos-file", path]
        else:
            flags += ["--demos", str(num_demos)]
        if not os.path.isfile(os.path.join(out, name, "eval.json")):
            assert run.main(flags) == 0, name
        mean_path = os.path.join(out, f"{name}_mean_actions.json")  # the policy's deterministic action (its
        if not os.path.isfile(mean_path):                              # heaviest component's mean), 16 episodes
            assert evaluate.main([os.path.join(out, name), "--episodes", "16", "--actions", "mean",
                                  "--out", mean_path]) == 0, name
        mean = json.load(open(mean_path))["rows"][0]["summary"]
        summary = json.load(open(os.path.join(out, name, "eval.json")))["summary"]
        with open(os.path.join(out, name, "metrics.csv")) as f:
            last = list(csv.DictReader(f))[-1]
        g = summary["goals"]
        rows.append(f"| {obs} | {goals} | {summary['return_mean']:.1f} ± {summary['return_std']:.1f} | "
                    f"{summary['distance_mean']:.1f} ± {summary['distance_std']:.1f} | {summary['length_mean']:.0f} | "
                    f"{float(last['expert_log_prob']):.2f} | {' '.join(f'{s:.2f}' for s in g['goal_shares'])} | "
                    f"{mean['return_mean']:.1f} ± {mean['return_std']:.1f} | {mean['distance_mean']:.1f} | "
                    f"{mean['length_mean']:.0f} | {mean['falls']}/{mean['episodes']} | {mean['success']:.2f} |")
table = "\n".join([f"BC, seed {seed}, {iterations} iterations, {num_envs} envs, 16 evaluation episodes, demos of "
                   f"{num_demos} turned episodes (east: their east quarter).", "",
                   "Sampled actions (the run's evaluation), then the mean action (`experiments.evaluate --actions mean`).",
                   "", "| observation | demos | return | final x (m) | length | log pi(a_E\\|s_E) at the end | "
                   "goal shares E W N S | mean action: return | final x (m) | length | falls | success |",
                   "|---|---|---|---|---|---|---|---|---|---|---|---|"] + rows)
open(os.path.join(out, f"table{suffix}.md"), "w").write(table + "\n")
print(table)
