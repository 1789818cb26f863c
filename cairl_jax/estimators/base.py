"""Reward estimators as values of pure functions, composed the way optax composes transforms.

A `RewardEstimator` is `(init, update, reward, annotate, potential)`:
    init(key, sample: Transition[B]) -> state
    update(state, expert: Transition[B], policy: Transition[B], key) -> (state, metrics)
    reward(state, batch: Transition[B]) -> [B]   (the learned reward handed to the policy)
    annotate(state, batch) -> batch              (adds `extras` read by estimators chained later)
    potential(state, batch) -> [B], or None      (a shaping potential h(s) of batch.obs, where the
                                                  method learns one: CAIRL's h_psi, AIRL's h)

Batches carry normalised observations and `log_prob` = log pi(a|s) under the current policy
(expert batches too), so an estimator never needs the policy itself. Everywhere the expert side
comes before the policy side: update(state, expert, policy, key), data_loss(logits_expert,
logits_policy, ...), regulariser(params, expert, policy, key).

A discriminator is first a `Discriminator` value: its parts as pure functions (network init,
logits, reward, the data loss, regularisers, ...). `discriminator(parts, optimizer, ...)` trains
them; a variant of a shipped one is `parts._replace(data_loss=...)` or `add_regularisers(parts,
...)`. `chain(...)` runs several estimators in order.
"""
from __future__ import annotations

from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import optax

from cairl_jax import losses
from cairl_jax.types import Transition


def _identity_annotate(state, batch):
    return batch


class RewardEstimator(NamedTuple):
    """A reward estimator's pure functions (the module docstring gives their signatures and shapes)."""

    init: Callable
    update: Callable
    reward: Callable
    annotate: Callable = _identity_annotate
    potential: Callable | None = None


class DiscriminatorState(NamedTuple):
    """One discriminator's state: its network parameters and its optimiser's state."""

    params: Any
    opt_state: Any


# A regulariser adds to a discriminator's loss: (params, expert mb, policy mb, key) -> scalar.
Regulariser = Callable[[Any, Transition, Transition, jax.Array], jax.Array]


class Discriminator(NamedTuple):
    """The parts of one discriminator (expert = 1, policy = 0), each a pure function:

    init(key, sample: Transition) -> params
    logits(params, batch [B]) -> [B], or ([B], extras): per-row values computed on the way to the
        logit (e.g. a potential h(s)) that regularisers read from `batch.extras`; they are computed
        once per minibatch and differentiated through, so a penalty on them shares the logit's passes.
    reward(params, batch [B]) -> [B]: the reward handed on (to the policy, or to later estimators).
    data_loss(logits_expert [B], logits_policy [B], weight_expert, weight_policy) -> []: the loss on the
        data (default `losses.logistic_loss`; weights are [B] or None, e.g. absorbing self-loops: a
        loss takes its means under them, `losses.weighted_mean`, as `with_absorbing_state` needs).
    regularisers: `Regulariser`s, added to the data loss.
    annotate(params, batch) -> batch, or None: extras for estimators chained after this one.
    prepare(params, batch) -> batch, or None: once per update on both full batches with the params
        from before it, e.g. to fix a bootstrap target for all the update's steps.
    networks: named functions of (params, *inputs) that the parts are built on (e.g. CAIRL's
        "potential": h(params, obs)), for regularisers written outside, like `gradient_penalty`.
    """

    init: Callable
    logits: Callable
    reward: Callable
    data_loss: Callable = losses.logistic_loss
    regularisers: tuple = ()
    annotate: Callable | None = None
    prepare: Callable | None = None
    networks: dict = {}


def add_regularisers(parts: Discriminator, *regularisers: Regulariser) -> Discriminator:
    """`parts` with `regularisers` added to its loss."""
    return parts._replace(regularisers=tuple(parts.regularisers) + tuple(regularisers))


def sample_rows(key, batch: Transition, size: int) -> Transition:
    """`size` rows drawn uniformly with replacement from a [N] batch."""
    n = batch.obs.shape[0]
    idx = jax.random.randint(key, (size,), 0, n)
    return jax.tree_util.tree_map(lambda x: x[idx], batch)


