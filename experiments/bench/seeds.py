"""`bench seeds`: vmapped seeds against one seed, and one full default-length run."""
from __future__ import annotations

import datetime
import os
import platform
import sys
import time

import jax
import numpy as np

from cairl_jax.config import Config
from cairl_jax.methods import METHODS
from cairl_jax import experts, multiseed, outputs, tasks


def bench_seeds(args) -> dict:
    defaults = tasks.env_defaults(args.env)
    expert, _ = experts.task_demos(args.env, jax.random.PRNGKey(0), defaults["demos"])
    hp = tasks.default_hparams(args.env).as_arrays()
    results = {"env": args.env, "algo": args.algo, "iterations_timed": args.iterations, "runs": []}
    for n_seeds in args.seeds:
        config = Config(env=args.env, algo=args.algo, policy=defaults["policy"])
        _, keys, init, run = multiseed.make_seed_functions(config, n_seeds, base_seed=1)
        t0 = time.perf_counter()
        states = jax.block_until_ready(init(keys, hp, expert))
        states, _ = run(states, hp, expert, args.iterations)
        jax.block_until_ready(states)
        compile_and_first = time.perf_counter() - t0
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            states, _ = run(states, hp, expert, args.iterations)
            jax.block_until_ready(states)
            times.append(time.perf_counter() - t0)
        wall = float(np.median(times))
        steps = n_seeds * args.iterations * config.batch_size
        results["runs"].append({"seeds": n_seeds, "wall_s": wall, "all_s": times, "first_call_s": compile_and_first,
                                "env_steps_per_s": steps / wall})
        print(f"{n_seeds:3d} seed(s): {args.iterations} iterations in {wall:.2f} s (median of {args.repeats}), "
              f"{steps / wall:,.0f} env-steps/s, first call incl. compile {compile_and_first:.1f} s", flush=True)
    first = results["runs"][0]
    for r in results["runs"]:
        r["wall_ratio_to_first"] = r["wall_s"] / first["wall_s"]
        # Seeds trained per second (seed-iterations/s) and total env-steps/s, relative to the first seed count.
        r["seed_iterations_per_s"] = r["seeds"] * args.iterations / r["wall_s"]
        r["throughput_ratio_to_first"] = r["env_steps_per_s"] / first["env_steps_per_s"]
        print(f"{r['seeds']:3d} seeds vs {first['seeds']}: wall-time ratio {r['wall_ratio_to_first']:.2f}, "
              f"{r['seed_iterations_per_s']:.2f} seed-iterations/s, total steps/s x{r['throughput_ratio_to_first']:.2f}")
    if args.full_run:
        config = Config(env=args.env, algo=args.algo, policy=defaults["policy"], num_iterations=defaults["iterations"])
        t0 = time.perf_counter()
        multiseed.train_seeds(config, tasks.default_hparams(args.env), expert, 1, 0, 25, label="full run")
        results["full_run"] = {"iterations": defaults["iterations"], "wall_s_incl_compile": time.perf_counter() - t0}
        print(f"one full default run ({defaults['iterations']} iterations, 1 seed): "
              f"{results['full_run']['wall_s_incl_compile']:.1f} s including compilation")
    results["meta"] = {"date": datetime.date.today().isoformat(), "jax": jax.__version__,
                       "device": str(jax.devices()[0].device_kind), "machine": platform.machine(),
                       "cpu_count": os.cpu_count(), "command": "python -m experiments.bench " + " ".join(sys.argv[1:])}
    return results


def add_parser(sub) -> None:
    s = sub.add_parser("seeds", help="vmapped seeds vs one seed, and one full run")
    s.add_argument("--env", default="multigoal", help="task (default multigoal)")
    s.add_argument("--algo", default="cairl", help="method (default cairl)")
    s.add_argument("--seeds", default="1,16", help="comma-separated seed counts; the first is the baseline (default 1,16)")
    s.add_argument("--iterations", type=int, default=20, help="iterations per timed call (default 20)")
    s.add_argument("--repeats", type=int, default=3, help="timed calls per seed count; the median is reported (default 3)")
    s.add_argument("--no-full-run", dest="full_run", action="store_false", help="skip the full default-length run")
    s.add_argument("--json", default=None, help="also write the figures to this JSON file")
    s.set_defaults(run=run)


def run(args, p) -> int:
    if args.env not in tasks.ENV_DEFAULTS:
        p.error(f"--env: unknown {args.env!r}; valid: {', '.join(tasks.ENV_DEFAULTS)}")
    if args.algo not in METHODS:
        p.error(f"--algo: unknown {args.algo!r}; valid: {', '.join(METHODS)}")
    try:
        args.seeds = [int(x) for x in args.seeds.split(",")]
    except ValueError:
        p.error(f"--seeds: expected comma-separated integers, got {args.seeds!r}")
    if min(args.seeds) < 1 or args.iterations < 1 or args.repeats < 1:
        p.error("--seeds, --iterations and --repeats must be >= 1")
    results = bench_seeds(args)
    if args.json:
        outputs.write_json(args.json, results)
    return 0
