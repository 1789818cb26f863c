"""Learned rewards as small, versioned .npz files (`reward.npz` in every run directory), and their
loader, which gives them back as pure functions of raw observations and actions.

    reward = cairl_jax.load_reward("runs/cairl-hopper-s0/reward.npz")
    r = jax.jit(reward.reward)(obs, action)     # [B, o], [B, d] -> [B]
    h = reward.potential(obs)                   # [B] (CAIRL and AIRL; None for GAIL and FAIRL)

What `reward` is depends on the file's `kind`:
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

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

from cairl_jax import normalization, npz_io

FORMAT_VERSION = 1
KINDS = ("cairl", "airl", "gail", "fairl")
REQUIRED_METADATA = ("kind", "algo", "env", "env_params", "hidden", "softplus", "absorbing", "gamma",
                     "observation_size", "action_size")

# The registered algos whose estimator has a reusable reward: algo -> (kind, softplus, absorbing,
# where its reward network's params sit in the estimator state).
_ALGO_REWARDS = {
    "cairl": ("cairl", False, False, lambda s: s[1].params),  # chain(("state", ...), ("reward", ...))
    "cairl_softplus": ("cairl", True, False, lambda s: s[1].params),
    "cairl_nokl": ("cairl", False, False, lambda s: s[1].params),
    "airl": ("airl", False, False, lambda s: s.params),
    "airl_softplus": ("airl", True, False, lambda s: s.params),
    "airl_absorb": ("airl", False, True, lambda s: s.params),
    "gail": ("gail", False, False, lambda s: s.params),
    "fairl": ("fairl", False, False, lambda s: s.params),
}
ALGOS_WITH_REWARD = tuple(_ALGO_REWARDS)


def save_reward(path, algo: str, estimator_state, obs_stats: normalization.RunningStats, metadata: dict) -> None:
    """Writes the learned reward of a registered `algo`'s `estimator_state` (one seed's) to `path`.

    metadata must hold env, env_params, hidden, gamma, observation_size and action_size; kind,
    algo, softplus and absorbing are filled in from `algo`.
    """
    if algo not in _ALGO_REWARDS:
        raise ValueError(f"save_reward: algo {algo!r} has no reward to save; those that do: {', '.join(_ALGO_REWARDS)}")
    kind, softplus, absorbing, params_of = _ALGO_REWARDS[algo]
    metadata = {**metadata, "kind": kind, "algo": algo, "softplus": softplus, "absorbing": absorbing}
    npz_io.check_metadata(metadata, REQUIRED_METADATA, "save_reward")
    npz_io.write(path, FORMAT_VERSION, metadata, npz_io.obs_stats_fields(obs_stats), params_of(estimator_state))


class LearnedReward(NamedTuple):
    """A reward file as pure, batched, jittable functions of *raw* observations (normalised inside).

    reward(obs [B, o], action [B, d]) -> [B]   (what it is: see the module docstring, by `kind`)
    potential(obs [B, o]) -> [B], or None where the method has no potential (gail, fairl).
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
    from cairl_jax.estimators.airl import ShapedRewardNet
    from cairl_jax.estimators.rewards import fairl_reward, gail_reward
    from cairl_jax.networks import scalar_mlp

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
    """The reward file at `path`, validated, as functions. Raises ValueError naming the file and field."""
    fields, flat, metadata = npz_io.read(path, "reward", FORMAT_VERSION, npz_io.OBS_STATS_FIELDS, REQUIRED_METADATA)
    if metadata["kind"] not in KINDS:
        raise ValueError(f"{path}: field 'metadata' has kind {metadata['kind']!r}; valid: {', '.join(KINDS)}")
    obs_size, action_size = int(metadata["observation_size"]), int(metadata["action_size"])
    stats = normalization.RunningStats(*(jnp.asarray(x) for x in npz_io.obs_stats_from_fields(path, fields, obs_size)))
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

def with_learned_reward(env, reward: Callable):
    """`env` with its reward replaced by reward(obs [1, o], action [1, d]) -> [1] (e.g. a
    `LearnedReward.reward`) of the step's state and action; the env's own reward stays in
    `metrics["true_reward"]`. Training on it re-optimises a frozen reward (experiments.reoptimize);
    evaluate in `env` itself for the true return."""
    from envs_mjx.base import Wrapper

    class LearnedRewardEnv(Wrapper):
        def step(self, state, action):
            ns = self.env.step(state, action)
            r = reward(state.obs[None], action[None])[0]
            return ns.replace(reward=r, metrics={**ns.metrics, "true_reward": ns.reward})

        def reset(self, rng):
            s = self.env.reset(rng)
            return s.replace(metrics={**s.metrics, "true_reward": jnp.zeros_like(s.reward)})

    return LearnedRewardEnv(env)
