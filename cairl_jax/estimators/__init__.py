"""The methods of the paper as `RewardEstimator` values, and the registry the CLI uses."""
from __future__ import annotations

import importlib
from typing import Callable, NamedTuple

import optax

from cairl_jax.config import Config, HParams
from cairl_jax.estimators.absorbing import with_absorbing_state
from cairl_jax.estimators import rewards
from cairl_jax.estimators.airl import airl, airl_discriminator
from cairl_jax.estimators.base import (Discriminator, RewardEstimator, add_regularisers, chain, discriminator,
                                       gradient_penalty, obs_action, with_extras)
from cairl_jax.estimators.cairl import POTENTIAL, STATE_LOGIT, cairl, reward_discriminator, state_discriminator
from cairl_jax.estimators.env_reward import env_reward
from cairl_jax.estimators.gail import fairl, fairl_discriminator, gail, gail_discriminator, sa_discriminator


def disc_optimizer(lr) -> optax.GradientTransformation:
    """Adam(beta1=0, beta2=0.99) (Table 3); `lr` may be traced."""
    return optax.adam(lr, b1=0.0, b2=0.99)


class Algo(NamedTuple):
    """build(config, hparams) -> RewardEstimator (None for BC); regulariser: "kl" | "entropy" | "none"."""

    build: Callable[[Config, HParams], RewardEstimator | None]
    regulariser: str
    description: str


def _common(c: Config, hp: HParams) -> dict:
    return dict(num_steps=c.disc_steps, minibatch_size=c.disc_minibatch, gp_coef=hp.gp_coef, hidden=c.hidden)


def _cairl(softplus):
    def build(c, hp):
        return cairl(disc_optimizer(hp.disc_lr), disc_optimizer(hp.disc_lr), gamma=c.gamma,
                     shaping_coef=hp.shaping_coef, softplus=softplus, activation_coef=hp.activation_coef,
                     target=c.target_potential, **_common(c, hp))
    return build


def _airl(softplus=False, absorb=False):
    def build(c, hp):
        est = airl(disc_optimizer(hp.disc_lr), gamma=c.gamma, softplus=softplus, **_common(c, hp))
        return with_absorbing_state(est, c.gamma) if absorb else est
    return build


ALGOS: dict[str, Algo] = {
    # The paper's default ends r_theta in a softplus; in our runs that variant learned a positive
    # per-step reward and a survival-biased policy (docs/method_notes.md), so `cairl` is linear.
    "cairl": Algo(_cairl(False), "kl", "CAIRL (linear r_theta), KL-to-uniform PPO"),
    "cairl_softplus": Algo(_cairl(True), "kl", "CAIRL with a softplus r_theta (the paper's App. D.2 choice)"),
    "cairl_nokl": Algo(_cairl(False), "entropy", "CAIRL with an entropy bonus instead of the KL (survival-biased)"),
    "airl": Algo(_airl(), "none", "AIRL, reward f - log pi"),
    "airl_absorb": Algo(_airl(absorb=True), "none", "AIRL with absorbing states (Kostrikov et al.)"),
    "airl_softplus": Algo(_airl(softplus=True), "none", "AIRL with a softplus reward network"),
    "gail": Algo(lambda c, hp: gail(disc_optimizer(hp.disc_lr), **_common(c, hp)), "entropy", "GAIL, reward -log(1-D)"),
    "fairl": Algo(lambda c, hp: fairl(disc_optimizer(hp.disc_lr), **_common(c, hp)), "entropy", "FAIRL, reward exp(d)(-d), clipped"),
    "bc": Algo(lambda c, hp: None, "none", "behavioural cloning (max likelihood on the demos)"),
}

def resolve(name: str) -> Algo:
    """The method `name`: a registered one (`ALGOS`), or "package.module:attr" naming an `Algo` value
    defined outside this package (imported on the way), e.g. "examples.lsgail:LS_GAIL".
    Raises ValueError naming what is wrong."""
    if name in ALGOS:
        return ALGOS[name]
    if ":" not in name:
        raise ValueError(f"unknown algo {name!r}; valid: {', '.join(ALGOS)}, or package.module:name of an Algo")
    module, _, attr = name.partition(":")
    try:
        value = getattr(importlib.import_module(module), attr)
    except ImportError as e:
        raise ValueError(f"algo {name!r}: cannot import module {module!r} ({e})") from None
    except AttributeError:
        raise ValueError(f"algo {name!r}: module {module!r} has no {attr!r}") from None
    if not isinstance(value, Algo):
        raise ValueError(f"algo {name!r}: {attr} is a {type(value).__name__}, not a cairl_jax.estimators.Algo")
    return value


__all__ = ["ALGOS", "Algo", "resolve", "Discriminator", "POTENTIAL", "RewardEstimator", "STATE_LOGIT", "add_regularisers", "airl",
           "airl_discriminator", "cairl", "chain", "disc_optimizer", "discriminator", "env_reward", "fairl",
           "fairl_discriminator", "gail", "gail_discriminator", "gradient_penalty", "obs_action", "reward_discriminator",
           "rewards", "sa_discriminator", "state_discriminator", "with_absorbing_state", "with_extras"]
