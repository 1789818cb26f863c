"""CAIRL whose PPO reward also holds the state discriminator's logit: r_theta(s, a) + d_phi(s).

A probe of why AIRL keeps multigoal's four goals from the BC start and CAIRL does not
(docs/method_notes.md, "Why does AIRL stay more even than CAIRL from the BC start?"). At the
discriminators' optima AIRL's f = log pi_E(a|s) + log rho_E(s)/rho_pi(s), so its reward pays more on
the states of a goal the policy under-visits; CAIRL's r_theta = log pi_E(a|s)/u leaves that state ratio
to d_phi(s) ~ log rho_E(s)/rho_pi(s), which Eq. 16 does not give PPO. This method adds it back (weight 1),
everything else CAIRL's (linear r_theta, KL to uniform):

    python -m experiments.run --env multigoal --algo docs.probes.cairl_state_bonus:CAIRL_STATE_BONUS \
        --seeds 4 --bc-warm-start 200 --iterations 300 --out /tmp/runs --name csb_bc200

If the state ratio is what keeps AIRL's goals, these seeds keep all four as AIRL's do.
Not part of the library: r + d_phi is no longer CAIRL's reward (it is not free of survival bias).
"""
from __future__ import annotations

from cairl_jax.estimators import RewardEstimator
from cairl_jax.estimators.cairl import STATE_LOGIT
from cairl_jax.methods import METHODS, Method, kl_to_uniform


def with_state_logit_bonus(inner: RewardEstimator, coef: float = 1.0) -> RewardEstimator:
    """inner's reward + coef * d_phi(s), read from the state discriminator's annotation of the batch."""
    def reward(state, batch):
        return inner.reward(state, batch) + coef * inner.annotate(state, batch).extras[STATE_LOGIT]
    return inner._replace(reward=reward)


CAIRL_STATE_BONUS = Method(lambda c, hp: with_state_logit_bonus(METHODS["cairl"].estimator(c, hp)), kl_to_uniform,
                           "CAIRL (linear) with d_phi(s) added to the PPO reward (a probe)")
