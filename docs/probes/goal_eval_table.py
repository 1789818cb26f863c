"""Pool `experiments.evaluate` JSON files of goal tasks (one per run, each with several seeds' policies)
into one markdown table: per run and way of acting, the pooled return, length, fall rate and success,
the share of episodes ending at each goal, the share passing near each goal, and how many seeds reached
every goal.

Usage: python -m docs.probes.goal_eval_table OUT.md LABEL=RUN_DIR/eval_cpu.json ...
"""
import json
import sys

import numpy as np

from cairl_jax import evaluation


def pooled_rows(rows):
    """rows: one evaluate row per seed (same way of acting) -> the table's cells, pooled over seeds (goal
    shares by `evaluation.multigoal_summary`, as experiments.run reports them)."""
    per = [r["per_episode"] for r in rows]
    stack = lambda k: np.stack([np.asarray(p[k], np.float64) for p in per])  # [S, E]
    goal, near = stack("goal_index").astype(np.int64), stack("near_goal")
    num_goals = len(per[0]["goal_distance"][0])
    goals = evaluation.multigoal_summary(stack("length"), goal, num_goals)
    shares = lambda values: " ".join(f"{x:.3f}" for x in values)
    all_goals = sum(min(seed) > 0 for seed in goals["seed_goal_shares"])
    fell_not_goal = np.mean(stack("fell") * (goal < 0))
    return [f"{stack('return').mean():.1f}", f"{goals['episode_length_mean']:.0f}", f"{fell_not_goal:.2f}",
            f"{goals['success']:.3f}", shares(goals["goal_shares"]),
            f"{np.mean(near >= 0):.2f}; {shares(np.mean(near == g) for g in range(num_goals))}",
            f"{all_goals} of {len(per)}"]


def main(out, runs):
    radius = None
    lines = ["| run | actions | return | length | fell | success | goals reached E W N S | near: any; E W N S "
             "| seeds reaching all goals |", "|---|---|---|---|---|---|---|---|---|"]
    for label, path in runs:
        with open(path) as f:
            rows = json.load(f)["rows"]
        for actions in sorted({r["actions"] for r in rows}):
            picked = [r for r in rows if r["actions"] == actions]
            radius = picked[0]["summary"]["near_radius"]
            lines.append("| " + " | ".join([label, actions] + pooled_rows(picked)) + " |")
    head = (f"`python -m docs.probes.goal_eval_table {out} " + " ".join(f"{l}={p}" for l, p in runs) + "`\n\n"
            f"Pooled over each run's seeds. fell: ended on a true terminal state not at a goal; near: the "
            f"path passed within {radius} of a goal, counted at the nearest one.\n\n")
    with open(out, "w") as f:
        f.write(head + "\n".join(lines) + "\n")
    print(head + "\n".join(lines))


if __name__ == "__main__":
    if len(sys.argv) < 3 or any("=" not in a for a in sys.argv[2:]):
        sys.exit(__doc__)
    main(sys.argv[1], [tuple(a.split("=", 1)) for a in sys.argv[2:]])
