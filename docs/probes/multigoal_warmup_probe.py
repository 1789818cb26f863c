"""multigoal, CAIRL: the reward discriminators train for W iterations against the untrained policy first.

Usage (repo root, venv active, JAX_PLATFORMS=cpu):
    python docs/probes/multigoal_warmup_probe.py W [SEEDS]
The warm-up runs the ordinary train step with policy_lr = 0 (a traced hyperparameter, so the same program):
the policy and value networks stay put and only the observation normaliser moves, while D_phi and
D_theta,psi learn against the broad, untrained policy. Then 150 iterations at the task's defaults. Prints each
seed's goal shares (E/W/N/S, 200 evaluation episodes) after the warm-up, 15 and 150 iterations.
Used for docs/method_notes.md ("Open problem: multi-modality", twelfth session); not part of the library.
"""
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import envs_mjx
from cairl_jax.config import Config
from cairl_jax.train import make_trainer
from experiments import common

W, TOTAL = int(sys.argv[1]), 150
SEEDS = int(sys.argv[2]) if len(sys.argv) > 2 else 4
config = Config(env="multigoal", algo="cairl", num_envs=64, unroll_length=32, num_iterations=TOTAL, policy="gmm")
env = envs_mjx.make("multigoal")
expert, _ = common.make_expert("multigoal", jax.random.PRNGKey(1), 500)
hp = common.default_hparams("multigoal").as_arrays()
trainer = make_trainer(config, env)
run = jax.jit(jax.vmap(trainer.run, in_axes=(0, None, None, None)), static_argnums=3)


def report(states, label):
    ev = common.evaluate_seeds(trainer, states, jax.random.PRNGKey(20_000), 200)
    s = common.multigoal_summary(np.asarray(ev["length"]), np.asarray(ev["goal_index"]))
    print(f"{label}: length {s['episode_length_mean']:.2f}, success {s['success']:.3f}, goal shares by seed",
          " ".join("/".join(f"{g:.2f}" for g in seed) for seed in s["seed_goal_shares"]), flush=True)


start = time.time()
states = jax.jit(jax.vmap(trainer.init, in_axes=(0, None, None)))(jax.random.split(jax.random.PRNGKey(0), SEEDS), hp,
                                                                   expert)
states = run(states, hp._replace(policy_lr=jnp.float32(0.0)), expert, W)[0]
report(states, f"after {W} warm-up iterations")
for n in (15, TOTAL - 15):
    states = run(states, hp, expert, n)[0]
    report(states, f"then {n} more")
print(f"{time.time() - start:.1f} s")
