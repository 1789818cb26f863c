"""The environment interface shared by every task: brax's `Env` shape, as pure functions.

`reset(key) -> State` and `step(state, action) -> State` act on one environment; callers
`jax.vmap` them. `State.done` is 1.0 on a *true termination* only (goal reached, fell over);
a time-limit cut is reported separately in `State.info["truncation"]` by `TimeLimit`, so that
learners can bootstrap through truncations and not through terminations.
"""
from __future__ import annotations

import abc
from typing import Any

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np


@flax.struct.dataclass
class State:
    """One environment's state (brax's field names).

    pipeline_state: the physics state (for point tasks, the position).
    obs: [obs_size] observation after the last step.
    reward: [] ground-truth reward of the last step.
    done: [] 1.0 where the episode ended (termination or, after `TimeLimit`, truncation).
    metrics: dict of [] floats for logging.
    info: dict of per-env extras: "rng" (key), and after `TimeLimit`: "steps", "truncation".
    """

    pipeline_state: Any
    obs: jax.Array
    reward: jax.Array
    done: jax.Array
    metrics: dict = flax.struct.field(default_factory=dict)
    info: dict = flax.struct.field(default_factory=dict)


def goal_reached(distances: jax.Array, radius: float) -> tuple[jax.Array, jax.Array]:
    """distances [G] to each goal -> (reached [] bool, goal_index [] float32: the nearest goal's
    index where reached, -1.0 otherwise). Shared by the goal-reaching tasks."""
    reached = jnp.any(distances <= radius)
    return reached, jnp.where(reached, jnp.argmin(distances).astype(jnp.float32), -1.0)


class GoalSet:
    """Mixin for tasks that end at one of several 2-D goals: validates and stores them."""

    def _init_goals(self, goals, goal_radius: float) -> None:
        goals_np = np.asarray(goals, dtype=np.float32)
        if goals_np.ndim != 2 or goals_np.shape[0] < 1 or goals_np.shape[1] != 2:
            raise ValueError(f"goals must be a non-empty sequence of (x, y) pairs, got shape {goals_np.shape}")
        if not goal_radius > 0:
            raise ValueError(f"goal_radius must be > 0, got {goal_radius}")
        goals_np.setflags(write=False)
        self._goals = goals_np
        self.goal_radius = float(goal_radius)

    @property
    def goals(self) -> jax.Array:
        """[G, 2] float32 goal positions."""
        return jnp.asarray(self._goals)

    @property
    def num_goals(self) -> int:
        return int(self._goals.shape[0])


class Env(abc.ABC):
    """A single (unbatched) environment with brax's interface."""

    @abc.abstractmethod
    def reset(self, rng: jax.Array) -> State: ...

    @abc.abstractmethod
    def step(self, state: State, action: jax.Array) -> State: ...

    @property
    @abc.abstractmethod
    def observation_size(self) -> int: ...

    @property
    @abc.abstractmethod
    def action_size(self) -> int: ...

    @property
    def unwrapped(self) -> "Env":
        return self

    # The task parameter `with_task_param` sets ("theta" for slope_*, "k" for crippled_ant) and the
    # value the env was built with; None, None: the task has none.
    task_param_name = None
    task_param_value = None

    def with_task_param(self, value) -> "Env":
        """This env with its task parameter at `value`, a float32 scalar that may be traced (one per
        lane of a vmapped sweep), with no recompilation; NaN: the value it was built with. An env
        without a task parameter returns itself."""
        return self


class Wrapper(Env):
    def __init__(self, env: Env):
        self.env = env

    def reset(self, rng):
        return self.env.reset(rng)

    def step(self, state, action):
        return self.env.step(state, action)

    @property
    def observation_size(self):
        return self.env.observation_size

    @property
    def action_size(self):
        return self.env.action_size

    @property
    def unwrapped(self):
        return self.env.unwrapped

    @property
    def task_param_name(self):
        return self.env.task_param_name

    @property
    def task_param_value(self):
        return self.env.task_param_value

    def with_task_param(self, value) -> "Env":
        inner = self.env.with_task_param(value)
        if inner is self.env:
            return self
        wrapped = object.__new__(type(self))  # not copy.copy: __getattr__ would recurse on the bare copy
        wrapped.__dict__.update(self.__dict__, env=inner)
        return wrapped

    def __getattr__(self, name):
        return getattr(self.env, name)


class TimeLimit(Wrapper):
    """Ends episodes after `episode_length` steps, flagged as truncation, not termination.

    After a step: `done = terminated or truncated`, `info["truncation"] = 1.0` only where the
    limit cut an episode that had not terminated on that same step.
    """

    def __init__(self, env: Env, episode_length: int):
        super().__init__(env)
        if episode_length < 1:
            raise ValueError(f"episode_length must be >= 1, got {episode_length}")
        self.episode_length = int(episode_length)

    def reset(self, rng):
        state = self.env.reset(rng)
        info = dict(state.info, steps=jnp.zeros((), jnp.int32), truncation=jnp.zeros(()))
        return state.replace(info=info)

    def step(self, state, action):
        next_state = self.env.step(state, action)
        steps = state.info["steps"] + 1
        terminated = next_state.done
        truncation = jnp.where(terminated > 0, 0.0, (steps >= self.episode_length).astype(jnp.float32))
        done = jnp.maximum(terminated, truncation)
        info = dict(next_state.info, steps=steps, truncation=truncation)
        return next_state.replace(done=done, info=info)
