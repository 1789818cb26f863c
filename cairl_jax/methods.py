"""Methods as values: what learns the reward and what regularises the policy, in one object.

A `Method` is `(estimator, regulariser, description, reward_file)`:
    estimator(config, hparams) -> RewardEstimator; None for a method that learns no reward
        (behavioural cloning: the policy is fit to the demos' actions instead of trained by PPO);
    regulariser(reward [T, B], log_prob [T, B], alpha, log_u) -> (per-step PPO reward [T, B], shift):
        the policy's per-step term, and the coefficient c of its -c log pi part, whose direct
        gradient PPO's advantages carry as the constant -c (Eq. 19's A_alpha = A - alpha);
    reward_file: how the learned reward goes into a run's reward.npz (`cairl_jax.reward_io`): by
        default the whole estimator state, reloaded through the method itself
        (`reward_io.method_reward_file`); the shipped methods save their reward network
        (`reward_io.network_reward_file`); None: no file.
    hparams: the method's own defaults for `HParams` fields, as (field, value) pairs, where it departs
        from Table 3's shared values (`method_hparams`; the command line's flags still win).

`make_trainer(config, env, method)` trains any of them. The registry `METHODS` holds the paper's;
each is a few lines of public parts, and a user's own is one `Method(...)` (see examples/), which
the command line's `--algo package.module:name` runs like a shipped one (`resolve`).
"""
from __future__ import annotations

import importlib
from typing import Callable, NamedTuple

from cairl_jax.config import Config, HParams
from cairl_jax.reward_io import method_reward_file, network_reward_file
from cairl_jax.estimators import (RewardEstimator, airl, chain, disc_optimizer, discriminator, env_reward, fairl,
                                  gail, reward_discriminator, state_discriminator, with_absorbing_state)


def kl_to_uniform(reward, log_prob, alpha, log_u):
    """Eq. 16: alpha r - alpha (log pi - log u), the KL to the uniform policy; shift alpha."""
    return alpha * (reward - (log_prob - log_u)), alpha


def entropy_bonus(reward, log_prob, alpha, log_u):
    """alpha r - alpha log pi, soft RL's entropy bonus (positive per step: survival-biased); shift alpha."""
    del log_u
    return alpha * (reward - log_prob), alpha


def no_regulariser(reward, log_prob, alpha, log_u):
    """alpha r: alpha is a reward scale (AIRL's f - log pi already holds the entropy term); shift 0."""
    del log_prob, log_u
    return alpha * reward, 0.0


class Method(NamedTuple):
    """An imitation method as a value (the module docstring): what learns the reward, what
    regularises the policy, a description, and how its reward is saved."""

    estimator: Callable[[Config, HParams], RewardEstimator] | None
    regulariser: Callable = kl_to_uniform
    description: str = ""
    reward_file: Callable | None = method_reward_file
    hparams: tuple = ()


def method_hparams(method: Method, hparams: HParams) -> HParams:
    """`hparams` with the method's own defaults (`Method.hparams`) in place of the fields they name."""
    return hparams._replace(**dict(method.hparams))


def _steps(c: Config, hp: HParams) -> dict:
    return dict(num_steps=c.disc_steps, minibatch_size=c.disc_minibatch, gp_coef=hp.gp_coef, hidden=c.hidden)


def cairl_parts(c: Config, hp: HParams, softplus: bool):
    """CAIRL's two discriminators' parts, (state D_phi, reward D_theta,psi), with every CAIRL setting of
    the run: gamma, the target potential (Config), the gradient-penalty, shaping and activation
    coefficients (HParams). A variant changes a part (`add_regularisers`, `_replace`) and trains them
    with `cairl_from_parts`, so the flags reach it as they reach CAIRL."""
    state = state_discriminator(gp_coef=hp.gp_coef, hidden=c.hidden)
    reward = reward_discriminator(gamma=c.gamma, gp_coef=hp.gp_coef, shaping_coef=hp.shaping_coef, softplus=softplus,
                                  activation_coef=hp.activation_coef, hidden=c.hidden, target=c.target_potential)
    return state, reward


def cairl_from_parts(c: Config, hp: HParams, state, reward) -> RewardEstimator:
    """chain(("state", state), ("reward", reward)), each trained as CAIRL's are (Adam at hp.disc_lr,
    c.disc_steps steps of c.disc_minibatch rows of each side per update)."""
    steps = dict(num_steps=c.disc_steps, minibatch_size=c.disc_minibatch)
    return chain(("state", discriminator(state, disc_optimizer(hp.disc_lr), **steps)),
                 ("reward", discriminator(reward, disc_optimizer(hp.disc_lr), **steps)))


def _cairl(softplus):
    def estimator(c, hp):
        return cairl_from_parts(c, hp, *cairl_parts(c, hp, softplus))
    return estimator


