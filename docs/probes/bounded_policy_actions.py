"""The policy's actions clipped to the demos' bound before a state-action discriminator sees them.

The demos' actions are clipped to +-0.97 (`demos.bound_actions`): the shipped hopper expert acts at the
tanh bounds, so 78% of its mean-action components sit at exactly +-0.97 after the clip, and 8% of
halfcheetah's. The policy's sampled actions are tanh(u) in (-1, 1), so a discriminator of (s, a) can tell
the two apart by |a| > 0.97 alone, a feature the policy cannot remove by imitating (an expert-like
policy acts beyond 0.97 too). Here both sides reach GAIL's discriminator through the same clip; GAIL's
does not read log pi, so nothing else changes. GAIL as it was probed: paid with the entropy bonus, at Table 3's
gradient penalty (give --gp-coef 1e-4: `gail` now defaults to 1). The bound is $PROBE_ACTION_BOUND (default 0.97).

    python -m experiments.run --env hopper --demos 4 --gp-coef 1e-4 --algo docs.probes.bounded_policy_actions:GAIL_BOUNDED
"""
import os

import jax.numpy as jnp

from cairl_jax.estimators import RewardEstimator
from cairl_jax.methods import METHODS, Method, entropy_bonus

BOUND = float(os.environ.get("PROBE_ACTION_BOUND", "0.97"))


def bounded_policy_actions(est: RewardEstimator, bound: float) -> RewardEstimator:
    """`est` with the policy batch's actions clipped to [-bound, bound] in update and reward."""
    def clip(batch):
        return batch._replace(action=jnp.clip(batch.action, -bound, bound))

    return est._replace(update=lambda state, expert, policy, key: est.update(state, expert, clip(policy), key),
                        reward=lambda state, batch: est.reward(state, clip(batch)))


_GAIL = METHODS["gail"]
GAIL_BOUNDED = Method(lambda c, hp: bounded_policy_actions(_GAIL.estimator(c, hp), BOUND), entropy_bonus,
                      f"GAIL with the entropy bonus, the policy's actions clipped to +-{BOUND:g} for the discriminator",
                      _GAIL.reward_file)
