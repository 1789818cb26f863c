"""Does a multi-goal Ant reward pay for all four goals? Each learned reward file scored on held-out
turned demos (full observation), per goal: the mean of r(s, a_E) on the expert's steps, of r(s, a)
with uniform random actions a in the same states, and the share of steps where the expert's action
earns more than the random one. A reward that pays one goal's walking only shows one high column.

Usage: python -m docs.probes.ant_reward_by_goal OUT.md LABEL=REWARD.npz ... [--episodes N]
(default 200 held-out episodes, 50 per goal, from demo key 7; experiments.run draws its demos with key 10000 + seed)
"""
import argparse
import datetime
import sys

import jax
import numpy as np

import cairl_jax
from cairl_jax import experts

GOALS = "E W N S".split()


def by_goal(reward, demos, key):
    obs, act = demos.transitions.obs, demos.transitions.action
    goal = demos.episode_goal[demos.episode_id]  # [N]: the goal of each step's episode
    rand = np.asarray(jax.random.uniform(key, act.shape, minval=-1.0, maxval=1.0))
    r_e, r_rand = (np.asarray(jax.jit(reward.reward)(obs, a)) for a in (act, rand))
    return [(r_e[goal == g].mean(), r_rand[goal == g].mean(), (r_e > r_rand)[goal == g].mean()) for g in range(4)]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("out")
    p.add_argument("rewards", nargs="+", metavar="LABEL=REWARD.npz")
    p.add_argument("--episodes", type=int, default=200)
    args = p.parse_args()
    demos = experts.turned_ant_demos(jax.random.PRNGKey(7), args.episodes, observation="full")
    lines = ["| reward | " + " | ".join(f"{g}: r(s,a_E), r(s,a_rand), a_E wins" for g in GOALS) + " |",
             "|---|" + "---|" * 4]
    for item in args.rewards:
        label, path = item.split("=", 1)
        cells = by_goal(cairl_jax.load_reward(path), demos, jax.random.PRNGKey(1))
        lines.append(f"| {label} | " + " | ".join(f"{e:.2f}, {r:.2f}, {w:.2f}" for e, r, w in cells) + " |")
        print(lines[-1], flush=True)
    head = [f"`python -m docs.probes.ant_reward_by_goal {' '.join(sys.argv[1:])}` "
            f"({jax.devices()[0].device_kind}, jax {jax.__version__}, {datetime.date.today().isoformat()}); "
            f"{args.episodes} held-out turned demo episodes, {len(demos.episode_id)} steps.", ""]
    open(args.out, "w").write("\n".join(head + lines) + "\n")


if __name__ == "__main__":
    main()
