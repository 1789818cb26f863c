"""PPO on the task's true reward with a KL-to-uniform term: does the oracle stop stalling on hopper?

The oracle (`cairl_jax.methods.ENV_REWARD`, no regulariser) lets its policy's entropy fall to -13 ... -14 on
hopper by the last eighth of training and stalls at 1500-2000 (docs/results/learner.md), where CAIRL, held
by its KL to uniform, keeps -9.5 ... -11. This oracle pays
    alpha * (r - TAU * (log pi(a|s) - log u(a)))
a step: alpha is the reward scale (0.1, as the experts were trained), TAU the temperature per unit of the
true reward (CAIRL's KL weighs about 1/100 of its learned reward per step; hopper's true reward is ~3.5 a
step, so TAU = 0.03 gives the oracle about the same share). TAU is read from $ORACLE_KL_TAU (default 0.03).

    python -m experiments.run --env hopper --demos 4 --algo docs.probes.oracle_kl:ORACLE_KL --alpha 0.1
"""
import os

from cairl_jax.estimators import env_reward
from cairl_jax.methods import Method

TAU = float(os.environ.get("ORACLE_KL_TAU", "0.03"))


def kl_at_tau(reward, log_prob, alpha, log_u):
    """alpha (r - TAU (log pi - log u)); PPO's advantage shift alpha * TAU."""
    return alpha * (reward - TAU * (log_prob - log_u)), alpha * TAU


ORACLE_KL = Method(lambda c, hp: env_reward(), kl_at_tau, "PPO on the task's reward with a KL to uniform", None)
