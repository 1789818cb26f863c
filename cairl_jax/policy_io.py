"""Trained policies as small, versioned .npz files (the shipped experts in `experts/`).

A file holds the policy parameters (flattened, one array per leaf, keys "param/<path>"), the
observation normaliser (`obs_mean`, `obs_var`, `obs_count`), `format_version` and a JSON
`metadata` string (env name and params, policy kind, hidden sizes, obs/action sizes, evaluated
return, and how it was made). `load_policy` validates all of it and names the file and field.
"""
from __future__ import annotations

import json
import os

import jax
import numpy as np
from flax import traverse_util

from cairl_jax import normalization

FORMAT_VERSION = 1
_PREFIX = "param/"
_FIXED = ("format_version", "metadata", "obs_mean", "obs_var", "obs_count")
REQUIRED_METADATA = ("env", "env_params", "policy", "hidden", "observation_size", "action_size")


def save_policy(path, params, obs_stats: normalization.RunningStats, metadata: dict) -> None:
    """Writes `params` (a nested dict, e.g. `Policy.init`'s) and `obs_stats` to `path`, atomically."""
    missing = [k for k in REQUIRED_METADATA if k not in metadata]
    if missing:
        raise ValueError(f"save_policy: metadata lacks {', '.join(missing)}")
    flat = traverse_util.flatten_dict(jax.device_get(params), sep="/")
    arrays = {_PREFIX + k: np.asarray(v, np.float32) for k, v in flat.items()}
    stats = jax.device_get(obs_stats)
    tmp = f"{path}.tmp.npz"
    with open(tmp, "wb") as f:
        np.savez(f, format_version=np.int64(FORMAT_VERSION), metadata=np.str_(json.dumps(metadata)),
                 obs_mean=np.asarray(stats.mean, np.float32), obs_var=np.asarray(stats.var, np.float32),
                 obs_count=np.asarray(stats.count, np.int32), **arrays)
    os.replace(tmp, path)


def load_policy(path, template_params=None):
    """-> (params nested dict of numpy arrays, RunningStats, metadata dict).

    template_params (optional): params of the expected policy (e.g. `policy.init(key, obs_size)`);
    every leaf's path and shape must match. Raises ValueError naming the file and field.
    """
    name = os.fspath(path)
    if not os.path.isfile(name):
        raise ValueError(f"{name}: no such policy file")
    try:
        data = np.load(name, allow_pickle=False)
    except Exception as e:  # not a zip / not an npz
        raise ValueError(f"{name}: not a policy .npz file ({e})") from None
    with data:
        for k in _FIXED:
            if k not in data.files:
                raise ValueError(f"{name}: missing field {k!r}")
        version = int(data["format_version"])
        if version != FORMAT_VERSION:
            raise ValueError(f"{name}: field 'format_version' is {version}, expected {FORMAT_VERSION}")
        try:
            metadata = json.loads(str(data["metadata"]))
        except ValueError as e:
            raise ValueError(f"{name}: field 'metadata' is not JSON ({e})") from None
        missing = [k for k in REQUIRED_METADATA if k not in metadata]
        if missing:
            raise ValueError(f"{name}: field 'metadata' lacks {', '.join(missing)}")
        flat = {k[len(_PREFIX):]: data[k] for k in data.files if k.startswith(_PREFIX)}
        extra = [k for k in data.files if k not in _FIXED and not k.startswith(_PREFIX)]
        if extra:
            raise ValueError(f"{name}: unexpected field(s) {', '.join(extra)}")
        stats = normalization.RunningStats(data["obs_mean"], data["obs_var"], data["obs_count"])
    if not flat:
        raise ValueError(f"{name}: no policy parameters (fields 'param/...')")
    for k, v in {**{_PREFIX + k: v for k, v in flat.items()}, "obs_mean": stats.mean, "obs_var": stats.var}.items():
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name}: field {k!r} has non-finite values")
    size = int(metadata["observation_size"])
    for k in ("obs_mean", "obs_var"):
        if getattr(stats, k[4:]).shape != (size,):
            raise ValueError(f"{name}: field {k!r} has shape {getattr(stats, k[4:]).shape}, expected ({size},)")
    params = traverse_util.unflatten_dict(flat, sep="/")
    if template_params is not None:
        want = {k: np.shape(v) for k, v in traverse_util.flatten_dict(jax.device_get(template_params), sep="/").items()}
        got = {k: v.shape for k, v in flat.items()}
        if want != got:
            diff = sorted(set(want.items()) ^ set(got.items()))
            raise ValueError(f"{name}: policy parameters do not match the expected network; first difference "
                             f"{_PREFIX}{diff[0][0]} {diff[0][1]}")
    return params, stats, metadata
