"""GAIL with the log-odds reward log D - log(1 - D) = d(s, a) (the logit itself, as AIRL's reward
is) in place of -log(1 - D): only the reward changes.

    python examples/log_odds_gail.py --iterations 50
    python -m experiments.run --env multigoal --algo examples.log_odds_gail:LOG_ODDS_GAIL
"""
from cairl_jax.estimators import disc_optimizer, discriminator, rewards, sa_discriminator
from cairl_jax.methods import Method, entropy_bonus


def log_odds_gail(config, hp):
    parts = sa_discriminator(rewards.log_odds_reward, gp_coef=hp.gp_coef, hidden=config.hidden)
    return discriminator(parts, disc_optimizer(hp.disc_lr), num_steps=config.disc_steps,
                         minibatch_size=config.disc_minibatch)


LOG_ODDS_GAIL = Method(log_odds_gail, entropy_bonus, "GAIL with the log-odds reward d(s, a)")

if __name__ == "__main__":
    import train_on_multigoal  # beside this file

    train_on_multigoal.cli(LOG_ODDS_GAIL, __doc__)
