"""Learned rewards as small, versioned .npz files (`reward.npz` in every run directory), and their
loader, which gives them back as pure functions of raw observations and actions.

    reward = cairl_jax.load_reward("runs/cairl-hopper-s0/reward.npz")
    r = jax.jit(reward.reward)(obs, action)     # [B, o], [B, d] -> [B]
    h = reward.potential(obs)                   # [B] (CAIRL and AIRL; None for GAIL and FAIRL)

How a method's reward is written is the method's own choice (`Method.reward_file`, an exporter of
this module), and the file's `kind` says which:
    "method": any method, registered or given as "package.module:NAME" (the default exporter,
             `method_reward_file`): the whole estimator state, the run's Config and HParams and the
             method's name; loading imports the method, rebuilds its estimator and gives its
             training-time reward, `estimator.reward` on the batch the trainer would build.
             `reward(obs, action, next_obs=None, terminated=None, truncated=None, log_prob=None)`:
             the inputs the reward reads (metadata "reads", found from its jaxpr) must be given;
             `potential(obs)` is `estimator.potential` where the method has one (metadata "potential").
    "cairl": r_theta(s, a), CAIRL's reward network (softplus-activated where the run's was);
             `potential` is its h_psi(s).
    "airl":  g(s, a), AIRL's reward term of f = g + gamma h(s') - h(s) (the policy was trained on
             f - log pi; g is the part meant to transfer); `potential` is h(s).
    "gail":  softplus(d(s, a)) = -log(1 - D), the reward GAIL's policy was trained on.
    "fairl": exp(d) (-d), clipped (estimators.rewards.fairl_reward), likewise.
The file holds the networks' parameters ("param/<path>", see `cairl_jax.npz_io`), the observation
normaliser the networks were trained behind (`obs_mean`, `obs_var`, `obs_count`), `format_version`
and JSON `metadata` (kind, algo, env, hidden sizes, softplus, absorbing, gamma, alpha, the policy
regulariser of the run, sizes, how it was made).
"""
from __future__ import annotations

import dataclasses
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from cairl_jax import normalization, npz_io
from cairl_jax.config import Config, HParams
from cairl_jax.estimators.airl import ShapedRewardNet
from cairl_jax.estimators.rewards import fairl_reward, gail_reward
from cairl_jax.networks import scalar_mlp
from cairl_jax.types import Transition, zero_transitions
from envs_mjx.base import Wrapper

FORMAT_VERSION = 1
KINDS = ("method", "cairl", "airl", "gail", "fairl")
REQUIRED_METADATA = ("kind", "algo", "env", "env_params", "hidden", "softplus", "absorbing", "gamma",
                     "observation_size", "action_size")
# The batch fields a "method" reward may read besides obs and action, in `Transition` order.
OPTIONAL_INPUTS = ("next_obs", "terminated", "truncated", "log_prob")


class RewardExport(NamedTuple):
    """What an exporter puts in a reward file: its kind, the parameters (a pytree of arrays) and
    metadata of its own (merged over the run's)."""
    kind: str
    params: dict
    metadata: dict


def network_reward_file(kind: str, softplus: bool = False, absorbing: bool = False, chain_index: int | None = None):
    """An exporter of a shipped reward network ("cairl", "airl", "gail", "fairl"): its parameters
    only, from the estimator state (at `chain_index` of a `chain`'s state tuple, if given).
    exporter(estimator, estimator_state, sample) -> RewardExport."""
    def export(estimator, estimator_state, sample):
        del estimator, sample
        state = estimator_state if chain_index is None else estimator_state[chain_index]
        return RewardExport(kind, state.params, {"softplus": softplus, "absorbing": absorbing})
    return export


def _leaf_dict(tree) -> dict:
    return {f"{i:05d}": x for i, x in enumerate(jax.tree_util.tree_leaves(tree))}


def _batch(sample, obs, action, **given):
    """The Transition a reward reads: `sample`'s zeros where a field is not given."""
    fields = {"obs": obs, "action": action, **{k: v for k, v in given.items() if v is not None}}
    n = obs.shape[0]
    zeros = lambda x: jnp.zeros((n,) + x.shape[1:], x.dtype)
    return type(sample)(**{name: fields.get(name, zeros(getattr(sample, name))) for name in sample._fields
                           if name != "extras"}, extras={})


def reads(estimator, estimator_state, sample) -> tuple:
    """The fields of `sample` (a Transition) that estimator.reward(state, batch) reads: the inputs of
    its jaxpr that any equation uses (by shapes alone: nothing runs)."""
    names = [n for n in sample._fields if n != "extras"]
    closed = jax.make_jaxpr(lambda *xs: estimator.reward(estimator_state, type(sample)(*xs, extras={})))(
        *(getattr(sample, n) for n in names))
    used = {id(v) for eqn in closed.jaxpr.eqns for v in eqn.invars}
    used |= {id(v) for v in closed.jaxpr.outvars}
    return tuple(n for n, v in zip(names, closed.jaxpr.invars) if id(v) in used)


