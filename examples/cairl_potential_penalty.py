"""CAIRL with one more regulariser: a gradient penalty on its potential h_psi(s), keeping the
shaping term smooth. The rest of CAIRL is the library's, unchanged.

    python examples/cairl_potential_penalty.py --iterations 50
    python -m experiments.run --env multigoal --algo examples.cairl_potential_penalty:CAIRL_POTENTIAL_PENALTY
"""
from cairl_jax.estimators import (add_regularisers, chain, disc_optimizer, discriminator, gradient_penalty,
                                  reward_discriminator, state_discriminator)
from cairl_jax.methods import Method, kl_to_uniform


def cairl_potential_penalty(config, hp, coef=1e-2):
    reward = reward_discriminator(gamma=config.gamma, gp_coef=hp.gp_coef, shaping_coef=hp.shaping_coef,
                                  softplus=False, hidden=config.hidden)
    reward = add_regularisers(reward, gradient_penalty(lambda b: b.obs, reward.networks["potential"], coef))
    state = state_discriminator(gp_coef=hp.gp_coef, hidden=config.hidden)
    steps = dict(num_steps=config.disc_steps, minibatch_size=config.disc_minibatch)
    return chain(("state", discriminator(state, disc_optimizer(hp.disc_lr), **steps)),
                 ("reward", discriminator(reward, disc_optimizer(hp.disc_lr), **steps)))


CAIRL_POTENTIAL_PENALTY = Method(cairl_potential_penalty, kl_to_uniform, "CAIRL + a gradient penalty on h_psi")

if __name__ == "__main__":
    import train_on_multigoal  # beside this file

    train_on_multigoal.cli(CAIRL_POTENTIAL_PENALTY, __doc__)
