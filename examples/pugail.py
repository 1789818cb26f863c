"""GAIL with a positive-unlabelled discriminator loss (Xu & Denil, 2019): the policy's rows are
unlabelled, a share `prior` of them taken to be expert-like.

    python examples/pugail.py --iterations 50
    python -m experiments.run --env multigoal --algo examples.pugail:PU_GAIL
"""
import jax
import jax.numpy as jnp

from cairl_jax.estimators import disc_optimizer, discriminator, gail_discriminator
from cairl_jax.losses import weighted_mean
from cairl_jax.methods import METHODS, Method


def pu_loss(prior=0.5, beta=0.0):
    """prior E_E[-log D] + max(-beta, E_pi[-log(1 - D)] - prior E_E[-log(1 - D)]), D = sigmoid(d), each
    expectation a mean under its rows' weights; [B], [B] -> []."""
    def loss(logits_expert, logits_policy, weight_expert=None, weight_policy=None):
        positive = prior * weighted_mean(jax.nn.softplus(-logits_expert), weight_expert)
        unlabelled = (weighted_mean(jax.nn.softplus(logits_policy), weight_policy)
                      - prior * weighted_mean(jax.nn.softplus(logits_expert), weight_expert))
        return positive + jnp.maximum(-beta, unlabelled)
    return loss


def pu_gail(config, hp, prior=0.5):
    parts = gail_discriminator(gp_coef=hp.gp_coef, hidden=config.hidden)._replace(data_loss=pu_loss(prior))
    return discriminator(parts, disc_optimizer(hp.disc_lr), num_steps=config.disc_steps,
                         minibatch_size=config.disc_minibatch)


GAIL = METHODS["gail"]  # paid and penalised as the shipped GAIL is: only the loss differs
PU_GAIL = Method(pu_gail, GAIL.regulariser, "GAIL with a positive-unlabelled discriminator loss", hparams=GAIL.hparams)

if __name__ == "__main__":
    import train_on_multigoal  # beside this file

    train_on_multigoal.cli(PU_GAIL, __doc__)
