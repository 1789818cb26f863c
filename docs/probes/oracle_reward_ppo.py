"""multigoal: does PPO keep the four modes when CAIRL's reward is exactly at its optimum?

Eq. 5's optimum is r*(s, a) = log pi_E(a|s) - log u. For the scripted expert (envs_mjx.multigoal:
a = tanh(1.5 u_g(s) + 0.5 eps) towards the episode's goal g) the action density at a state is
    pi_E(a|s) = sum_g p(g|s) N(atanh a; 1.5 u_g(s), 0.25 I) / prod(1 - a^2),
with the goal posterior p(g|s) proportional to sum_{i in g} K(s - s_i), a Gaussian kernel (bandwidth BW)
over the demo states of episodes that went to g (at most MAX_STATES of them, drawn evenly; the
occupancy per goal). At the origin p(g|s) is uniform; one step out it is near 1 for the goal ahead. PPO then trains exactly as in
CAIRL (KL to uniform, the task's Table 3 settings), only with r* in place of the learned r_theta.
If the seeds still commit to one goal, the collapse is PPO's on this objective; if they keep the
modes, it comes from the learned reward.
    python docs/probes/oracle_reward_ppo.py [SEEDS] [ITERATIONS] [TASK]   (defaults 4, 150, multigoal; CPU)
TASK multigoal_asym: Table 2's task (its own alpha and time limit; ITERATIONS still defaults to 150, the
method notes ran 300).
INIT_STD=S (environment): every mixture component starts at std S instead of 1 (the std network's last
bias set so; the expert's pre-tanh width is 0.5), to see whether a policy that starts as narrow as the
expert, and so pays less KL per step, commits less.
INIT=bc (environment): PPO starts from the expert itself, a mixture policy fitted by behavioural cloning
to all the demos (BC_ITERATIONS of `--algo bc`, default 200; its observation normaliser comes with it, the
value network and the optimiser start fresh). Is pi_E, the optimum, a point PPO stays at, or does it
collapse from there too?
NUM_ENVS=N (environment): N envs per rollout instead of 64 (the batch N x 32 steps, the number of updates
unchanged), to see whether a drift away from a multi-modal start follows the gradient's sampling noise.
REWARD=cairl (environment): the same run with CAIRL's learned reward (`METHODS["cairl"]`, linear r_theta)
in place of r*, to try a start that keeps the modes under r* with the reward CAIRL learns.
Used for docs/method_notes.md ("Open problem: multi-modality"); not part of the library.
"""
from __future__ import annotations

import dataclasses
import math
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import envs_mjx
from cairl_jax import distributions as dist, evaluation, multiseed, networks, tasks
from cairl_jax.config import Config
from cairl_jax.demos import collect_multigoal_demos, multigoal_optimal_reward
from cairl_jax.estimators.env_reward import env_reward
from cairl_jax.methods import METHODS, Method, kl_to_uniform
from cairl_jax.networks import MLP
from cairl_jax.reward_io import with_learned_reward
from cairl_jax.train import make_trainer

SEEDS = int(sys.argv[1]) if len(sys.argv) > 1 else 4
ITERATIONS = int(sys.argv[2]) if len(sys.argv) > 2 else 150
TASK = sys.argv[3] if len(sys.argv) > 3 else "multigoal"
BW = 0.5  # kernel bandwidth of the goal posterior (the expert's step noise is ~0.5 per coordinate)
INIT_STD = float(os.environ.get("INIT_STD", "1"))
INIT = os.environ.get("INIT", "")
BC_ITERATIONS = int(os.environ.get("BC_ITERATIONS", "200"))
REWARD = os.environ.get("REWARD", "oracle")
NUM_ENVS = int(os.environ.get("NUM_ENVS", "64"))
MAX_STATES = 4000  # demo states the posterior sums over, drawn evenly (multigoal_asym's 500 demos hold ~22k)


