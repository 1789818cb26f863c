"""A finished grid run's values as run folders of their own.

A grid run (the command line's --grid FIELD=V1,V2) trains seeds x values lanes as one program; `split(run_dir)`
writes, per value, a folder that every reader of run folders takes as a plain run of `seeds` seeds at that
value: config.json with the value set (`demos`, or the hyperparameter) and `split_from`
naming the grid run; eval.json with the value's summary (the grid row), its seeds' scores and its own last
quarter; metrics.jsonl / metrics.csv and evals.jsonl with its lanes as seeds 0..S-1; the lanes' policy and
reward files. `train_seconds` stays the whole program's (its lanes trained together); `env_steps` is the
value's own. Each folder is written as `.<name>.partial` and renamed when complete.
"""
from __future__ import annotations

import json
import os
import shutil

from cairl_jax import evaluation, outputs

# The grid field whose lanes differ in their demo set (`demos.lane_transitions`), not in an HParams field.
DEMOS = "demos"
TASK_PARAMS = ("theta", "k")  # grids over the task's parameter: lanes in different envs


def _read_grid_run(run_dir: str) -> tuple:
    """(config.json, eval.json) of a finished grid run; ValueError naming the file otherwise."""
    found = []
    for name in ("config.json", "eval.json"):
        path = os.path.join(run_dir, name)
        if not os.path.isfile(path):
            raise ValueError(f"{path}: no such file (not a finished run directory)")
        with open(path) as f:
            found.append(json.load(f))
    config, ev = found
    if not ev.get("grid"):
        raise ValueError(f"{os.path.join(run_dir, 'eval.json')}: no 'grid' (not a --grid run)")
    if ev["grid_field"] in TASK_PARAMS:  # its unadapted expert and its env were measured at one value only
        raise ValueError(f"{run_dir}: a --grid {ev['grid_field']}=... run is not split (its lanes' envs differ, and "
                         "its unadapted expert was measured in one of them)")
    if "last_quarter" in ev and not os.path.isfile(os.path.join(run_dir, "metrics.jsonl")):
        raise ValueError(f"{os.path.join(run_dir, 'metrics.jsonl')}: no such file (each value's last quarter is "
                         "computed from it)")
    return config, ev


def _value_config(config: dict, field: str, value, lanes: range, run_dir: str) -> dict:
    """config.json of one value's lanes: that many seeds, the value set where a plain run records it."""
    out = json.loads(json.dumps(config))
    seeds = len(lanes)
    out["seeds"] = out["lanes"] = seeds
    out["args"] = {**out.get("args", {}), "grid": None, "seeds": seeds}
    if field == DEMOS:
        out["demos"] = out["args"]["demos"] = int(value)
    else:
        out["hparams"][field] = value
        out["args"][field] = value
    out["split_from"] = {"run": os.path.abspath(run_dir), "field": field, "value": value,
                         "lanes": [lanes.start, lanes.stop]}
    return out


def _own_rows(rows: list, lanes: range) -> list:
    """The rows (metrics.jsonl / evals.jsonl: one per iteration and seed) of `lanes`, renumbered 0..S-1."""
    return [{**r, "seed": r["seed"] - lanes.start} for r in rows if r["seed"] in lanes]


def _value_eval(ev: dict, row: dict, lanes: range, total_lanes: int, history: dict, evals: list) -> dict:
    """eval.json of one value's lanes: the grid row as its summary, its seeds, its own last quarter."""
    out = {k: v for k, v in ev.items() if k not in ("grid", "grid_field")}
    out["summary"] = {k: v for k, v in row.items() if k not in ("value", "seed_returns", "demos")}
    out["per_seed"] = ev["per_seed"][lanes.start:lanes.stop]
    out["env_steps"] = ev["env_steps"] * len(lanes) // total_lanes
    if "demos" in row:  # --grid demos: the demos' figures are this value's own set's; the reference stays the run's
        expert = dict(ev["expert"])
        expert.update({k: row["demos"][k] for k in ("return_mean", "return_std", "length_mean") if k in row["demos"]})
        expert["episodes"], expert["demos"] = row["demos"].get("episodes"), row["demos"]
        if expert.get("reference") == "the demos' mean return":
            expert["reference"] = "the grid run's largest demo set's mean return"
        out["expert"] = expert
    if "last_quarter" in ev:
        out["last_quarter"] = evaluation.last_quarter(history, ev["iterations_done"],
                                                      ev["expert"].get("reference_return"), evals)
    out["split_from"] = {"field": ev["grid_field"], "value": row["value"], "lanes": [lanes.start, lanes.stop]}
    return out


def _write_value(run_dir: str, dest: str, config: dict, ev: dict, row: dict, lanes: range) -> None:
    """Writes one value's run folder at `dest` (through `.<name>.partial`, renamed when complete)."""
    field, seeds, total = ev["grid_field"], len(lanes), int(config["lanes"])
    value = int(row["value"]) if field == DEMOS else row["value"]
    work = os.path.join(os.path.dirname(dest), "." + os.path.basename(dest) + ".partial")
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    src = lambda name: os.path.join(run_dir, name)
    for name in ("metrics.jsonl", "evals.jsonl"):
        if os.path.isfile(src(name)):
            with open(os.path.join(work, name), "w") as f:
                f.writelines(json.dumps(r) + "\n" for r in _own_rows(outputs.read_jsonl(src(name)), lanes))
    history = outputs.read_metrics(os.path.join(work, "metrics.jsonl")) if os.path.isfile(src("metrics.jsonl")) else {}
    if history:
        outputs.write_metrics_csv(os.path.join(work, "metrics.csv"), history)
    evals = outputs.read_jsonl(os.path.join(work, "evals.jsonl")) if os.path.isfile(src("evals.jsonl")) else []
    outputs.write_json(os.path.join(work, "config.json"), _value_config(config, field, value, lanes, run_dir))
    outputs.write_json(os.path.join(work, "eval.json"), _value_eval(ev, row, lanes, total, history, evals))
    for kind in ("policy", "reward"):
        for i in lanes:
            path = src(outputs.artifact_name(kind, i, total))
            if os.path.isfile(path):
                shutil.copyfile(path, os.path.join(work, outputs.artifact_name(kind, i - lanes.start, seeds)))
    os.replace(work, dest)


def split(run_dir: str, out_dir: str | None = None) -> list:
    """Writes a folder per grid value of the finished grid run `run_dir` into `out_dir` (default: beside
    it), named <run>_<field><value>; returns their paths. A grid over the task's parameter (theta, k) is
    refused. ValueError naming what is wrong; nothing is written when a folder would be replaced."""
    config, ev = _read_grid_run(run_dir)
    out_dir = os.path.dirname(os.path.abspath(run_dir)) if out_dir is None else out_dir
    field, seeds = ev["grid_field"], int(config["seeds"])
    name = os.path.basename(os.path.normpath(run_dir))
    dests = [os.path.join(out_dir, f"{name}_{field}{row['value']:g}") for row in ev["grid"]]
    for dest in dests:
        if os.path.exists(dest):
            raise ValueError(f"{dest} exists; remove it or choose another --out")
    os.makedirs(out_dir, exist_ok=True)
    for k, (row, dest) in enumerate(zip(ev["grid"], dests)):
        _write_value(run_dir, dest, config, ev, row, range(k * seeds, (k + 1) * seeds))
    return dests
