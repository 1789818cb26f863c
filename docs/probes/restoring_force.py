"""multigoal: does a run's learned reward pay more for the goals its policy visits less?

    python -m experiments.run --env multigoal --algo cairl --seeds 4 --bc-warm-start 200 --iterations 60 \
        --out /tmp/runs --name rf_cairl          # likewise --algo airl --name rf_airl
    python docs/probes/restoring_force.py /tmp/runs/rf_cairl /tmp/runs/rf_airl

For each seed of each run it takes the policy's goal shares (the run's eval.json) and scores the expert's own
episodes of each goal g (500 fresh scripted demos) under that seed's learned reward: the discounted sum from
the start state of the per-step PPO reward, split into
    reward part  J_g = E[sum_t gamma^t alpha q_t],  q = r_theta(s, a) + log u   (CAIRL: Eq. 16's alpha (r - log pi/u))
                                                   q = g(s, a) + gamma (1 - term) h(s') - h(s)  (AIRL's f)
    policy part  L_g = E[sum_t gamma^t alpha (-log pi(a_t | s_t))]   (the same for both methods)
with gamma and alpha the run's own (its reward file's metadata; alpha = 1 on multigoal).
PPO's value of heading for g, were the policy to follow the expert there, is J_g + L_g. A restoring force is a
J_g that falls as the policy's share of g rises; the slope printed is d J_g / d share_g, fitted over every
(seed, goal) pair after each seed's mean over its four goals is taken out. AIRL's logit estimates
log rho_E(s, a)/rho_pi(s, a), which holds the state occupancy ratio log rho_E(s)/rho_pi(s); CAIRL's r_theta
is trained to leave it to d_phi (Eq. 5-7), so only AIRL's reward should carry a state-level pull.
Used for docs/method_notes.md ("Open problem: multi-modality"); not part of the library.
"""
from __future__ import annotations

import glob
import json
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

from cairl_jax import distributions as dist
from cairl_jax.demos import collect_multigoal_demos
from cairl_jax.policy_io import load_policy
from cairl_jax.reward_io import load_reward

NAMES = "EWNS"


def discounted_by_goal(per_step, demos, gamma):
    """per_step [N] over the demo transitions -> [G]: mean over each goal's episodes of sum_t gamma^t x_t."""
    episode = np.asarray(demos.episode_id)
    starts = np.concatenate([[0], np.cumsum(demos.episode_length)[:-1]])
    t = np.arange(len(episode)) - starts[episode]
    returns = np.bincount(episode, weights=gamma**t * per_step, minlength=len(demos.episode_length))
    goal = np.asarray(demos.episode_goal)
    return np.array([returns[goal == g].mean() for g in range(4)])


def score_run(run_dir, demos):
    """[(share [G], J [G], L [G])] by seed for one experiments.run directory."""
    with open(os.path.join(run_dir, "eval.json")) as f:
        shares = np.asarray(json.load(f)["summary"]["seed_goal_shares"])
    tr = demos.transitions
    obs, action, next_obs = jnp.asarray(tr.obs), jnp.asarray(tr.action), jnp.asarray(tr.next_obs)
    term = jnp.asarray(tr.terminated)
    rows = []
    for seed in range(len(shares)):
        pol = load_policy(os.path.join(run_dir, f"policy_seed{seed}.npz"))
        rew = load_reward(os.path.join(run_dir, f"reward_seed{seed}.npz"))
        meta = rew.metadata
        gamma, alpha = float(meta["gamma"]), float(meta["alpha"])
        if meta["kind"] == "cairl":
            q = rew.reward(obs, action) + dist.log_uniform_density(action.shape[-1])
        elif meta["kind"] == "airl":
            q = rew.reward(obs, action) + gamma * (1.0 - term) * rew.potential(next_obs) - rew.potential(obs)
        else:
            sys.exit(f"{run_dir}: reward kind {meta['kind']!r}; this probe reads cairl and airl runs")
        neg_log_pi = -pol.log_prob(obs, action)
        rows.append((shares[seed], discounted_by_goal(alpha * np.asarray(q, np.float64), demos, gamma),
                     discounted_by_goal(alpha * np.asarray(neg_log_pi, np.float64), demos, gamma)))
    return rows


def centred_slope(xs, ys):
    """Least-squares slope of y on x over every (seed, goal), each seed's means removed."""
    x = np.concatenate([a - a.mean() for a in xs])
    y = np.concatenate([b - b.mean() for b in ys])
    return float(x @ y / (x @ x))


def main():
    if len(sys.argv) < 2:
        sys.exit("usage: python docs/probes/restoring_force.py RUN_DIR [RUN_DIR ...] (experiments.run dirs on multigoal)")
    demos = collect_multigoal_demos("multigoal", jax.random.PRNGKey(1), 500)
    for run_dir in sys.argv[1:]:
        if not glob.glob(os.path.join(run_dir, "reward_seed*.npz")) or not os.path.isfile(os.path.join(run_dir, "eval.json")):
            sys.exit(f"{run_dir}: needs eval.json and reward_seed<N>.npz / policy_seed<N>.npz (a finished experiments.run directory)")
        rows = score_run(run_dir, demos)
        print(f"{run_dir}: per seed, by goal {'/'.join(NAMES)}: share | J (reward part) | L (policy part)")
        for seed, (share, j, l) in enumerate(rows):
            print(f"  seed {seed}: " + "/".join(f"{v:.2f}" for v in share) + " | "
                  + "/".join(f"{v:+.2f}" for v in j) + " | " + "/".join(f"{v:+.2f}" for v in l))
        shares = [r[0] for r in rows]
        print(f"  dJ/dshare {centred_slope(shares, [r[1] for r in rows]):+.2f}, "
              f"dL/dshare {centred_slope(shares, [r[2] for r in rows]):+.2f}, "
              f"d(J+L)/dshare {centred_slope(shares, [r[1] + r[2] for r in rows]):+.2f} "
              f"(nats per unit share, {len(rows)} seeds x 4 goals)")


if __name__ == "__main__":
    main()
