"""AIRL's discriminator with GAIL's positive reward: is AIRL's failure on hopper the sign of its reward?

AIRL pays the policy its logit, f - log pi, which is negative on every state its hopper policy visits (-4 ... -13
alpha a step), so ending the episode pays and its episodes last 7 steps, at either gradient penalty, with absorbing
states, and with the demos' log pi floored (docs/results/learner.md). Here the same discriminator pays softplus(logit)
= -log(1 - D), always positive (`rewards.gail_reward`), with no regulariser, as `gail` trains.

    python -m experiments.run --env hopper --demos 4 --algo docs.probes.airl_positive_reward:AIRL_POSITIVE_REWARD
"""
from cairl_jax.estimators import airl_discriminator, discriminator, disc_optimizer, rewards
from cairl_jax.methods import METHODS, Method, no_regulariser


def _estimator(c, hp):
    parts = airl_discriminator(gamma=c.gamma, gp_coef=hp.gp_coef, hidden=c.hidden)
    parts = parts._replace(reward=lambda params, batch: rewards.gail_reward(parts.logits(params, batch)))
    return discriminator(parts, disc_optimizer(hp.disc_lr), num_steps=c.disc_steps, minibatch_size=c.disc_minibatch)


AIRL_POSITIVE_REWARD = Method(_estimator, no_regulariser, "AIRL's discriminator paying softplus(logit), no regulariser",
                              METHODS["airl"].reward_file)