def main():
    start = time.time()
    env = envs_mjx.make(TASK)
    demos = collect_multigoal_demos(TASK, jax.random.PRNGKey(1), 500)
    reward = multigoal_optimal_reward(demos, env, BW, MAX_STATES)
    origin = jnp.zeros((5, 2))
    probes = jnp.tanh(1.5 * jnp.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [0.7071, -0.7071]]))
    print("r* at the origin for the expert's mean actions E W N S and for SE:",
          " ".join(f"{v:+.2f}" for v in np.asarray(reward(origin, probes))))
    config = Config(env=TASK, algo="oracle", num_envs=NUM_ENVS, unroll_length=32, num_iterations=ITERATIONS,
                    policy="gmm")
    oracle = Method(lambda c, hp: env_reward(), kl_to_uniform, "PPO on r* = log pi_E/u with the KL to uniform")
    if REWARD == "cairl":
        trainer = make_trainer(dataclasses.replace(config, algo="cairl"), env, METHODS["cairl"])
    elif REWARD == "oracle":
        trainer = make_trainer(config, with_learned_reward(env, reward), oracle)
    else:
        sys.exit(f"REWARD must be 'oracle' or 'cairl', got {REWARD!r}")
    hp = tasks.default_hparams(TASK).as_arrays()
    expert = jax.tree_util.tree_map(jnp.asarray, demos.transitions)
    states = jax.jit(jax.vmap(trainer.init, in_axes=(0, None, None)))(jax.random.split(jax.random.PRNGKey(0), SEEDS),
                                                                       hp, expert)
    if INIT_STD != 1.0:  # raw output r <=> log std = MIN + span * sigmoid(r + log(-MIN / MAX)); solve for r
        frac = (math.log(INIT_STD) - dist.LOG_STD_MIN) / (dist.LOG_STD_MAX - dist.LOG_STD_MIN)
        raw = math.log(frac / (1 - frac)) - math.log(-dist.LOG_STD_MIN / dist.LOG_STD_MAX)
        policy = dict(states.params["policy"])
        std = jax.tree_util.tree_map(lambda x: x, policy["std"])
        last = sorted(std["params"])[-1]
        std["params"][last]["bias"] = jnp.full_like(std["params"][last]["bias"], raw)
        states = states._replace(params={**states.params, "policy": {**policy, "std": std}})
        std_net = MLP(tuple(config.hidden), config.num_modes * 2, out_scale=0.01)  # as tanh_gmm_policy builds it
        lane0 = jax.tree_util.tree_map(lambda a: a[0], states.params["policy"]["std"])
        stds = jnp.exp(networks._log_std(std_net.apply(lane0, jnp.zeros((1, 2)))))
        print(f"initial component stds at the origin, seed 0: {float(jnp.min(stds)):.3f} to {float(jnp.max(stds)):.3f}")
    if INIT == "bc":
        bc = make_trainer(dataclasses.replace(config, algo="bc"), env, METHODS["bc"])
        bc_states = jax.jit(jax.vmap(bc.init, in_axes=(0, None, None)))(jax.random.split(jax.random.PRNGKey(7), SEEDS),
                                                                         hp, expert)
        bc_states = jax.jit(jax.vmap(bc.run, in_axes=(0, None, None, None)), static_argnums=3)(
            bc_states, hp, expert, BC_ITERATIONS)[0]
        states = states._replace(params={**states.params, "policy": bc_states.params["policy"]},
                                 obs_stats=bc_states.obs_stats)
    elif INIT:
        sys.exit(f"INIT must be 'bc' or unset, got {INIT!r}")
    run = jax.jit(jax.vmap(trainer.run, in_axes=(0, None, None, None)), static_argnums=3)
    done = 0
    # evaluated after each chunk; a BC start also before PPO's first iteration
    for chunk in ([0] if INIT else []) + [c for c in (15, 45, ITERATIONS - 60) if c > 0]:
        if chunk:
            states = run(states, hp, expert, chunk)[0]
        done += chunk
        ev = multiseed.evaluate_seeds(trainer, states, jax.random.PRNGKey(20_000), 200)
        s = evaluation.multigoal_summary(np.asarray(ev["length"]), np.asarray(ev["goal_index"]))
        print(f"after {done} iterations: length {s['episode_length_mean']:.2f}, success {s['success']:.3f}, "
              f"right-side {s['right_ratio']:.3f}, "
              "goal shares E/W/N/S by seed", " ".join("/".join(f"{g:.2f}" for g in seed) for seed in s["seed_goal_shares"]),
              f"({time.time() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
