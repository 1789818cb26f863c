"""The policy's actions clipped to the demos' bound before a state-action discriminator sees them.

The demos' actions are clipped to +-0.97 (`demos.bound_actions`): the shipped hopper expert acts at the
tanh bounds, so 78% of its mean-action components sit at exactly +-0.97 after the clip, and 8% of
halfcheetah's. The policy's sampled actions are tanh(u) in (-1, 1), so a discriminator of (s, a) can tell
the two apart by |a| > 0.97 alone, a feature the policy cannot remove by imitating (an expert-like
policy acts beyond 0.97 too). Here both sides reach the discriminator through the same clip: GAIL and
FAIRL, whose discriminators do not read log pi (AIRL's and CAIRL's do: clipping there would need
log pi at the clipped action). The bound is $PROBE_ACTION_BOUND (default 0.97).

    python -m experiments.run --env hopper --demos 4 --algo docs.probes.bounded_policy_actions:GAIL_BOUNDED
"""
import os

import jax.numpy as jnp

from cairl_jax.estimators import RewardEstimator
from cairl_jax.methods import METHODS, Method

BOUND = float(os.environ.get("PROBE_ACTION_BOUND", "0.97"))


def bounded_policy_actions(est: RewardEstimator, bound: float) -> RewardEstimator:
    """`est` with the policy batch's actions clipped to [-bound, bound] in update and reward."""
    def clip(batch):
        return batch._replace(action=jnp.clip(batch.action, -bound, bound))

    return est._replace(update=lambda state, expert, policy, key: est.update(state, expert, clip(policy), key),
                        reward=lambda state, batch: est.reward(state, clip(batch)))


def _bounded(name):
    m = METHODS[name]
    return Method(lambda c, hp: bounded_policy_actions(m.estimator(c, hp), BOUND), m.regulariser,
                  m.description + f", the policy's actions clipped to +-{BOUND:g} for the discriminator", m.reward_file)


GAIL_BOUNDED = _bounded("gail")
FAIRL_BOUNDED = _bounded("fairl")
