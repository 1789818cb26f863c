"""CAIRL whose potential is also fit as its reward's value, coef E[(h(s) - sg(r(s, a) + gamma h_bar(s')))^2].

    python -m experiments.run --env multigoal --algo examples.cairl_least_squares_potential:CAIRL_LS_POTENTIAL
"""
import jax
import jax.numpy as jnp

from cairl_jax.estimators import POTENTIAL, TARGET_POTENTIAL, add_regularisers
from cairl_jax.methods import Method, cairl_from_parts, cairl_parts, kl_to_uniform


def cairl_ls_potential(config, hp, coef=1e-2):
    state, reward = cairl_parts(config, hp, softplus=False)  # with every CAIRL setting of the run

    def potential_loss(params, expert, policy, key):
        def td(b):
            r = jax.lax.stop_gradient(reward.networks["reward"](params, b.obs, b.action))
            return jnp.mean((b.extras[POTENTIAL] - r - config.gamma * b.extras[TARGET_POTENTIAL]) ** 2)
        return coef * 0.5 * (td(expert) + td(policy))

    return cairl_from_parts(config, hp, state, add_regularisers(reward, potential_loss))


CAIRL_LS_POTENTIAL = Method(cairl_ls_potential, kl_to_uniform, "CAIRL + a least-squares value loss on h_psi")

if __name__ == "__main__":
    import train_on_multigoal  # beside this file

    train_on_multigoal.cli(CAIRL_LS_POTENTIAL, __doc__)
