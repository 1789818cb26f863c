"""GAIL with a least-squares discriminator loss (LSGAN, Mao et al., 2017): only the data loss changes.

    python examples/lsgail.py --iterations 50
    python -m experiments.run --env multigoal --algo examples.lsgail:LS_GAIL   # with the run's outputs
"""
import jax.numpy as jnp

from cairl_jax.estimators import disc_optimizer, discriminator, gail_discriminator
from cairl_jax.methods import Method, entropy_bonus


def least_squares_loss(logits_expert, logits_policy, weight_expert=None, weight_policy=None):
    """0.5 E_expert[(d - 1)^2] + 0.5 E_policy[d^2]; [B], [B] -> [] (row weights unused)."""
    return 0.5 * jnp.mean((logits_expert - 1.0) ** 2) + 0.5 * jnp.mean(logits_policy ** 2)


def ls_gail(config, hp):
    parts = gail_discriminator(gp_coef=hp.gp_coef, hidden=config.hidden)._replace(data_loss=least_squares_loss)
    return discriminator(parts, disc_optimizer(hp.disc_lr), num_steps=config.disc_steps,
                         minibatch_size=config.disc_minibatch)


LS_GAIL = Method(ls_gail, entropy_bonus, "GAIL with a least-squares discriminator loss")

if __name__ == "__main__":
    import train_on_multigoal  # beside this file

    train_on_multigoal.cli(LS_GAIL, __doc__)
