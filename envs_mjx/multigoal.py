"""The 2-D point-mass multi-goal tasks of the CAIRL paper (App. C.1), and their expert.

A point starts near the origin and moves by a clipped action `a in [-1, 1]^2` per step. The
ground-truth reward is the change of a Gaussian-mixture "energy" with one bump per goal,
`r_t = GMM(x_{t+1}) - GMM(x_t)`, `GMM(x) = sum_g exp(-||x - g||^2 / (2 sigma^2))`. The episode
terminates (a true termination, `done = 1`) once the point is within `goal_radius` of a goal.

The expert is multi-modal: each episode draws one goal uniformly (`expert_goal`) and then
steers to it with a noisy, goal-directed policy (`expert_action`).
"""
from __future__ import annotations

import types
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from envs_mjx.base import Env, GoalSet, State, goal_reached

# Default time limits. The paper gives none; these are our choice, >= 5x the expert's longest
# episode (measured over 1000 expert episodes: multigoal 7.6 +- 1.1 steps, max 13;
# multigoal_asym 45 +- 16 steps, max 76, the east goal taking ~70).
EPISODE_LENGTH = types.MappingProxyType({"multigoal": 100, "multigoal_asym": 400})

# Index of the east goal, (6, 0) or (60, 0), in the factories' goal order (E, W, N, S).
EAST_GOAL_INDEX = 0
NUM_GOALS = 4  # goals of both factories


class MultiGoal(GoalSet, Env):
    """Point mass on the plane with several absorbing goals.

    State: `pipeline_state` and `obs` are the position [2] float32. `metrics["goal_index"]` is
    the (float) index of the goal reached on the last step, -1.0 if none.

    Args:
      goals: sequence of (x, y) goal positions, G >= 1.
      goal_radius: an episode terminates when the new position is within this distance of a goal.
      init_std: the start position is drawn from N(0, init_std^2 I).
      reward_sigma: width of each Gaussian bump of the reward's GMM energy.
      bounds: ((x_min, x_max), (y_min, y_max)); positions are clipped to this box, as in the
        multi-goal task of Haarnoja et al. (2017) that the paper's one follows. Without walls a
        policy can wander arbitrarily far, where value functions only extrapolate.
    """

    def __init__(
        self,
        goals: Sequence[Sequence[float]],
        goal_radius: float = 0.5,
        init_std: float = 0.1,
        reward_sigma: float = 1.0,
        bounds: Sequence[Sequence[float]] = ((-7.0, 7.0), (-7.0, 7.0)),
    ):
        self._init_goals(goals, goal_radius)
        if reward_sigma <= 0 or init_std < 0:
            raise ValueError(f"need reward_sigma > 0, init_std >= 0; got {reward_sigma=}, {init_std=}")
        self.init_std = float(init_std)
        self.reward_sigma = float(reward_sigma)
        bounds_np = np.asarray(bounds, dtype=np.float32)
        if bounds_np.shape != (2, 2) or np.any(bounds_np[:, 0] >= bounds_np[:, 1]):
            raise ValueError(f"bounds must be ((x_min, x_max), (y_min, y_max)) with min < max, got {bounds}")
        self._low, self._high = bounds_np[:, 0].copy(), bounds_np[:, 1].copy()

    @property
    def observation_size(self) -> int:
        return 2

    @property
    def action_size(self) -> int:
        return 2

    def energy(self, xy: jax.Array) -> jax.Array:
        """GMM(x) = sum_g exp(-||x - g||^2 / (2 sigma^2)); xy [..., 2] -> [...]."""
        xy = jnp.asarray(xy, jnp.float32)
        d2 = jnp.sum((xy[..., None, :] - self.goals) ** 2, axis=-1)  # [..., G]
        return jnp.sum(jnp.exp(-d2 / (2.0 * self.reward_sigma**2)), axis=-1)

    def reset(self, rng: jax.Array) -> State:
        """rng: a PRNG key -> State at a position ~ N(0, init_std^2 I)."""
        rng, key = jax.random.split(rng)
        pos = self.init_std * jax.random.normal(key, (2,), jnp.float32)
        return State(
            pipeline_state=pos,
            obs=pos,
            reward=jnp.zeros((), jnp.float32),
            done=jnp.zeros((), jnp.float32),
            metrics={"goal_index": jnp.full((), -1.0, jnp.float32)},
            info={"rng": rng},
        )

    def step(self, state: State, action: jax.Array) -> State:
        """action [2] (clipped to [-1, 1]) -> State after `position += action`."""
        pos = state.pipeline_state
        action = jnp.clip(jnp.asarray(action, jnp.float32), -1.0, 1.0)
        new_pos = jnp.clip(pos + action, self._low, self._high)
        reward = self.energy(new_pos) - self.energy(pos)
        dist = jnp.linalg.norm(new_pos - self.goals, axis=-1)  # [G]
        reached, goal_index = goal_reached(dist, self.goal_radius)
        return state.replace(
            pipeline_state=new_pos,
            obs=new_pos,
            reward=reward.astype(jnp.float32),
            done=reached.astype(jnp.float32),
            metrics=dict(state.metrics, goal_index=goal_index.astype(jnp.float32)),
        )


