"""Benchmarks that print figures (never run as tests).

    python -m experiments.bench seeds [--env multigoal] [--algo cairl] [--seeds 1,16] [--iterations 20]

`seeds`: wall time of `--iterations` training iterations (after compiling) for each seed count,
as one vmapped program, and the ratio to one seed; plus the wall time, compile included, of one
full default-length run of a single seed. Writes a JSON record with --json PATH.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time


def bench_seeds(args) -> dict:
    import jax
    import numpy as np

    import envs_mjx
    from cairl_jax.config import Config, HParams
    from cairl_jax.train import make_trainer
    from experiments import common

    defaults = common.env_defaults(args.env)
    expert, _ = common.make_expert(args.env, jax.random.PRNGKey(0), defaults["demos"])
    hp = HParams(alpha=defaults["alpha"]).as_arrays()
    results = {"env": args.env, "algo": args.algo, "iterations_timed": args.iterations, "runs": []}
    for n_seeds in args.seeds:
        config = Config(env=args.env, algo=args.algo, policy=defaults["policy"])
        trainer = make_trainer(config, envs_mjx.make(args.env))
        keys = jax.random.split(jax.random.PRNGKey(1), n_seeds)
        init = jax.jit(jax.vmap(trainer.init, in_axes=(0, None, None)))
        run = jax.jit(jax.vmap(trainer.run, in_axes=(0, None, None, None)), static_argnums=3)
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
    base = results["runs"][0]["wall_s"]
    for r in results["runs"]:
        r["wall_ratio_to_first"] = r["wall_s"] / base
        print(f"{r['seeds']:3d} seeds / {results['runs'][0]['seeds']} seed wall-time ratio: {r['wall_ratio_to_first']:.2f}")
    if args.full_run:
        config = Config(env=args.env, algo=args.algo, policy=defaults["policy"], num_iterations=defaults["iterations"])
        t0 = time.perf_counter()
        common.train_seeds(config, HParams(alpha=defaults["alpha"]), expert, 1, 0, 25, label="full run")
        results["full_run"] = {"iterations": defaults["iterations"], "wall_s_incl_compile": time.perf_counter() - t0}
        print(f"one full default run ({defaults['iterations']} iterations, 1 seed): "
              f"{results['full_run']['wall_s_incl_compile']:.1f} s including compilation")
    import jax as _jax
    results["meta"] = {"date": datetime.date.today().isoformat(), "jax": _jax.__version__,
                       "device": str(_jax.devices()[0].device_kind), "machine": platform.machine(),
                       "cpu_count": os.cpu_count(), "command": "python -m experiments.bench " + " ".join(sys.argv[1:])}
    return results


def _stepper(reset, step, action_size: int, num_envs: int, steps: int):
    """jit: (key) -> final states after `steps` vmapped steps of uniform random actions."""
    import jax

    def run(key):
        k_reset, k_act = jax.random.split(key)
        state = jax.vmap(reset)(jax.random.split(k_reset, num_envs))

        def body(s, k):
            a = jax.random.uniform(k, (num_envs, action_size), minval=-1.0, maxval=1.0)
            return jax.vmap(step)(s, a), ()

        state, _ = jax.lax.scan(body, state, jax.random.split(k_act, steps))
        return state

    return jax.jit(run)


def bench_envs(args) -> dict:
    """Raw env-steps/s with random actions: our envs and brax's on the mjx backend, same N, same run."""
    import jax
    import numpy as np

    import envs_mjx

    rows = []
    for name in args.envs:
        if name.startswith("brax:"):
            from brax import envs as brax_envs

            env = brax_envs.get_environment(name[5:], backend="mjx")
        else:
            env = envs_mjx.make(name)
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
    return {"rows": rows, "meta": {"date": datetime.date.today().isoformat(), "jax": jax.__version__,
                                   "device": str(jax.devices()[0].device_kind),
                                   "command": "python -m experiments.bench " + " ".join(sys.argv[1:])}}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="what", required=True)
    s = sub.add_parser("seeds", help="vmapped seeds vs one seed, and one full run")
    s.add_argument("--env", default="multigoal", help="task (default multigoal)")
    s.add_argument("--algo", default="cairl", help="method (default cairl)")
    s.add_argument("--seeds", default="1,16", help="comma-separated seed counts; the first is the baseline (default 1,16)")
    s.add_argument("--iterations", type=int, default=20, help="iterations per timed call (default 20)")
    s.add_argument("--repeats", type=int, default=3, help="timed calls per seed count; the median is reported (default 3)")
    s.add_argument("--no-full-run", dest="full_run", action="store_false", help="skip the full default-length run")
    s.add_argument("--json", default=None, help="also write the figures to this JSON file")
    e = sub.add_parser("envs", help="raw env-steps/s with random actions, ours and brax's")
    e.add_argument("--envs", default="hopper,brax:hopper,ant,brax:ant,slope_hopper,crippled_ant",
                   help="comma-separated env names; brax:NAME is brax's own env on the mjx backend")
    e.add_argument("--num-envs", default="256,2048,8192,32768", help="comma-separated batch sizes")
    e.add_argument("--steps", type=int, default=100, help="steps per timed call (default 100)")
    e.add_argument("--repeats", type=int, default=3, help="timed calls; the median is reported (default 3)")
    e.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = p.parse_args(argv)
    from experiments import common

    if args.what == "envs":
        args.envs = [x for x in args.envs.split(",") if x]
        try:
            args.num_envs = [int(x) for x in args.num_envs.split(",")]
        except ValueError:
            p.error(f"--num-envs: expected comma-separated integers, got {args.num_envs!r}")
        import envs_mjx

        unknown = [x for x in args.envs if not x.startswith("brax:") and x not in envs_mjx.ENV_NAMES]
        if unknown:
            p.error(f"--envs: unknown {unknown}; valid: {', '.join(envs_mjx.ENV_NAMES)} or brax:NAME")
        results = bench_envs(args)
        if args.json:
            common.write_json(args.json, results)
        return 0
    from cairl_jax.estimators import ALGOS

    if args.env not in common.ENV_DEFAULTS:
        p.error(f"--env: unknown {args.env!r}; valid: {', '.join(common.ENV_DEFAULTS)}")
    if args.algo not in ALGOS:
        p.error(f"--algo: unknown {args.algo!r}; valid: {', '.join(ALGOS)}")
    try:
        args.seeds = [int(x) for x in args.seeds.split(",")]
    except ValueError:
        p.error(f"--seeds: expected comma-separated integers, got {args.seeds!r}")
    if min(args.seeds) < 1 or args.iterations < 1 or args.repeats < 1:
        p.error("--seeds, --iterations and --repeats must be >= 1")
    results = bench_seeds(args)
    if args.json:
        common.write_json(args.json, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
