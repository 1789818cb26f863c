"""multigoal, CAIRL: when do the seeds commit to one goal? Two probes on one setup.

Usage (repo root, venv active, JAX_PLATFORMS=cpu):
    python docs/probes/multigoal_commit_probe.py freeze K [nocontrol]
    python docs/probes/multigoal_commit_probe.py warmup W [SEEDS]
    ALGO=NAME PYTHONPATH=. python docs/probes/multigoal_commit_probe.py ...  (NAME: any `experiments.run --algo`
        name, default cairl; PYTHONPATH=. lets a package.module:name under the repo root import)
Both train as experiments.run does (150 iterations at the task's defaults, 4 seeds unless SEEDS) and
print each seed's goal shares (E/W/N/S, 200 evaluation episodes).
freeze: K iterations, then 150 - K more twice from that state: with the reward discriminators frozen
    (PPO only, through a RewardEstimator whose update is the identity) and, unless `nocontrol`, with
    them learning. K = 0 shows the untrained policy.
warmup: W iterations with policy_lr = 0 first (a traced hyperparameter, so the same program: the policy
    and value networks stay put, only the observation normaliser moves, while D_phi and D_theta,psi
    learn against the broad, untrained policy), then 15 and 135 iterations at the defaults.
Used for docs/method_notes.md ("Open problem: multi-modality", 2026-12-16); not part of the library.
"""
import functools
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import envs_mjx
from cairl_jax.config import Config
from cairl_jax.estimators import RewardEstimator
from cairl_jax.methods import Method, resolve
from cairl_jax.train import make_trainer
from cairl_jax import evaluation, experts, multiseed, tasks

MODE, N, TOTAL = sys.argv[1], int(sys.argv[2]), 150
SEEDS = int(sys.argv[3]) if MODE == "warmup" and len(sys.argv) > 3 else 4
config = Config(env="multigoal", algo="cairl", num_envs=64, unroll_length=32, num_iterations=TOTAL, policy="gmm")
env = envs_mjx.make("multigoal")
expert, _ = experts.task_demos("multigoal", jax.random.PRNGKey(1), 500)
hp = tasks.default_hparams("multigoal").as_arrays()
algo = resolve(os.environ.get("ALGO", "cairl"))
trainer = make_trainer(config, env, algo)


@functools.lru_cache(maxsize=None)  # one jitted program per trainer (and per n), not one per call
def lanes_run(tr):
    return jax.jit(jax.vmap(tr.run, in_axes=(0, None, None, None)), static_argnums=3)


def run(tr, states, n, h=hp):
    return lanes_run(tr)(states, h, expert, n)[0]


def report(tr, states, label):
    ev = multiseed.evaluate_seeds(tr, states, jax.random.PRNGKey(20_000), 200)
    s = evaluation.multigoal_summary(np.asarray(ev["length"]), np.asarray(ev["goal_index"]))
    print(f"{label}: length {s['episode_length_mean']:.2f}, success {s['success']:.3f}, goal shares by seed",
          " ".join("/".join(f"{g:.2f}" for g in seed) for seed in s["seed_goal_shares"]), flush=True)


def frozen_estimator(h):
    learning = algo.estimator(config, h)
    return RewardEstimator(learning.init, lambda state, policy, expert, key: (state, {}), learning.reward)


start = time.time()
states = jax.jit(jax.vmap(trainer.init, in_axes=(0, None, None)))(jax.random.split(jax.random.PRNGKey(0), SEEDS), hp,
                                                                   expert)
if MODE == "freeze":
    frozen = make_trainer(config, env, Method(lambda c, h: frozen_estimator(h), algo.regulariser))
    states = run(trainer, states, N)
    report(trainer, states, f"after {N} iterations")
    report(frozen, run(frozen, states, TOTAL - N), f"reward frozen at {N}, {TOTAL - N} more PPO iterations")
    if "nocontrol" not in sys.argv[3:]:
        report(trainer, run(trainer, states, TOTAL - N), f"reward learning on, {TOTAL - N} more iterations")
elif MODE == "warmup":
    states = run(trainer, states, N, hp._replace(policy_lr=jnp.float32(0.0)))
    report(trainer, states, f"after {N} warm-up iterations")
    for n in (15, TOTAL - 15):
        states = run(trainer, states, n)
        report(trainer, states, f"then {n} more")
else:
    sys.exit(f"mode must be freeze or warmup, got {MODE!r}")
print(f"{time.time() - start:.1f} s")
