"""Fixed inputs for every shipped method's estimator, and what it gives on them: the regression
guard of refactors of the estimator package (tests/test_estimator_regression.py).

    python -m tests.estimator_regression     # rewrites tests/data/estimator_regression.json

Run it only to record a deliberate change of a method's numbers, and say why in the commit.
"""
import json
import os

import jax
import jax.numpy as jnp
import numpy as np

from cairl_jax.config import Config, HParams
from cairl_jax import methods
from cairl_jax.types import Transition

PATH = os.path.join(os.path.dirname(__file__), "data", "estimator_regression.json")
CONFIG = Config(env="multigoal", disc_steps=3, disc_minibatch=16, hidden=(16, 16))
HP = HParams(gp_coef=0.1, shaping_coef=0.1, activation_coef=0.01)


def batch(key, n=48, obs_size=3, action_size=2) -> Transition:
    k = jax.random.split(key, 6)
    obs = jax.random.normal(k[0], (n, obs_size))
    return Transition(obs, jnp.tanh(jax.random.normal(k[1], (n, action_size))), jax.random.normal(k[2], (n,)),
                      obs + 0.1 * jax.random.normal(k[3], (n, obs_size)),
                      (jax.random.uniform(k[4], (n,)) < 0.2).astype(jnp.float32), jnp.zeros((n,)),
                      -1.0 + 0.5 * jax.random.normal(k[5], (n,)), {})


def outputs(algo: str) -> dict:
    """Metrics of one update and the rewards before and after it, for `algo` on the fixed batches."""
    est = methods.METHODS[algo].estimator(CONFIG, HP.as_arrays())
    expert, policy = batch(jax.random.PRNGKey(1)), batch(jax.random.PRNGKey(2))
    state = est.init(jax.random.PRNGKey(3), expert)
    before = est.reward(state, policy)
    state, metrics = est.update(state, expert, policy, jax.random.PRNGKey(4))
    after = est.reward(state, policy)
    return {"metrics": {k: float(v) for k, v in sorted(metrics.items())},
            "reward_before": np.asarray(before[:12], np.float64).tolist(),
            "reward_after": np.asarray(after[:12], np.float64).tolist()}


METHODS = tuple(a for a in methods.METHODS if a != "bc")

if __name__ == "__main__":
    with open(PATH, "w") as f:
        json.dump({a: outputs(a) for a in METHODS}, f, indent=1)
    print(f"wrote {PATH}")