def discriminator(parts: Discriminator, optimizer: optax.GradientTransformation, *, num_steps: int,
                  minibatch_size: int) -> RewardEstimator:
    """Trains `parts` for `num_steps` minibatch steps per update, `minibatch_size` rows of each side:

    loss(params) = data_loss(logits(expert), logits(policy)) + sum_k reg_k(params, expert, policy, key).

    Metrics: `loss` (the data loss), `reg`, `expert_acc` / `policy_acc` (logit > 0 / < 0), the mean logits
    `expert_logit` / `policy_logit`, the logit extras' means `expert_<name>` / `policy_<name>`, and
    `grad_steps`, the optimiser steps taken (num_steps).
    """
    p = parts

    def init(key, sample):
        params = p.init(key, sample)
        return DiscriminatorState(params, optimizer.init(params))

    def scored(params, batch):
        out = p.logits(params, batch)
        return (out[0], out[1]) if isinstance(out, tuple) else (out, {})

    def loss_fn(params, expert, policy, key):
        (le, e_extras), (lp, p_extras) = scored(params, expert), scored(params, policy)
        expert, policy = with_extras(expert, **e_extras), with_extras(policy, **p_extras)
        data_loss = p.data_loss(le, lp, expert.extras.get("weight"), policy.extras.get("weight"))
        keys = jax.random.split(key, max(len(p.regularisers), 1))
        reg = sum((r(params, expert, policy, k) for r, k in zip(p.regularisers, keys)), jnp.zeros(()))
        metrics = {"loss": data_loss, "reg": reg, "expert_acc": jnp.mean(le > 0), "policy_acc": jnp.mean(lp < 0),
                   "expert_logit": jnp.mean(le), "policy_logit": jnp.mean(lp)}
        metrics.update({f"expert_{k}": jnp.mean(v) for k, v in e_extras.items()})
        metrics.update({f"policy_{k}": jnp.mean(v) for k, v in p_extras.items()})
        return data_loss + reg, metrics

    def update(state, expert, policy, key):
        if p.prepare is not None:
            expert, policy = p.prepare(state.params, expert), p.prepare(state.params, policy)

        def step(carry, k):
            params, opt_state = carry
            k_e, k_p, k_r = jax.random.split(k, 3)
            e_mb = sample_rows(k_e, expert, minibatch_size)
            p_mb = sample_rows(k_p, policy, minibatch_size)
            grads, metrics = jax.grad(loss_fn, has_aux=True)(params, e_mb, p_mb, k_r)
            updates, opt_state = optimizer.update(grads, opt_state, params)
            return (optax.apply_updates(params, updates), opt_state), metrics

        (params, opt_state), metrics = jax.lax.scan(step, tuple(state), jax.random.split(key, num_steps))
        steps = jax.tree_util.tree_leaves(metrics)[0].size  # one stacked row per step the scan ran
        return DiscriminatorState(params, opt_state), {**jax.tree_util.tree_map(jnp.mean, metrics),
                                                       "grad_steps": jnp.float32(steps)}

    def reward_fn(state, batch):
        return p.reward(state.params, batch)

    def annotate_fn(state, batch):
        return batch if p.annotate is None else p.annotate(state.params, batch)

    potential_of = p.networks.get("potential")
    potential = None if potential_of is None else (lambda state, batch: potential_of(state.params, batch.obs))
    return RewardEstimator(init, update, reward_fn, annotate_fn, potential)


def chain(*named: tuple[str, RewardEstimator]) -> RewardEstimator:
    """Run estimators in order: each is updated, then annotates both batches for the next ones.

    The reward is the last estimator's, after every earlier one has annotated the batch; the
    potential, the last one's that has one. Metrics are prefixed with each estimator's name.
    """
    names = [n for n, _ in named]
    ests = [e for _, e in named]

    def init(key, sample):
        keys = jax.random.split(key, len(ests))
        states = []
        for est, k in zip(ests, keys):
            s = est.init(k, sample)
            sample = est.annotate(s, sample)
            states.append(s)
        return tuple(states)

    def update(states, expert, policy, key):
        keys = jax.random.split(key, len(ests))
        new_states, metrics = [], {}
        for name, est, s, k in zip(names, ests, states, keys):
            s, m = est.update(s, expert, policy, k)
            expert, policy = est.annotate(s, expert), est.annotate(s, policy)
            new_states.append(s)
            metrics.update({f"{name}/{key_}": v for key_, v in m.items()})
        return tuple(new_states), metrics

    def annotate(states, batch):
        for est, s in zip(ests, states):
            batch = est.annotate(s, batch)
        return batch

    def reward(states, batch):
        for est, s in zip(ests[:-1], states[:-1]):
            batch = est.annotate(s, batch)
        return ests[-1].reward(states[-1], batch)

    last = max((i for i, e in enumerate(ests) if e.potential is not None), default=None)

    def potential(states, batch):
        for est, s in zip(ests[:last], states[:last]):
            batch = est.annotate(s, batch)
        return ests[last].potential(states[last], batch)

    return RewardEstimator(init, update, reward, annotate, None if last is None else potential)


def with_extras(batch: Transition, **extras) -> Transition:
    """`batch` with `extras` added to its extras dict (each [B, ...]; a name already there is replaced):
    how an estimator hands per-row values (a state logit, a potential) to those chained after it."""
    return batch._replace(extras={**batch.extras, **extras})


def pair_weight(expert: Transition, policy: Transition):
    """The weight [B] of an expert/policy row pair (the product of the rows' extras["weight"], 1 where a
    side has none), or None where neither side is weighted: a penalty on their interpolates takes its
    mean under it, so a zero-weight row (an absorbing self-loop of no termination) adds nothing."""
    we, wp = expert.extras.get("weight"), policy.extras.get("weight")
    if we is None and wp is None:
        return None
    return (1.0 if we is None else we) * (1.0 if wp is None else wp)


def obs_action(batch: Transition) -> jax.Array:
    """Network input [B, o + d] for (s, a) critics."""
    return jnp.concatenate([batch.obs, batch.action], axis=-1)


def gradient_penalty(inputs: Callable[[Transition], Any], logit_of_inputs: Callable[[Any, Any], jax.Array], coef,
                     centre: float = 0.0) -> Regulariser:
    """A regulariser: `losses.gradient_penalty` of logit_of_inputs(params, x) at expert/policy mixes of
    x = inputs(batch), zero-centred (centre=0, the paper's) or one-centred (centre=1, WGAN-GP), under
    the rows' weights (`pair_weight`)."""

    def reg(params, expert, policy, key):
        return losses.gradient_penalty(lambda x: logit_of_inputs(params, x), inputs(expert), inputs(policy), key, coef,
                                       centre, pair_weight(expert, policy))

    return reg
