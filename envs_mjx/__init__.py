"""Environment registry: `make(name, **params)` builds a time-limited task by name.

The MuJoCo tasks take `physics`, one of `PHYSICS_PRESETS`: "fast" (brax's MJX models and settings,
the default) or "standard" (Gymnasium v4's model files, as far as MJX allows; needs gymnasium).

To add a task, add an entry `name: (factory, default episode length, description)` to
`_REGISTRY`; keyword arguments of the factory become valid `make` params automatically.
"""
from __future__ import annotations

import inspect
import types

from envs_mjx.base import Env, State, TimeLimit, Wrapper
from envs_mjx import multigoal as _multigoal

# Default time limit of the MuJoCo tasks (Gym v3); equals envs_mjx.locomotion.EPISODE_LENGTH.
_LOCOMOTION_EPISODE_LENGTH = 1000
# multigoal_ant's (our choice); equals envs_mjx.locomotion.MULTIGOAL_ANT_EPISODE_LENGTH.
_MULTIGOAL_ANT_EPISODE_LENGTH = 500


def _locomotion(name: str, **params) -> Env:
    # Imported on first use: mujoco / mujoco-mjx are the optional `mjx` extra.
    from envs_mjx import locomotion

    return locomotion.FACTORIES[name](**params)


# The MuJoCo factories, with their keyword arguments spelled out so that `make` can check params
# without importing mujoco (a test checks they match envs_mjx.locomotion's signatures).
def _hopper(physics: str = "fast") -> Env:
    return _locomotion("hopper", physics=physics)


def _walker2d(physics: str = "fast") -> Env:
    return _locomotion("walker2d", physics=physics)


def _halfcheetah(physics: str = "fast") -> Env:
    return _locomotion("halfcheetah", physics=physics)


def _ant(physics: str = "fast") -> Env:
    return _locomotion("ant", physics=physics)


def _slope_hopper(theta: float = 5.0, physics: str = "fast") -> Env:
    return _locomotion("slope_hopper", theta=theta, physics=physics)


def _slope_walker2d(theta: float = 5.0, physics: str = "fast") -> Env:
    return _locomotion("slope_walker2d", theta=theta, physics=physics)


def _crippled_ant(k: float = 0.5, physics: str = "fast") -> Env:
    return _locomotion("crippled_ant", k=k, physics=physics)


def _humanoid(physics: str = "fast") -> Env:
    return _locomotion("humanoid", physics=physics)


def _multigoal_ant(goal: int = -1, observation: str = "paper", physics: str = "fast") -> Env:
    return _locomotion("multigoal_ant", goal=goal, observation=observation, physics=physics)


# name -> (factory, default episode length, description); read-only.
_REGISTRY = types.MappingProxyType(
    {
        "multigoal": (
            _multigoal.multigoal,
            _multigoal.EPISODE_LENGTH["multigoal"],
            "2-D point mass, 4 goals at distance 6 (CAIRL App. C.1)",
        ),
        "multigoal_asym": (
            _multigoal.multigoal_asym,
            _multigoal.EPISODE_LENGTH["multigoal_asym"],
            "2-D point mass, 5x bigger, east goal further at (60, 0) (CAIRL App. C.1)",
        ),
        "hopper": (_hopper, _LOCOMOTION_EPISODE_LENGTH, "MJX Hopper (Gym v3 obs/reward/termination), obs 11, act 3"),
        "walker2d": (_walker2d, _LOCOMOTION_EPISODE_LENGTH, "MJX Walker2d (Gym v3), obs 17, act 6"),
        "halfcheetah": (_halfcheetah, _LOCOMOTION_EPISODE_LENGTH, "MJX HalfCheetah (Gym v3, no termination), obs 17, act 6"),
        "ant": (_ant, _LOCOMOTION_EPISODE_LENGTH, "MJX Ant (Gym v3 without contact forces), obs 27, act 8"),
        "slope_hopper": (
            _slope_hopper,
            _LOCOMOTION_EPISODE_LENGTH,
            "MJX Hopper on a floor tilted uphill along +x by theta in [1, 15] degrees; reward = x velocity",
        ),
        "slope_walker2d": (
            _slope_walker2d,
            _LOCOMOTION_EPISODE_LENGTH,
            "MJX Walker2d on a floor tilted uphill along +x by theta in [1, 15] degrees; reward = x velocity",
        ),
        "crippled_ant": (
            _crippled_ant,
            _LOCOMOTION_EPISODE_LENGTH,
            "MJX Ant, front legs' shins halved, their joint and ctrl ranges scaled by k; reward = x velocity",
        ),
        "humanoid": (
            _humanoid,
            _LOCOMOTION_EPISODE_LENGTH,
            "MJX Humanoid (Gym v3 reward: COM x velocity; obs qpos[2:], qvel only), obs 45, act 17",
        ),
        "multigoal_ant": (
            _multigoal_ant,
            _MULTIGOAL_ANT_EPISODE_LENGTH,
            "MJX Ant, 4 goals at (+-30, 0), (0, +-30), obs torso xy + joint angles (10), ends at a goal; "
            "reward: speed to the nearest goal, or to goal `goal` in 0..3 (a uni-modal expert's task)",
        ),
    }
)

ENV_NAMES = tuple(_REGISTRY)
# The physics presets of the MuJoCo tasks (envs_mjx.locomotion.PHYSICS describes them).
PHYSICS_PRESETS = ("fast", "standard")


def has_physics(name: str) -> bool:
    """Whether task `name` takes a `physics` preset (the MuJoCo tasks)."""
    return "physics" in params(name)


def physics_params(name: str, physics: str | None) -> dict:
    """The `make` params that select preset `physics` for task `name`: {} for None or a task without presets."""
    return {"physics": physics} if physics is not None and has_physics(name) else {}


def _entry(name: str):
    if name not in _REGISTRY:
        raise ValueError(f"unknown env {name!r}; valid names: {', '.join(ENV_NAMES)}")
    return _REGISTRY[name]


def episode_length(name: str) -> int:
    """The default time limit of task `name`."""
    return _entry(name)[1]


def describe(name: str) -> str:
    """One-line description of task `name`."""
    return _entry(name)[2]


def params(name: str) -> dict:
    """The parameters `make(name, ...)` accepts, with their defaults (episode_length included)."""
    factory, default_length, _ = _entry(name)
    sig = inspect.signature(factory).parameters
    return {"episode_length": default_length, **{k: v.default for k, v in sig.items()}}


def make(name: str, **params) -> Env:
    """`TimeLimit(factory(**factory_params), episode_length)` for task `name`.

    params: `episode_length` (overrides the default) and any keyword argument of the factory.
    Raises ValueError for an unknown name or param.
    """
    factory, default_length, _ = _entry(name)
    factory_params = tuple(inspect.signature(factory).parameters)
    valid = ("episode_length",) + factory_params
    unknown = sorted(set(params) - set(valid))
    if unknown:
        raise ValueError(f"unknown params {unknown} for env {name!r}; valid params: {', '.join(valid)}")
    if "physics" in params and params["physics"] not in PHYSICS_PRESETS:
        raise ValueError(f"unknown physics preset {params['physics']!r} for env {name!r}; "
                         f"valid presets: {', '.join(PHYSICS_PRESETS)}")
    length = params.pop("episode_length", default_length)
    return TimeLimit(factory(**params), length)


__all__ = ["ENV_NAMES", "PHYSICS_PRESETS", "Env", "State", "TimeLimit", "Wrapper", "describe", "episode_length", "has_physics", "make", "params", "physics_params"]
