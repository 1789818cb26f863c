"""Environment registry: `make(name, **params)` builds a time-limited task by name.

To add a task, add an entry `name: (factory, default episode length, description)` to
`_REGISTRY`; keyword arguments of the factory become valid `make` params automatically.
"""
from __future__ import annotations

import inspect
import types

from envs_mjx.base import Env, State, TimeLimit, Wrapper
from envs_mjx import multigoal as _multigoal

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
    }
)

ENV_NAMES = tuple(_REGISTRY)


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
    length = params.pop("episode_length", default_length)
    return TimeLimit(factory(**params), length)


__all__ = ["ENV_NAMES", "Env", "State", "TimeLimit", "Wrapper", "describe", "episode_length", "make"]
