"""Versioned .npz files of network parameters, shared by policy files and reward files.

A file holds `format_version`, a JSON `metadata` string, named fixed arrays (e.g. the observation
normaliser) and the parameters, flattened to one array per leaf under "param/<path>". Reading
validates all of it and names the file and the field in every error.
"""
from __future__ import annotations

import json
import os
import zipfile

import jax
import numpy as np
from flax import traverse_util

from cairl_jax.normalization import RunningStats

PARAM_PREFIX = "param/"
# The observation normaliser the networks were trained behind (cairl_jax.normalization.RunningStats).
OBS_STATS_FIELDS = ("obs_mean", "obs_var", "obs_count")


def obs_stats_fields(stats) -> dict:
    """A RunningStats as the file's fixed fields."""
    stats = jax.device_get(stats)
    return {"obs_mean": np.asarray(stats.mean, np.float32), "obs_var": np.asarray(stats.var, np.float32),
            "obs_count": np.asarray(stats.count, np.int32)}


def obs_stats_from_fields(path, fields: dict, observation_size: int):
    """The fields read back as a RunningStats, after checking their shapes against `observation_size`."""
    for k in ("obs_mean", "obs_var"):
        if fields[k].shape != (observation_size,):
            raise ValueError(f"{path}: field {k!r} has shape {fields[k].shape}, expected ({observation_size},)")
    return RunningStats(fields["obs_mean"], fields["obs_var"], fields["obs_count"])


def check_metadata(metadata: dict, required: tuple, who: str) -> None:
    """ValueError naming `who` (e.g. "save_policy") and the keys of `required` that `metadata` lacks."""
    missing = [k for k in required if k not in metadata]
    if missing:
        raise ValueError(f"{who}: metadata lacks {', '.join(missing)}")


def write(path, format_version: int, metadata: dict, fields: dict, params) -> None:
    """Writes `fields` (name -> array), `params` (a nested dict) and `metadata` to `path`, atomically."""
    flat = traverse_util.flatten_dict(jax.device_get(params), sep="/")
    arrays = {PARAM_PREFIX + k: np.asarray(v, np.float32) for k, v in flat.items()}
    tmp = f"{path}.tmp.npz"
    try:
        with open(tmp, "wb") as f:
            np.savez(f, format_version=np.int64(format_version), metadata=np.str_(json.dumps(metadata)),
                     **{k: np.asarray(jax.device_get(v)) for k, v in fields.items()}, **arrays)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def open_npz(path, what: str):
    """np.load of the .npz file `path` (no pickles); ValueError naming the file, and saying what it is
    instead, where it is missing or no .npz (an .npz is a zip archive). what: the kind of file in messages."""
    name = os.fspath(path)
    if not os.path.isfile(name):
        raise ValueError(f"{name}: no such {what} file")
    if not zipfile.is_zipfile(name):
        with open(name, "rb") as f:
            head = f.read(512)
        kind = "an empty file" if not head else (
            "a text file" if all(32 <= b < 127 or b in b"\t\r\n" for b in head) else "not a zip archive")
        raise ValueError(f"{name}: not a {what} .npz file ({kind}; an .npz is a zip archive of arrays)")
    try:
        return np.load(name, allow_pickle=False)
    except Exception as e:  # a zip without arrays, truncated
        raise ValueError(f"{name}: not a {what} .npz file ({e})") from None


def read(path, what: str, format_version: int, fields: tuple, required_metadata: tuple):
    """-> (fields dict of numpy arrays, flat params {path: array}, metadata dict).

    what: the kind of file in messages ("policy", "reward"). Raises ValueError naming the file and field.
    """
    name = os.fspath(path)
    data = open_npz(name, what)
    fixed = ("format_version", "metadata") + tuple(fields)
    with data:
        for k in fixed:
            if k not in data.files:
                raise ValueError(f"{name}: missing field {k!r}")
        version = int(data["format_version"])
        if version != format_version:
            raise ValueError(f"{name}: field 'format_version' is {version}, expected {format_version}")
        try:
            metadata = json.loads(str(data["metadata"]))
        except ValueError as e:
            raise ValueError(f"{name}: field 'metadata' is not JSON ({e})") from None
        if not isinstance(metadata, dict):
            raise ValueError(f"{name}: field 'metadata' is not a JSON object")
        missing = [k for k in required_metadata if k not in metadata]
        if missing:
            raise ValueError(f"{name}: field 'metadata' lacks {', '.join(missing)}")
        extra = [k for k in data.files if k not in fixed and not k.startswith(PARAM_PREFIX)]
        if extra:
            raise ValueError(f"{name}: unexpected field(s) {', '.join(extra)}")
        flat = {k[len(PARAM_PREFIX):]: data[k] for k in data.files if k.startswith(PARAM_PREFIX)}
        values = {k: data[k] for k in fields}
    if not flat:
        raise ValueError(f"{name}: no {what} parameters (fields '{PARAM_PREFIX}...')")
    for k, v in {**{PARAM_PREFIX + k: v for k, v in flat.items()}, **values}.items():
        if np.issubdtype(v.dtype, np.floating) and not np.all(np.isfinite(v)):
            raise ValueError(f"{name}: field {k!r} has non-finite values")
    return values, flat, metadata


def check_params(name, flat: dict, template, what: str) -> dict:
    """flat params -> nested dict, after checking every leaf's path and shape against `template`'s."""
    if template is not None:
        want = {k: np.shape(v) for k, v in traverse_util.flatten_dict(jax.device_get(template), sep="/").items()}
        got = {k: v.shape for k, v in flat.items()}
        if want != got:
            diff = sorted(set(want.items()) ^ set(got.items()))
            raise ValueError(f"{os.fspath(name)}: {what} parameters do not match the expected network; first "
                             f"difference {PARAM_PREFIX}{diff[0][0]} {diff[0][1]}")
    return traverse_util.unflatten_dict(flat, sep="/")