def _airl(softplus=False, absorb=False):
    def estimator(c, hp):
        est = airl(disc_optimizer(hp.disc_lr), gamma=c.gamma, softplus=softplus, **_steps(c, hp))
        return with_absorbing_state(est, c.gamma) if absorb else est
    return estimator


_CAIRL_FILE = dict(chain_index=1)  # chain(("state", ...), ("reward", ...)): r_theta and h_psi are the second's
METHODS: dict[str, Method] = {
    # The paper's default ends r_theta in a softplus; on the goal tasks that variant learns a positive
    # per-step reward and a survival-biased policy, so `cairl` is linear.
    "cairl": Method(_cairl(False), kl_to_uniform, "CAIRL (linear r_theta), KL-to-uniform PPO",
                    network_reward_file("cairl", **_CAIRL_FILE)),
    "cairl_softplus": Method(_cairl(True), kl_to_uniform, "CAIRL with a softplus r_theta (the paper's App. D.2 choice)",
                             network_reward_file("cairl", softplus=True, **_CAIRL_FILE)),
    "cairl_nokl": Method(_cairl(False), entropy_bonus, "CAIRL with an entropy bonus instead of the KL (survival-biased)",
                         network_reward_file("cairl", **_CAIRL_FILE)),
    "airl": Method(_airl(), no_regulariser, "AIRL, reward f - log pi", network_reward_file("airl")),
    "airl_absorb": Method(_airl(absorb=True), no_regulariser, "AIRL with absorbing states (Kostrikov et al.)",
                          network_reward_file("airl", absorbing=True)),
    "airl_softplus": Method(_airl(softplus=True), no_regulariser, "AIRL with a softplus reward network",
                            network_reward_file("airl", softplus=True)),
    # GAIL's and FAIRL's rewards are 0.2-0.6 a step where the policy's -log pi is 2-4: paid with an entropy
    # bonus, or at Table 3's gradient penalty 1e-4 (their discriminators saturate), they stand still on hopper
    # and halfcheetah; without the bonus at a penalty of 1 GAIL hops and runs (the learner results page).
    "gail": Method(lambda c, hp: gail(disc_optimizer(hp.disc_lr), **_steps(c, hp)), no_regulariser,
                   "GAIL, reward -log(1-D), no entropy bonus, gradient penalty 1", network_reward_file("gail"),
                   hparams=(("gp_coef", 1.0),)),
    "fairl": Method(lambda c, hp: fairl(disc_optimizer(hp.disc_lr), **_steps(c, hp)), no_regulariser,
                    "FAIRL, reward exp(d)(-d), clipped, no entropy bonus, gradient penalty 1", network_reward_file("fairl"),
                    hparams=(("gp_coef", 1.0),)),
    "bc": Method(None, no_regulariser, "behavioural cloning (max likelihood on the demos)", None),
}


# PPO on the task's own reward (alpha scales it): the experts and the oracle rows; not an imitation method,
# and no reward file (nothing was learned).
ENV_REWARD = Method(lambda c, hp: env_reward(), no_regulariser, "PPO on the task's reward", None)


def resolve(name: str) -> Method:
    """The method `name`: a registered one (`METHODS`), or "package.module:attr" naming a `Method`
    defined outside this package (imported on the way), e.g. "examples.lsgail:LS_GAIL".
    Raises ValueError naming what is wrong."""
    if name in METHODS:
        return METHODS[name]
    if ":" not in name:
        raise ValueError(f"unknown algo {name!r}; valid: {', '.join(METHODS)}, or package.module:name of a Method")
    module, _, attr = name.partition(":")
    try:
        value = getattr(importlib.import_module(module), attr)
    except ImportError as e:
        raise ValueError(f"algo {name!r}: cannot import module {module!r} ({e})") from None
    except AttributeError:
        raise ValueError(f"algo {name!r}: module {module!r} has no {attr!r}") from None
    if not isinstance(value, Method):
        raise ValueError(f"algo {name!r}: {attr} is a {type(value).__name__}, not a cairl_jax.methods.Method")
    return value


def resolve_adversarial(name: str) -> Method:
    """`resolve(name)`, refusing a method that learns no reward (behavioural cloning: no PPO loop, so
    nothing to train as lanes of one adversarial program); ValueError naming it otherwise."""
    method = resolve(name)
    if method.estimator is None:
        adversarial = ", ".join(m for m, v in METHODS.items() if v.estimator is not None)
        raise ValueError(f"{name!r} learns no reward (behavioural cloning), so it has no sweep; valid: {adversarial}")
    return method


__all__ = ["ENV_REWARD", "METHODS", "Method", "cairl_from_parts", "cairl_parts", "entropy_bonus", "kl_to_uniform",
           "method_hparams", "no_regulariser", "resolve", "resolve_adversarial"]
