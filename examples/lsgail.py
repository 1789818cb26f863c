"""GAIL with a least-squares discriminator loss (LSGAN, Mao et al., 2017): only the data loss changes.

    python examples/lsgail.py --iterations 50
    python -m experiments.run --env multigoal --algo examples.lsgail:LS_GAIL   # with the run's outputs
"""
from cairl_jax.estimators import disc_optimizer, discriminator, gail_discriminator
from cairl_jax.losses import weighted_mean
from cairl_jax.methods import METHODS, Method


def least_squares_loss(logits_expert, logits_policy, weight_expert=None, weight_policy=None):
    """0.5 E_expert[(d - 1)^2] + 0.5 E_policy[d^2], each a mean under its rows' weights (e.g. absorbing
    self-loops, `with_absorbing_state`); [B], [B] -> []."""
    return 0.5 * weighted_mean((logits_expert - 1.0) ** 2, weight_expert) + 0.5 * weighted_mean(logits_policy ** 2,
                                                                                              weight_policy)


def ls_gail(config, hp):
    parts = gail_discriminator(gp_coef=hp.gp_coef, hidden=config.hidden)._replace(data_loss=least_squares_loss)
    return discriminator(parts, disc_optimizer(hp.disc_lr), num_steps=config.disc_steps,
                         minibatch_size=config.disc_minibatch)


GAIL = METHODS["gail"]  # paid and penalised as the shipped GAIL is: only the loss differs
LS_GAIL = Method(ls_gail, GAIL.regulariser, "GAIL with a least-squares discriminator loss", hparams=GAIL.hparams)
if __name__ == "__main__":
    import train_on_multigoal  # beside this file

    train_on_multigoal.cli(LS_GAIL, __doc__)