def method_reward_file(estimator, estimator_state, sample):
    """The default exporter: the whole estimator state (as leaves "00000", ...) and which batch fields
    its reward reads. A reward that reads the env's own reward is not a learned one: None (no file)."""
    fields = reads(estimator, estimator_state, sample)
    if "reward" in fields:
        return None
    return RewardExport("method", _leaf_dict(estimator_state), {"softplus": False, "absorbing": False,
                                                                "reads": list(fields),
                                                                "potential": estimator.potential is not None})


def save_reward(path, algo: str, estimator_state, obs_stats: normalization.RunningStats, metadata: dict,
                config=None, hparams=None) -> bool:
    """Writes the learned reward of method `algo` (a registered name or "package.module:NAME"),
    from one seed's `estimator_state`, to `path` as the method's `reward_file` exporter says.
    Returns False, writing nothing, for a method without a learned reward (bc, PPO on the env's).

    metadata must hold env, env_params, hidden, gamma, observation_size and action_size; kind, algo,
    and what the exporter adds are filled in. config and hparams (the run's) are what a "method"
    file rebuilds the estimator from; they are recorded in it and required for one.
    """
    from cairl_jax.methods import resolve  # here: cairl_jax.methods imports this module

    method = resolve(algo)
    if method.estimator is None or method.reward_file is None:
        return False
    given_config = config
    config = Config(env=metadata["env"]) if config is None else config
    hparams = HParams() if hparams is None else hparams
    estimator = method.estimator(config, hparams.as_arrays())
    export = method.reward_file(estimator, estimator_state, _sample(metadata))
    if export is None:
        return False
    if export.kind == "method" and given_config is None:
        raise ValueError(f"save_reward: a 'method' reward file of {algo!r} needs the run's config (and hparams) "
                         "to rebuild its estimator from")
    metadata = {**metadata, **export.metadata, "kind": export.kind, "algo": algo}
    if export.kind == "method":
        metadata.update(config=dataclasses.asdict(config),
                        hparams={k: None if v is None else float(v) for k, v in hparams._asdict().items()})
    npz_io.check_metadata(metadata, REQUIRED_METADATA, "save_reward")
    npz_io.write(path, FORMAT_VERSION, metadata, npz_io.obs_stats_fields(obs_stats), export.params)
    return True


def _sample(metadata) -> Transition:
    """A one-row zero batch of the env's sizes (the estimator's input shapes)."""
    return zero_transitions(1, int(metadata["observation_size"]), int(metadata["action_size"]))


class LearnedReward(NamedTuple):
    """A reward file as pure, batched, jittable functions of *raw* observations (normalised inside).

    reward(obs [B, o], action [B, d]) -> [B]   (what it is: see the module docstring, by `kind`; a
        "method" reward also takes next_obs [B, o], terminated, truncated, log_prob [B] where it reads them)
    potential(obs [B, o]) -> [B], or None where the method has no potential (gail, fairl, and a
        "method" file of an estimator whose `potential` is None).
    apply(params, obs_stats, obs, action) -> [B]: `reward` with its parameters as arguments, so that
        one compiled program serves several files of the same network (e.g. a run's seeds).
    """
    kind: str
    reward: Callable
    potential: Callable | None
    apply: Callable
    params: dict
    obs_stats: normalization.RunningStats
    metadata: dict


def _networks(metadata):
    """(init(key, obs, action) -> params, reward_fn(params, x, a), potential_fn(params, x) | None)."""
    hidden = tuple(int(h) for h in metadata["hidden"])
    if metadata["kind"] in ("cairl", "airl"):
        net = ShapedRewardNet(hidden, bool(metadata["softplus"]))
        return (lambda k, x, a: net.init(k, x, a, x),
                lambda p, x, a: net.apply(p, x, a, method=ShapedRewardNet.reward),
                lambda p, x: net.apply(p, x, method=ShapedRewardNet.potential))
    net = scalar_mlp(hidden)
    of_logit = gail_reward if metadata["kind"] == "gail" else fairl_reward
    return (lambda k, x, a: net.init(k, jnp.concatenate([x, a], -1)),
            lambda p, x, a: of_logit(net.apply(p, jnp.concatenate([x, a], -1))[..., 0]), None)


