"""`bench envs`: raw env-steps/s with uniform random actions, ours and brax's (mjx backend)."""
from __future__ import annotations

import datetime
import time

import jax
import numpy as np

import envs_mjx
from cairl_jax import outputs
from experiments.bench.timing import _stepper, _valid_spec, make_bench_env


def bench_envs(args, on_row=None) -> dict:
    """Raw env-steps/s with random actions: our envs and brax's on the mjx backend, same N, same run."""
    rows = []
    result = {"rows": rows, "meta": {"date": datetime.date.today().isoformat(), "jax": jax.__version__,
                                     "device": str(jax.devices()[0].device_kind),
                                     "command": "python -m experiments.bench " + " ".join(args.argv)}}
    for name in args.envs:
        if name.startswith("brax:"):
            from brax import envs as brax_envs  # brax: the optional benchmark reference

            env = brax_envs.get_environment(name[5:], backend="mjx")
        else:
            env = make_bench_env(name)
        for n in args.num_envs:
            fn = _stepper(env.reset, env.step, env.action_size, n, args.steps)
            t0 = time.perf_counter()
            jax.block_until_ready(fn(jax.random.PRNGKey(0)))
            compile_s = time.perf_counter() - t0
            times = []
            for r in range(args.repeats):
                t0 = time.perf_counter()
                jax.block_until_ready(fn(jax.random.PRNGKey(r + 1)))
                times.append(time.perf_counter() - t0)
            wall = float(np.median(times))
            rows.append({"env": name, "num_envs": n, "steps": args.steps, "wall_s": wall, "all_s": times,
                         "env_steps_per_s": n * args.steps / wall, "first_call_s": compile_s})
            print(f"{name:16s} N={n:6d}: {n * args.steps / wall:12,.0f} env-steps/s  (median of {args.repeats}, "
                  f"first call {compile_s:.1f} s)", flush=True)
            if on_row is not None:  # so a run stopped by a time limit keeps its finished rows
                on_row(result)
    return result


def add_parser(sub) -> None:
    e = sub.add_parser("envs", help="raw env-steps/s with random actions, ours and brax's")
    e.add_argument("--envs", default="hopper,brax:hopper,ant,brax:ant,slope_hopper,crippled_ant",
                   help="comma-separated env names; brax:NAME is brax's own env on the mjx backend; NAME@PRESET "
                        "picks a physics preset (e.g. ant@standard; default fast)")
    e.add_argument("--num-envs", default="256,2048,8192,32768", help="comma-separated batch sizes")
    e.add_argument("--steps", type=int, default=100, help="steps per timed call (default 100)")
    e.add_argument("--repeats", type=int, default=3, help="timed calls; the median is reported (default 3)")
    e.add_argument("--json", default=None, help="also write the figures to this JSON file")
    e.set_defaults(run=run)


def run(args, p) -> int:
    args.envs = [x for x in args.envs.split(",") if x]
    try:
        args.num_envs = [int(x) for x in args.num_envs.split(",")]
    except ValueError:
        p.error(f"--num-envs: expected comma-separated integers, got {args.num_envs!r}")
    unknown = [x for x in args.envs if not x.startswith("brax:") and not _valid_spec(x)]
    if unknown:
        p.error(f"--envs: unknown {unknown}; valid: {', '.join(envs_mjx.ENV_NAMES)} (each optionally "
                f"@{'/@'.join(envs_mjx.PHYSICS_PRESETS)}) or brax:NAME")
    bench_envs(args, on_row=(lambda r: outputs.write_json(args.json, r)) if args.json else None)
    return 0
