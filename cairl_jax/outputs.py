"""What runs write: strict JSON (no NaN or Infinity), files replaced atomically, and the names of a
run directory's per-seed policy and reward files."""
from __future__ import annotations

import json
import math
import os

import numpy as np


def artifact_name(kind: str, seed_index, seeds: int) -> str:
    """File name of a run's `kind` ("policy" or "reward") artifact for one seed: `policy.npz` in a
    one-seed run, `policy_seed<i>.npz` in a run of several seeds (seed_index "<i>" gives that pattern)."""
    return f"{kind}.npz" if seeds == 1 else f"{kind}_seed{seed_index}.npz"


def run_artifacts(run_dir: str, kind: str) -> list:
    """Paths of a finished run directory's `kind` artifacts, one per seed (from its config.json).
    Raises ValueError naming the directory or file when it is not a run or a file is missing."""
    path = os.path.join(run_dir, "config.json")
    if not os.path.isfile(path):
        raise ValueError(f"{run_dir}: not a run directory (no config.json)")
    with open(path) as f:
        seeds = int(json.load(f).get("seeds", 1))
    paths = [os.path.join(run_dir, artifact_name(kind, i, seeds)) for i in range(seeds)]
    missing = [p for p in paths if not os.path.isfile(p)]
    if missing:
        raise ValueError(f"{missing[0]}: no such file; runs write it since artifacts were added "
                         f"(a bc run has no reward file)")
    return paths


def write_atomic(path: str, text: str) -> None:
    """Write `text` to `path` through a temporary file and a rename, so a reader never sees half a file."""
    tmp = f"{path}.{os.getpid()}.tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def strict_json(obj):
    """`obj` with every NaN / Infinity (Python or numpy float) replaced by None, numpy scalars and
    arrays by Python values: what strict JSON parsers accept (null marks a value that was not finite)."""
    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict_json(obj.tolist())
    if isinstance(obj, (float, np.floating)):
        return finite_or_none(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(path: str, obj) -> None:
    """`obj` as strict JSON (`strict_json`: no NaN or Infinity), written atomically."""
    write_atomic(path, json.dumps(strict_json(obj), indent=2, allow_nan=False))


def finite_or_none(x):
    x = float(x)
    return x if math.isfinite(x) else None
