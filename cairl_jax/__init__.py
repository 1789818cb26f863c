"""cairl_jax: Causal Adversarial IRL and its baselines, end to end in JAX.

The pieces a user composes:
    cairl_jax.losses       pure loss functions (logistic, gradient penalty, shaping, GAE, PPO clip)
    cairl_jax.estimators   reward estimators as values: gail, airl, fairl, cairl, chain, discriminator
    cairl_jax.methods      Method(estimator, regulariser): the paper's methods (METHODS) and your own
    cairl_jax.train        make_trainer(config, env, method) / make_train: the jitted train_step and run;
                           check_method(config, env, method): a new method's shapes, before compiling
    cairl_jax.load_policy  a run's policy.npz (or a shipped expert) as functions of raw observations
    cairl_jax.load_reward  a run's reward.npz (the learned reward, and its potential) likewise
"""
from cairl_jax.config import Config, HParams
from cairl_jax.estimators import RewardEstimator, chain, discriminator
from cairl_jax.methods import METHODS, Method
from cairl_jax.policy_io import LoadedPolicy, load_policy
from cairl_jax.reward_io import LearnedReward, load_reward
from cairl_jax.train import TrainState, Trainer, check_method, make_train, make_trainer
from cairl_jax.types import Transition

__all__ = ["Config", "HParams", "LearnedReward", "LoadedPolicy", "METHODS", "Method", "RewardEstimator", "TrainState", "Trainer", "Transition", "chain",
           "check_method", "discriminator", "load_policy", "load_reward", "make_train", "make_trainer"]
