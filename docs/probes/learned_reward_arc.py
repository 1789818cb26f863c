"""multigoal, CAIRL: what a trained run's own reward pays at the origin, beside the reward's optimum.

    python -m experiments.run --env multigoal --algo cairl --seeds 2 --iterations 60 --out /tmp/runs --name arc
    python docs/probes/learned_reward_arc.py /tmp/runs/arc

For each seed's policy and reward files (policy_seedN.npz, reward_seedN.npz) it prints, at the origin (where every episode starts):
- the policy's share of actions by nearest cardinal direction (E W N S; 20000 samples);
- along the arc of pre-tanh means mu = 1.5 (cos t, sin t) from the policy's main direction to each other
  direction (the shorter way round; to the opposite goal counter-clockwise, so S -> N passes E), the
  expected per-step PPO reward of a component N(mu, 0.5^2 I) (the expert's width),
  E[alpha (r_theta(0, a) - log pi(a|0) + log u)] with a = tanh z, under the learned r_theta, and under
  the optimum r = log pi_E(a|s) - log u (Eq. 5), where it is log pi_E - log pi. alpha = 1 (the task's).
A learned row that falls between the modes while the optimum's rises is the learned reward, not the
objective, closing the way to an abandoned goal (docs/probes/reverse_kl_barrier.py: the optimum's rise).
"""
from __future__ import annotations

import glob
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

from cairl_jax import distributions as dist
from cairl_jax.policy_io import load_policy
from cairl_jax.reward_io import load_reward
from reverse_kl_barrier import DIRS, EXPERT_MEANS, EXPERT_STD, log_gmm  # this folder's probe (on sys.path as a script's)

NAMES = "EWNS"
ANGLES = np.arctan2(DIRS[:, 1], DIRS[:, 0])


def log_expert_z(z):
    """log pi_E(z | origin) in pre-tanh space: 1/4 sum_g N(z; 1.5 u_g, 0.25 I); z [N, 2] -> [N]."""
    return log_gmm(np.asarray(z, np.float64), EXPERT_MEANS, EXPERT_STD, np.full(4, 0.25))


def probe(run_dir, seed, eps):
    pol = load_policy(os.path.join(run_dir, f"policy_seed{seed}.npz"))
    rew = load_reward(os.path.join(run_dir, f"reward_seed{seed}.npz"))
    log_u = dist.log_uniform_density(2)
    origin = jnp.zeros((eps.shape[0], 2))
    actions = pol.act(origin, jax.random.PRNGKey(0))
    nearest = np.argmax(np.asarray(actions) @ DIRS.T, axis=1)
    shares = np.bincount(nearest, minlength=4) / len(nearest)
    main = int(np.argmax(shares))
    print(f"seed {seed}: policy at the origin by direction " + " ".join(f"{n} {s:.2f}" for n, s in zip(NAMES, shares)))

    def per_step(mu):
        z = jnp.asarray(mu) + 0.5 * eps
        a = jnp.tanh(z)
        log_pi_a = pol.log_prob(origin, a)
        log_jac = jnp.sum(jnp.log1p(-a**2 + 1e-12), axis=-1)  # log |da/dz|
        learned = rew.reward(origin, a) - log_pi_a + log_u
        optimum = log_expert_z(z) - np.asarray(log_pi_a + log_jac, np.float64)
        return float(jnp.mean(learned)), float(np.mean(optimum))

    steps = np.linspace(0.0, 1.0, 5)
    for g in range(4):
        if g == main:
            continue
        sweep = (ANGLES[g] - ANGLES[main] + np.pi) % (2 * np.pi) - np.pi  # the shorter way round
        if abs(abs(sweep) - np.pi) < 1e-6:
            sweep = np.pi
        rows = [per_step(1.5 * np.array([np.cos(ANGLES[main] + f * sweep), np.sin(ANGLES[main] + f * sweep)]))
                for f in steps]
        print(f"  {NAMES[main]} -> {NAMES[g]} learned " + " ".join(f"{r[0]:+7.2f}" for r in rows)
              + "   optimum " + " ".join(f"{r[1]:+7.2f}" for r in rows))


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: python docs/probes/learned_reward_arc.py RUN_DIR (an experiments.run directory on multigoal)")
    seeds = sorted(int(os.path.basename(f)[len("policy_seed"):-len(".npz")])
                   for f in glob.glob(os.path.join(sys.argv[1], "policy_seed*.npz")))
    if not seeds:
        sys.exit(f"{sys.argv[1]}: no policy_seed<N>.npz (with reward_seed<N>.npz) in it")
    eps = jax.random.normal(jax.random.PRNGKey(1), (20_000, 2))
    print("arc points: 0, 1/4, 1/2, 3/4, 1 of the way from the main direction's expert mean to the other's")
    for seed in seeds:
        probe(sys.argv[1], seed, eps)


if __name__ == "__main__":
    main()
