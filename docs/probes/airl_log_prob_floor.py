"""AIRL with the demos' log pi(a_E|s) floored: is the expert side's certainty what makes AIRL end its episodes?

AIRL's logit is f(s, a, s') - log pi(a|s). On hopper the policy's log-density of the demos' actions falls to
-1e4 ... -1e5 within 25 iterations (a log-std at its floor of -5 in some action dimension, the demo's action 2
pre-tanh units from the mean), so the discriminator is certain on every expert row whatever f is, f is trained by
the policy rows alone, and its level sinks: the policy's reward (the logit) reaches -6.8 a step and the policy
learns to fall within 7 steps (docs/results/learner.md, "AIRL at a penalty of 1"). Here the expert rows' log pi is
floored at $PROBE_LOG_PROB_FLOOR (default -20) in the discriminator's update (the policy rows are as they are).

    python -m experiments.run --env hopper --demos 4 --algo docs.probes.airl_log_prob_floor:AIRL_LOG_PROB_FLOOR
"""
import os

import jax.numpy as jnp

from cairl_jax.estimators import RewardEstimator
from cairl_jax.methods import METHODS

FLOOR = float(os.environ.get("PROBE_LOG_PROB_FLOOR", "-20"))


def floored_expert_log_prob(est: RewardEstimator, floor: float) -> RewardEstimator:
    """`est` whose update sees the expert batch's log_prob as max(log_prob, floor)."""
    def update(state, expert, policy, key):
        return est.update(state, expert._replace(log_prob=jnp.maximum(expert.log_prob, floor)), policy, key)

    return est._replace(update=update)


_AIRL = METHODS["airl"]
AIRL_LOG_PROB_FLOOR = _AIRL._replace(
    estimator=lambda c, hp: floored_expert_log_prob(_AIRL.estimator(c, hp), FLOOR),
    description=_AIRL.description + f", the demos' log pi floored at {FLOOR:g} in its update")
