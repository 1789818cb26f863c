"""What runs write: strict JSON (no NaN or Infinity), files replaced atomically, the names of a run
directory's per-seed policy and reward files, and its metrics (metrics.jsonl: a row per iteration and seed)."""
from __future__ import annotations

import csv
import dataclasses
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


def truncate_jsonl(path, last_iteration) -> float:
    """Drops the rows of a run's JSON-lines file (metrics.jsonl, evals.jsonl) after `last_iteration` (written
    after the checkpoint the run resumes from);
    returns the wall_s of the last row kept (0 if none), where the resumed run's clock goes on."""
    lines = []
    if os.path.exists(path):
        with open(path) as f:
            lines = [line for line in f if line.strip() and json.loads(line)["iteration"] <= last_iteration]
    write_atomic(path, "".join(lines))
    return float(json.loads(lines[-1]).get("wall_s") or 0.0) if lines else 0.0


def read_jsonl(path) -> list:
    """The rows of a JSON-lines file; [] where there is none."""
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def read_metrics(path):
    """metrics.jsonl -> {name: [S, iterations] float array} (NaN where a value was not finite)."""
    with open(path) as f:
        rows = [json.loads(line) for line in f if line.strip()]
    names = sorted(k for k in rows[0] if k not in ("iteration", "seed")) if rows else []
    seeds = max(r["seed"] for r in rows) + 1 if rows else 0
    iters = max(r["iteration"] for r in rows) if rows else 0
    history = {k: np.full((seeds, iters), np.nan, np.float32) for k in names}
    for r in rows:
        for k in names:
            if r[k] is not None:
                history[k][r["seed"], r["iteration"] - 1] = r[k]
    return history


def write_metrics_csv(path, history):
    """history ({name: [S, iterations]}, as `read_metrics` gives it) -> a CSV of one row per iteration and
    seed, written atomically: iteration, seed, then the names in order."""
    names = sorted(history)
    seeds, iters = next(iter(history.values())).shape[:2]
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["iteration", "seed", *names])
        for i in range(iters):
            for s in range(seeds):
                w.writerow([i + 1, s, *(f"{float(history[k][s, i]):.6g}" for k in names)])
    os.replace(tmp, path)


def config_dict(config, hparams) -> dict:
    """config.json's "config" (a Config as a dict) and "hparams" (None for a NaN, e.g. task_param: the env
    as built, so that the file is standard JSON)."""
    return {"config": dataclasses.asdict(config),
            "hparams": {k: None if v is None else finite_or_none(v) for k, v in hparams._asdict().items()}}
