"""CAIRL with its potential's level anchored: coef * (mean h_psi(s))^2 over both minibatches.

f = r + gamma h(s') - h(s) is unchanged by h -> h + c, r -> r + (1 - gamma) c, so the potential's level is
free; on hopper it drifts to 1e3-3e4 and the learned reward follows it (r ~ (1 - gamma) h per step),
leaving the action-dependent part a small share of the policy's reward (docs/results/learner.md). The
squared batch mean fixes that level only, not the shape of h. Everything else is CAIRL+softplus's:

    python -m experiments.run --env hopper --demos 4 --seeds 3 --algo docs.probes.cairl_h_anchor:CAIRL_H_ANCHOR
"""
import jax.numpy as jnp

from cairl_jax.estimators import POTENTIAL, add_regularisers
from cairl_jax.methods import Method, cairl_from_parts, cairl_parts, kl_to_uniform

ANCHOR_COEF = 1e-5


def cairl_h_anchor(config, hp, coef=ANCHOR_COEF):
    state, reward = cairl_parts(config, hp, softplus=True)

    def anchor(params, expert, policy, key):
        return coef * jnp.mean(jnp.concatenate([expert.extras[POTENTIAL], policy.extras[POTENTIAL]])) ** 2

    return cairl_from_parts(config, hp, state, add_regularisers(reward, anchor))


CAIRL_H_ANCHOR = Method(cairl_h_anchor, kl_to_uniform, "CAIRL+softplus with the potential's level anchored")
