"""A Wasserstein critic (WGAN-GP, Gulrajani et al., 2017) in GAIL's place: loss E_pi[d] - E_E[d], the
one-centred gradient penalty on (s, a) interpolates, reward d(s, a) itself.

    python -m experiments.run --env multigoal --algo examples.wasserstein_critic:WASSERSTEIN
"""
from cairl_jax.estimators import disc_optimizer, discriminator, gradient_penalty, obs_action, rewards, sa_discriminator
from cairl_jax.losses import weighted_mean
from cairl_jax.methods import Method, entropy_bonus


def wasserstein_loss(logits_expert, logits_policy, weight_expert=None, weight_policy=None):
    """E_pi[d] - E_E[d] under the rows' weights; [B], [B] -> []."""
    return weighted_mean(logits_policy, weight_policy) - weighted_mean(logits_expert, weight_expert)


def wasserstein(config, hp, gp_coef=10.0):
    parts = sa_discriminator(rewards.log_odds_reward, gp_coef=0.0, hidden=config.hidden)
    penalty = gradient_penalty(obs_action, parts.networks["logit"], gp_coef, centre=1.0)
    parts = parts._replace(data_loss=wasserstein_loss, regularisers=(penalty,))
    return discriminator(parts, disc_optimizer(hp.disc_lr), num_steps=config.disc_steps,
                         minibatch_size=config.disc_minibatch)


WASSERSTEIN = Method(wasserstein, entropy_bonus, "a Wasserstein critic with WGAN-GP's penalty; reward d(s, a)")

if __name__ == "__main__":
    import train_on_multigoal  # beside this file

    train_on_multigoal.cli(WASSERSTEIN, __doc__)