# Far enough that no policy meets them within a time limit: "no walls" as a box.
_UNBOUNDED = ((-1e6, 1e6), (-1e6, 1e6))


def multigoal(goal_radius: float = 0.5, walls: bool = True) -> MultiGoal:
    """Four goals at distance 6: east (6,0), west (-6,0), north (0,6), south (0,-6), in the box
    [-7, 7]^2 (walls=False: an unbounded plane). The paper gives neither walls nor a goal radius."""
    return MultiGoal(goals=((6.0, 0.0), (-6.0, 0.0), (0.0, 6.0), (0.0, -6.0)), goal_radius=goal_radius,
                     reward_sigma=1.0, bounds=((-7.0, 7.0), (-7.0, 7.0)) if walls else _UNBOUNDED)


def multigoal_asym(goal_radius: float = 0.5, walls: bool = True) -> MultiGoal:
    """The paper's 5x-bigger task with the east goal further: (60,0), (-30,0), (0,30), (0,-30), in
    the box [-35, 65] x [-35, 35] (walls=False: an unbounded plane)."""
    return MultiGoal(
        goals=((60.0, 0.0), (-30.0, 0.0), (0.0, 30.0), (0.0, -30.0)), goal_radius=goal_radius, reward_sigma=5.0,
        bounds=((-35.0, 65.0), (-35.0, 35.0)) if walls else _UNBOUNDED,
    )


def energy(env: Env, xy: jax.Array) -> jax.Array:
    """The reward's GMM energy of `env` (a MultiGoal, possibly wrapped) on a grid: [..., 2] -> [...]."""
    return env.unwrapped.energy(xy)


def expert_goal(key: jax.Array, num_goals: int) -> jax.Array:
    """A goal index [] int32 drawn uniformly from {0, ..., num_goals - 1}."""
    return jax.random.randint(key, (), 0, num_goals, dtype=jnp.int32)


EXPERT_GAIN, EXPERT_NOISE = 1.5, 0.5  # the scripted expert's pre-tanh action: GAIN u + NOISE eps


def _towards(goals, obs):
    """Unit vectors from obs [..., 2] to each goal [G, 2] -> [..., G, 2] (0-safe)."""
    delta = goals - obs[..., None, :]
    return delta / jnp.maximum(jnp.linalg.norm(delta, axis=-1, keepdims=True), 1e-6)


def expert_action(env: Env, key: jax.Array, obs: jax.Array, goal_index: jax.Array) -> jax.Array:
    """The stochastic goal-directed expert: obs [2], goal_index [] int -> action [2] in (-1, 1).

    u = (g - x) / max(||g - x||, 1e-6); action = tanh(1.5 u + 0.5 eps), eps ~ N(0, I).
    """
    u = _towards(env.unwrapped.goals[goal_index][None], obs)[0]
    return jnp.tanh(EXPERT_GAIN * u + EXPERT_NOISE * jax.random.normal(key, (2,), jnp.float32))


def expert_log_density(env: Env, obs: jax.Array, action: jax.Array, log_goal_posterior: jax.Array) -> jax.Array:
    """log pi_E(a|s) of the scripted expert, a mixture over the goal it is heading for:

        pi_E(a|s) = sum_g p(g|s) N(atanh a; 1.5 u_g(s), 0.25 I) / prod_i (1 - a_i^2)

    obs [B, 2], action [B, 2] (clipped 1e-6 inside the box), log_goal_posterior [B, G] -> [B].
    """
    a = jnp.clip(action, -1 + 1e-6, 1 - 1e-6)
    z = jnp.arctanh(a)[:, None, :]
    mean = EXPERT_GAIN * _towards(env.unwrapped.goals, obs)  # [B, G, 2]
    var = EXPERT_NOISE ** 2
    log_n = jnp.sum(-((z - mean) ** 2) / (2 * var) - 0.5 * jnp.log(2 * jnp.pi * var), axis=-1)  # [B, G]
    return jax.nn.logsumexp(log_goal_posterior + log_n, axis=1) - jnp.sum(jnp.log1p(-a ** 2), axis=-1)
