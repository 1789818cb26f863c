"""multigoal, CAIRL, 4 seeds: does a reward frozen after K iterations keep the policy's goals?

Usage (repo root, venv active, JAX_PLATFORMS=cpu):
    python docs/probes/multigoal_freeze_probe.py K [nocontrol]
Trains K iterations as experiments.run does (150 in all, the task's defaults), prints each seed's goal
shares (E/W/N/S, 200 evaluation episodes), then continues for 150 - K iterations twice from that state:
with the reward discriminators frozen (PPO only, through a RewardEstimator whose update is the
identity) and, unless `nocontrol`, with them learning. K = 0 shows the untrained policy.
Used for docs/method_notes.md ("Open problem: multi-modality", twelfth session); not part of the library.
"""
import sys
import time

import jax
import numpy as np

import envs_mjx
from cairl_jax.config import Config
from cairl_jax.estimators import ALGOS, RewardEstimator
from cairl_jax.train import make_trainer
from experiments import common

K, TOTAL, SEEDS = int(sys.argv[1]), 150, 4
config = Config(env="multigoal", algo="cairl", num_envs=64, unroll_length=32, num_iterations=TOTAL, policy="gmm")
env = envs_mjx.make("multigoal")
expert, _ = common.make_expert("multigoal", jax.random.PRNGKey(1), 500)
hp = common.default_hparams("multigoal").as_arrays()
algo = ALGOS["cairl"]


def frozen_estimator(h):
    learning = algo.build(config, h)
    return RewardEstimator(learning.init, lambda state, policy, expert, key: (state, {}), learning.reward)


trainer = make_trainer(config, env)
frozen = make_trainer(config, env, frozen_estimator, algo.regulariser)


def run(tr, states, n):
    return jax.jit(jax.vmap(tr.run, in_axes=(0, None, None, None)), static_argnums=3)(states, hp, expert, n)[0]


def report(tr, states, label):
    ev = common.evaluate_seeds(tr, states, jax.random.PRNGKey(20_000), 200)
    s = common.multigoal_summary(np.asarray(ev["length"]), np.asarray(ev["goal_index"]))
    print(f"{label}: length {s['episode_length_mean']:.2f}, success {s['success']:.3f}, goal shares by seed",
          " ".join("/".join(f"{g:.2f}" for g in seed) for seed in s["seed_goal_shares"]), flush=True)


start = time.time()
states = jax.jit(jax.vmap(trainer.init, in_axes=(0, None, None)))(jax.random.split(jax.random.PRNGKey(0), SEEDS), hp,
                                                                   expert)
states = run(trainer, states, K)
report(trainer, states, f"after {K} iterations")
report(frozen, run(frozen, states, TOTAL - K), f"reward frozen at {K}, {TOTAL - K} more PPO iterations")
if "nocontrol" not in sys.argv[2:]:
    report(trainer, run(trainer, states, TOTAL - K), f"reward learning on, {TOTAL - K} more iterations")
print(f"{time.time() - start:.1f} s")
