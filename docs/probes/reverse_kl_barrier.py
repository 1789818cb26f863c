"""Why a committed CAIRL policy stays committed: the per-state objective at the multigoal origin.

With the reward at its optimum, r(s, a) = log pi_E(a|s) - log u (Eq. 5), PPO's per-step reward
r - log(pi/u) = log pi_E - log pi, so at each state the policy maximises -KL(pi || pi_E): a reverse
KL, which is mode-seeking. At the origin of `multigoal` the scripted expert's pre-tanh action is
z = 1.5 u_g + 0.5 eps for one of four unit directions u_g (envs_mjx.multigoal.expert_action), so
pi_E(z) = 1/4 sum_g N(z; 1.5 u_g, 0.25 I). Both densities are compared in pre-tanh space, where the
tanh Jacobians cancel.

This prints, in nats, (1) -KL(pi || pi_E) for a policy on one mode and for one on all four, and
(2) for a collapsed policy (every component on the south mode), the expected per-step reward
E_{z ~ N(mu, s^2 I)}[log pi_E(z) - log pi(z)] that a component at mean mu would earn, with mu moved
along the arc from the south mode to the east one, for component widths s = 0.5 (the expert's) and
wider. A dip between the modes is a barrier that PPO's local steps on a component's mean do not cross.
    python docs/probes/reverse_kl_barrier.py   (NumPy only, about a second)
"""
from __future__ import annotations

import numpy as np

DIRS = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])  # E W N S, as the task's goals
EXPERT_MEANS, EXPERT_STD = 1.5 * DIRS, 0.5


def log_gmm(z, means, std, weights):
    """log sum_k w_k N(z; m_k, std^2 I) for z [N, 2] -> [N]."""
    d2 = np.sum((z[:, None, :] - means[None]) ** 2, axis=-1)
    log_n = -d2 / (2 * std**2) - np.log(2 * np.pi * std**2)
    top = np.max(log_n, axis=1, keepdims=True)
    return top[:, 0] + np.log(np.sum(weights * np.exp(log_n - top), axis=1))


def expected_reward(mu, std, policy_means, policy_std, policy_weights, eps):
    """E_{z ~ N(mu, std^2 I)}[log pi_E(z) - log pi(z)] by Monte Carlo (common noise eps [N, 2])."""
    z = mu + std * eps
    return float(np.mean(log_gmm(z, EXPERT_MEANS, EXPERT_STD, np.full(4, 0.25))
                         - log_gmm(z, policy_means, policy_std, policy_weights)))


def main():
    eps = np.random.default_rng(0).normal(size=(200_000, 2))
    south = EXPERT_MEANS[3]
    one = expected_reward(south, EXPERT_STD, south[None], EXPERT_STD, np.ones(1), eps)
    four = expected_reward(EXPERT_MEANS[0], EXPERT_STD, EXPERT_MEANS, EXPERT_STD, np.full(4, 0.25), eps)
    print(f"-KL(pi || pi_E) at the origin: policy on one mode {one:+.3f} nats (log 4 = {np.log(4):.3f}), "
          f"policy = pi_E {four:+.3f}")
    print("a component's expected per-step reward against a collapsed policy (all on S), mean moved S -> E")
    angles = np.linspace(0.0, 90.0, 7)
    print("component std | " + " | ".join(f"{a:.0f} deg" for a in angles))
    for std in (0.5, 1.0, 1.5):
        row = []
        for a in np.deg2rad(angles):
            mu = 1.5 * np.array([np.sin(a), -np.cos(a)])  # 0 deg: the south mode, 90 deg: the east one
            row.append(expected_reward(mu, std, south[None], EXPERT_STD, np.ones(1), eps))
        print(f"{std:>13} | " + " | ".join(f"{v:+.2f}" for v in row))


if __name__ == "__main__":
    main()