def load_reward(path) -> LearnedReward:
    """The reward file at `path`, validated, as functions. Raises ValueError naming the file and field
    (for a "method" file, also where its method cannot be imported or rebuilt)."""
    fields, flat, metadata = npz_io.read(path, "reward", FORMAT_VERSION, npz_io.OBS_STATS_FIELDS, REQUIRED_METADATA)
    if metadata["kind"] not in KINDS:
        raise ValueError(f"{path}: field 'metadata' has kind {metadata['kind']!r}; valid: {', '.join(KINDS)}")
    obs_size, action_size = int(metadata["observation_size"]), int(metadata["action_size"])
    stats = normalization.RunningStats(*(jnp.asarray(x) for x in npz_io.obs_stats_from_fields(path, fields, obs_size)))
    if metadata["kind"] == "method":
        return _load_method_reward(path, flat, stats, metadata)
    init, reward_of, potential_of = _networks(metadata)
    # An absorbing-state AIRL network reads one more input: the absorbing indicator (0 off it).
    net_obs_size = obs_size + bool(metadata["absorbing"])
    template = jax.eval_shape(lambda: init(jax.random.PRNGKey(0), jnp.zeros((1, net_obs_size)),
                                           jnp.zeros((1, action_size))))
    params = jax.tree_util.tree_map(jnp.asarray, npz_io.check_params(path, flat, template, "reward"))

    def inputs(stats_, obs):
        x = normalization.normalize(stats_, obs)
        return jnp.concatenate([x, jnp.zeros(x.shape[:-1] + (1,), x.dtype)], -1) if metadata["absorbing"] else x

    def apply(params_, stats_, obs, action):
        return reward_of(params_, inputs(stats_, obs), action)

    def reward(obs, action):
        return apply(params, stats, obs, action)

    potential = None if potential_of is None else (lambda obs: potential_of(params, inputs(stats, obs)))
    return LearnedReward(metadata["kind"], reward, potential, apply, params, stats, metadata)


def _load_method_reward(path, flat, stats, metadata) -> LearnedReward:
    """A "method" file: its method imported and its estimator rebuilt from the recorded Config and
    HParams, the state restored into it; reward/apply as `estimator.reward` on raw inputs."""
    from cairl_jax.methods import resolve  # here: cairl_jax.methods imports this module

    for key in ("config", "hparams", "reads"):
        if key not in metadata:
            raise ValueError(f"{path}: field 'metadata' has no {key!r} (a 'method' reward file records it)")
    algo = metadata["algo"]
    try:
        method = resolve(algo)
        config = Config.from_dict(metadata["config"])
        hparams = HParams(**{k: v for k, v in metadata["hparams"].items() if k in HParams._fields})
        estimator = method.estimator(config, hparams.as_arrays())
    except Exception as e:  # an import that fails, a method changed since: say so, with the file
        raise ValueError(f"{path}: its method {algo!r} cannot be rebuilt ({type(e).__name__}: {e})") from None
    sample = _sample(metadata)
    template = jax.eval_shape(estimator.init, jax.random.PRNGKey(0), sample)
    leaves, treedef = jax.tree_util.tree_flatten(template)
    want = _leaf_dict([np.zeros(x.shape, x.dtype) for x in leaves])
    checked = npz_io.check_params(path, flat, want, "reward")  # stored as float32: back to each leaf's dtype
    state = jax.tree_util.tree_unflatten(treedef, [jnp.asarray(checked[k], want[k].dtype) for k in sorted(want)])
    needed = tuple(metadata["reads"])

    def apply(state_, stats_, obs, action, next_obs=None, terminated=None, truncated=None, log_prob=None):
        given = dict(next_obs=next_obs, terminated=terminated, truncated=truncated, log_prob=log_prob)
        missing = [k for k in OPTIONAL_INPUTS if k in needed and given[k] is None]
        if missing:
            raise ValueError(f"{path}: the reward of {algo} reads {', '.join(missing)}; pass "
                             + ", ".join(f"{k}=" for k in missing))
        norm = lambda x: None if x is None else normalization.normalize(stats_, x)
        batch = _batch(sample, norm(obs), action, **{**given, "next_obs": norm(next_obs)})
        return estimator.reward(state_, batch)

    def reward(obs, action, **inputs):
        return apply(state, stats, obs, action, **inputs)

    def potential(obs):
        zero_actions = jnp.zeros(obs.shape[:-1] + (int(metadata["action_size"]),), obs.dtype)
        return estimator.potential(state, _batch(sample, normalization.normalize(stats, obs), zero_actions))

    has_potential = metadata.get("potential", False) and estimator.potential is not None
    return LearnedReward("method", reward, potential if has_potential else None, apply, state, stats, metadata)


def with_learned_reward(env, reward: Callable):
    """`env` with its reward replaced by reward(obs [1, o], action [1, d]) -> [1] (e.g. a
    `LearnedReward.reward`) of the step's state and action; the env's own reward stays in
    `metrics["true_reward"]`. Training on it re-optimises a frozen reward;
    evaluate in `env` itself for the true return."""
    class LearnedRewardEnv(Wrapper):
        def step(self, state, action):
            ns = self.env.step(state, action)
            r = reward(state.obs[None], action[None])[0]
            return ns.replace(reward=r, metrics={**ns.metrics, "true_reward": ns.reward})

        def reset(self, rng):
            s = self.env.reset(rng)
            return s.replace(metrics={**s.metrics, "true_reward": jnp.zeros_like(s.reward)})

    return LearnedRewardEnv(env)
