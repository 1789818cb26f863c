"""Benchmarks that print figures (never run as tests).

    python -m experiments.bench seeds [--env multigoal] [--algo cairl] [--seeds 1,16] [--iterations 20]

    python -m experiments.bench envs [--envs hopper,brax:hopper] [--num-envs 2048,8192]
    python -m experiments.bench train [--envs hopper,ant,humanoid] [--num-envs 2048,8192,32768]
                                      [--algos cairl,gail,airl] [--shard none|seeds|envs] [--out PREFIX]
    python -m experiments.bench merge A.json B.json --out PREFIX
    python -m experiments.bench brax-ppo [--env hopper] [--num-envs 2048] [--timesteps 5000000] [--json PATH]

`seeds`: wall time of `--iterations` training iterations (after compiling) for each seed count,
as one vmapped program, its ratio to the first count, seed-iterations/s and total env-steps/s
against the first count (e.g. 8 seeds at x4 = half the per-seed speed); plus the wall time,
compile included, of one full default-length run of a single seed. Writes a JSON record with --json PATH.

`envs`: raw env-steps/s with uniform random actions, ours and brax's (mjx backend).

`train`: for each env, N and algo, training env-steps/s of the whole train step (rollout with
auto-resets, discriminator updates, PPO epochs; policy gaussian, a dummy expert of random
numbers), the ratio to raw stepping of the same env and N, compile time (first call minus a
steady one), peak device memory and XLA's memory account of the program. Prints a markdown
table; writes PREFIX.json and PREFIX.md (card, versions, date, command) after every row.
`--quick` is a CPU smoke run. `merge A.json B.json --out PREFIX` joins records of separate
commands (e.g. one per env, to stay inside a time limit) into one table.

`brax-ppo`: brax's own PPO (`brax.training.agents.ppo`) on brax's env on the mjx backend, the
reference of issue 6 and DESIGN.md section 5, in the same process and on the same card as our
figures: its train-steps/s between evaluations (brax's `training/sps`), the wall time with
compilation, and the final evaluation return. brax.training calls `jax.device_put_replicated`,
which newer JAX removed; where it is missing we supply a one-line equivalent.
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
    from cairl_jax.config import Config
    from cairl_jax.methods import METHODS
    from cairl_jax.train import make_trainer
    from experiments import common

    defaults = common.env_defaults(args.env)
    expert, _ = common.make_expert(args.env, jax.random.PRNGKey(0), defaults["demos"])
    hp = common.default_hparams(args.env).as_arrays()
    results = {"env": args.env, "algo": args.algo, "iterations_timed": args.iterations, "runs": []}
    for n_seeds in args.seeds:
        config = Config(env=args.env, algo=args.algo, policy=defaults["policy"])
        trainer = make_trainer(config, envs_mjx.make(args.env), METHODS[args.algo])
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
        common.train_seeds(config, common.default_hparams(args.env), expert, 1, 0, 25, label="full run")
        results["full_run"] = {"iterations": defaults["iterations"], "wall_s_incl_compile": time.perf_counter() - t0}
        print(f"one full default run ({defaults['iterations']} iterations, 1 seed): "
              f"{results['full_run']['wall_s_incl_compile']:.1f} s including compilation")
    import jax as _jax
    results["meta"] = {"date": datetime.date.today().isoformat(), "jax": _jax.__version__,
                       "device": str(_jax.devices()[0].device_kind), "machine": platform.machine(),
                       "cpu_count": os.cpu_count(), "command": "python -m experiments.bench " + " ".join(sys.argv[1:])}
    return results


def _stepper(reset, step, action_size: int, num_envs: int, steps: int, mesh=None):
    """jit: (key) -> final states after `steps` vmapped steps of uniform random actions.
    mesh: split the env batch over its devices (SPMD), as the training's shard="envs" does."""
    import jax

    def place(s):
        if mesh is None:
            return s
        from cairl_jax import sharding

        return jax.lax.with_sharding_constraint(s, jax.tree_util.tree_map(lambda _: sharding.split(mesh, 0), s))

    def run(key):
        k_reset, k_act = jax.random.split(key)
        state = place(jax.vmap(reset)(jax.random.split(k_reset, num_envs)))

        def body(s, k):
            a = jax.random.uniform(k, (num_envs, action_size), minval=-1.0, maxval=1.0)
            return place(jax.vmap(step)(place(s), a)), ()

        state, _ = jax.lax.scan(body, state, jax.random.split(k_act, steps))
        return state

    return jax.jit(run)


def bench_envs(args, on_row=None) -> dict:
    """Raw env-steps/s with random actions: our envs and brax's on the mjx backend, same N, same run."""
    import jax
    import numpy as np

    import envs_mjx

    rows = []
    result = {"rows": rows, "meta": {"date": datetime.date.today().isoformat(), "jax": jax.__version__,
                                     "device": str(jax.devices()[0].device_kind),
                                     "command": "python -m experiments.bench " + " ".join(args.argv)}}
    for name in args.envs:
        if name.startswith("brax:"):
            from brax import envs as brax_envs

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


def _shim_device_put_replicated(jax) -> bool:
    """brax.training replicates its state with jax.device_put_replicated (removed in JAX 0.11):
    give it back as a stack over the devices, placed on them. Returns True where it was missing."""
    if hasattr(jax, "device_put_replicated"):
        return False
    import numpy as np

    def device_put_replicated(x, devices):
        # One copy per device along a new leading axis, that axis split over the devices (what pmap takes).
        sharding = jax.sharding.NamedSharding(jax.sharding.Mesh(np.array(devices), ("d",)), jax.sharding.PartitionSpec("d"))
        return jax.tree_util.tree_map(lambda a: jax.device_put(np.stack([np.asarray(a)] * len(devices)), sharding), x)

    jax.device_put_replicated = device_put_replicated
    return True


def bench_brax_ppo(args) -> dict:
    """brax's PPO on brax's `args.env` (mjx backend): train-steps/s, wall time, final return."""
    import functools

    import jax
    import numpy as np

    shimmed = _shim_device_put_replicated(jax)
    from brax import envs as brax_envs
    from brax.training.agents.ppo import train as brax_ppo

    env = brax_envs.get_environment(args.env, backend="mjx")
    evals = []

    def progress(step, metrics):
        evals.append({"step": int(step), "time_s": time.perf_counter() - t0,
                      "sps": float(metrics["training/sps"]) if "training/sps" in metrics else None,
                      "eval_return": float(metrics["eval/episode_reward"]) if "eval/episode_reward" in metrics else None})
        print(f"  step {int(step):>10,}  {evals[-1]['time_s']:7.1f} s  train sps {evals[-1]['sps'] or 0:10,.0f}  "
              f"eval return {evals[-1]['eval_return'] if evals[-1]['eval_return'] is not None else float('nan'):8.1f}",
              flush=True)

    # brax's published MJX hopper-style settings: short unrolls, many minibatches, obs normalisation.
    train = functools.partial(
        brax_ppo.train, num_timesteps=args.timesteps, num_evals=args.evals, episode_length=1000,
        num_envs=args.num_envs, batch_size=args.batch_size, num_minibatches=args.num_minibatches,
        unroll_length=args.unroll_length, num_updates_per_batch=4, reward_scaling=10.0, discounting=0.97,
        learning_rate=3e-4, entropy_cost=1e-2, normalize_observations=True, seed=0)
    t0 = time.perf_counter()
    train(environment=env, progress_fn=progress)
    wall = time.perf_counter() - t0
    sps = [e["sps"] for e in evals if e["sps"]]
    result = {"env": f"brax:{args.env}", "num_envs": args.num_envs, "timesteps": args.timesteps,
              "wall_s_with_compile": wall, "train_steps_per_s_median": float(np.median(sps)) if sps else None,
              # The first interval includes the compilation of brax's training epoch; the last is the steadiest.
              "train_steps_per_s_last": sps[-1] if sps else None,
              "final_eval_return": evals[-1]["eval_return"] if evals else None, "evals": evals,
              "shimmed_device_put_replicated": shimmed,
              "meta": {"date": datetime.date.today().isoformat(), "jax": jax.__version__,
                       "device": str(jax.devices()[0].device_kind),
                       "command": "python -m experiments.bench " + " ".join(args.argv)}}
    median = result["train_steps_per_s_median"]
    print(f"brax PPO, {args.env}, {args.num_envs} envs: {median or 0:,.0f} train-steps/s (median between evals; "
          f"{result['train_steps_per_s_last'] or 0:,.0f} in the last interval), "
          f"{wall:.1f} s for {args.timesteps:,} steps with compilation, final eval return {result['final_eval_return']}")
    return result


def _time_calls(fn, repeats: int):
    """Seconds of each of `repeats` calls of fn() (fn blocks until its results are ready)."""
    import numpy as np

    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), times


def _memory(device) -> dict:
    """The device allocator's figures (None where the backend keeps none, e.g. CPU). The peak is
    over the whole process so far: JAX cannot reset it, so it bounds every program run before."""
    try:
        stats = device.memory_stats() or {}
    except Exception:  # a backend without the query
        stats = {}
    return {"peak_bytes_in_use": stats.get("peak_bytes_in_use"), "bytes_in_use": stats.get("bytes_in_use")}


def _program_memory(compiled) -> dict | None:
    """XLA's own account of one compiled program: arguments, outputs, temporaries, donated aliases."""
    try:
        m = compiled.memory_analysis()
    except Exception:
        return None
    if m is None:
        return None
    out = {k: int(getattr(m, k)) for k in ("argument_size_in_bytes", "output_size_in_bytes", "alias_size_in_bytes",
                                          "temp_size_in_bytes", "generated_code_size_in_bytes")}
    out["total_bytes"] = (out["argument_size_in_bytes"] + out["output_size_in_bytes"] - out["alias_size_in_bytes"]
                          + out["temp_size_in_bytes"])
    return out


def dummy_expert(key, obs_size: int, action_size: int, rows: int = 4096):
    """A Transition [rows] of random numbers with the env's sizes: expert *content* does not change speed."""
    import jax
    import jax.numpy as jnp

    from cairl_jax.types import Transition

    k_obs, k_next, k_act = jax.random.split(key, 3)
    zeros = jnp.zeros((rows,))
    return Transition(obs=jax.random.normal(k_obs, (rows, obs_size)),
                      action=jax.random.uniform(k_act, (rows, action_size), minval=-0.99, maxval=0.99),
                      reward=zeros, next_obs=jax.random.normal(k_next, (rows, obs_size)), terminated=zeros,
                      truncated=zeros, log_prob=zeros, extras={})


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text.lower()).strip("_") or "device"


def _fmt(x, spec: str, none: str = "-") -> str:
    return none if x is None else format(x, spec)


def train_markdown(results: dict) -> str:
    meta = results["meta"]
    commands = meta.get("commands") or [meta["command"]]
    seeds = meta["seeds"] if isinstance(meta["seeds"], list) else [meta["seeds"]]
    lines = ["# Training throughput (`python -m experiments.bench train`)", "",
             *[f"- `{c}`" for c in commands], "",
             f"{meta['device']} x{meta['devices_used']} ({meta['platform']}), jax {meta['jax']}, mujoco {meta['mujoco']}, "
             f"mujoco-mjx {meta['mujoco_mjx']}, {meta['date']}. shard={meta['shard']}, seeds={','.join(map(str, seeds))}, "
             f"unroll_length={meta['unroll_length']}, {meta['iterations']} iterations per timed call, median of "
             f"{meta['repeats']} calls; policy gaussian, 2x256 networks, default PPO/discriminator settings, "
             f"dummy expert of random numbers."
             + "".join(f" {label}: {meta[k]}." for k, label in (("value_gp_coef", "value_gp_coef"),
                                                               ("xla_flags", "XLA_FLAGS"),
                                                               ("matmul_precision", "matmul precision"))
                       if meta.get(k) is not None), "",
             "Steps/s count env steps of all seeds. Raw: the same env with uniform random actions, no resets, "
             f"{results['raw_steps']} steps per call. Compile: first call minus a steady one"
             + (" (a persistent compilation cache was set: compile times may be cache loads)" if meta["compilation_cache"] else "")
             + ". Peak memory: the allocator's peak over the whole process so far (monotone; None on CPU); "
             "program memory: XLA's arguments + outputs + temporaries of the train program, per device.", "",
             f"Seeds: vmapped seeds of N envs each; 'vs first seeds' is the total train steps/s over that of "
             f"{seeds[0]} seed(s) with the same env, N and algo.", "",
             "| env | N | algo | seeds | train env-steps/s | raw env-steps/s | train/raw | vs first seeds | compile s "
             "| peak mem GiB | program mem GiB |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    gib = lambda b: None if b is None else b / 2 ** 30
    for r in results["rows"]:
        prog = (r.get("program_memory") or {}).get("total_bytes")
        lines.append(f"| {r['env']} | {r['num_envs']} | {r['algo']} | {r['seeds']} | {r['train_env_steps_per_s']:,.0f} | "
                     f"{r['raw_env_steps_per_s']:,.0f} | {r['ratio_to_raw']:.2f} | "
                     f"{_fmt(r.get('throughput_ratio_to_first_seeds'), '.2f')} | {r['compile_s']:.1f} | "
                     f"{_fmt(gib(r['peak_bytes_in_use']), '.2f')} | {_fmt(gib(prog), '.2f')} |")
    if results.get("rollout"):
        raw = {(r["env"], r["num_envs"]): r["env_steps_per_s"] for r in results["raw"] if r["seeds"] == seeds[0]}
        lines += ["", "Acting stage alone (`--stages`): policy sampling + env steps + auto-resets, no updates.", "",
                  "| env | N | rollout env-steps/s | rollout/raw |", "|---|---|---|---|"]
        for r in results["rollout"]:
            base = raw.get((r["env"], r["num_envs"]))
            lines.append(f"| {r['env']} | {r['num_envs']} | {r['env_steps_per_s']:,.0f} | "
                         f"{_fmt(None if base is None else r['env_steps_per_s'] / base, '.2f')} |")
    if results.get("stages"):
        step_ms = {(r["env"], r["num_envs"], r["algo"]): 1e3 * r["env_steps_per_call"] / r["iterations"]
                   / r["train_env_steps_per_s"] for r in results["rows"] if r["seeds"] == 1}
        lines += ["", "Stages of one seed's train step (`--stages`), each as its own jitted program, ms per iteration "
                  "(median). 'fused step' is the whole train step from the table above.", "",
                  "| env | N | algo | act | reward update | policy update | sum | fused step |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in results["stages"]:
            fused = step_ms.get((r["env"], r["num_envs"], r["algo"]))
            lines.append(f"| {r['env']} | {r['num_envs']} | {r['algo']} | {r['act_ms']:.1f} | {r['update_reward_ms']:.1f} | "
                         f"{r['update_policy_ms']:.1f} | {r['sum_ms']:.1f} | {_fmt(fused, '.1f')} |")
    return "\n".join(lines) + "\n"


def merge_train(paths) -> dict:
    """One `bench train` record from several (e.g. one command per env): rows and raw figures
    concatenated, the commands listed. All must come from the same card and settings."""
    import json

    records = []
    for path in paths:
        with open(path) as f:
            records.append(json.load(f))
    out = {"raw_steps": records[0]["raw_steps"], "rows": [], "raw": [], "rollout": [], "meta": dict(records[0]["meta"])}
    same = ("device", "devices_used", "shard", "seeds", "unroll_length", "iterations", "repeats", "jax")
    for path, r in zip(paths, records):
        diff = [k for k in same if r["meta"].get(k) != out["meta"].get(k)]
        if diff or r["raw_steps"] != out["raw_steps"]:
            raise ValueError(f"{path}: other {', '.join(diff) or 'raw_steps'} than {paths[0]}; not merged")
        out["rows"] += r["rows"]
        out["raw"] += r["raw"]
        out["rollout"] += r.get("rollout", [])
        out["stages"] = out.get("stages", []) + r.get("stages", [])
    out["meta"]["commands"] = [c for r in records for c in (r["meta"].get("commands") or [r["meta"]["command"]])]
    out["meta"]["command"] = " ; ".join(out["meta"]["commands"])
    out["meta"]["date"] = max(r["meta"]["date"] for r in records)
    return out


def _bench_raw(env, env_name: str, n: int, n_seeds: int, steps: int, mesh, repeats: int, results: dict) -> float:
    """Raw env-steps/s of n_seeds * n envs with random actions (split over `mesh` if given)."""
    import jax

    from cairl_jax import sharding

    total = n_seeds * n
    raw_mesh = mesh if (mesh is not None and total % sharding.num_devices(mesh) == 0) else None
    fn = _stepper(env.reset, env.step, env.action_size, total, steps, raw_mesh)
    t0 = time.perf_counter()
    jax.block_until_ready(fn(jax.random.PRNGKey(0)))
    first = time.perf_counter() - t0
    keys = iter(jax.random.split(jax.random.PRNGKey(1), repeats))
    wall, all_s = _time_calls(lambda: jax.block_until_ready(fn(next(keys))), repeats)
    raw = total * steps / wall
    results["raw"].append({"env": env_name, "num_envs": n, "seeds": n_seeds, "steps": steps, "wall_s": wall,
                           "all_s": all_s, "first_call_s": first, "env_steps_per_s": raw})
    print(f"{env_name:10s} N={n:6d} S={n_seeds:3d} raw      {raw:12,.0f} env-steps/s  (first call {first:.1f} s)", flush=True)
    return raw


def _bench_rollout(env, env_name: str, n: int, steps: int, unroll_length: int, repeats: int, results: dict) -> float:
    """Env-steps/s of the acting stage alone: policy sampling, env steps and auto-resets, as in training.

    Between raw stepping and the full train step, it splits the overhead into acting and updates.
    """
    import jax
    import jax.numpy as jnp

    from cairl_jax import normalization, rollout
    from cairl_jax.config import Config
    from cairl_jax.train import make_policy

    config = Config(env=env_name, num_envs=n, unroll_length=unroll_length, policy="gaussian")
    policy = make_policy(config, env.action_size)
    params = policy.init(jax.random.PRNGKey(0), env.observation_size)
    stats = normalization.init(env.observation_size)

    @jax.jit
    def run(key):
        def body(carry, k):
            carry, traj, _ = rollout.unroll(env, policy, params, stats, carry, k, unroll_length)
            return carry, jnp.sum(traj.reward)

        k_init, k_run = jax.random.split(key)
        carry = rollout.init_envs(env, k_init, n)
        return jax.lax.scan(body, carry, jax.random.split(k_run, steps // unroll_length))[1]

    t0 = time.perf_counter()
    jax.block_until_ready(run(jax.random.PRNGKey(0)))
    first = time.perf_counter() - t0
    keys = iter(jax.random.split(jax.random.PRNGKey(1), repeats))
    wall, all_s = _time_calls(lambda: jax.block_until_ready(run(next(keys))), repeats)
    # The init's reset is inside the timed call; it is one reset per env against `steps` steps.
    sps = n * (steps // unroll_length) * unroll_length / wall
    results["rollout"].append({"env": env_name, "num_envs": n, "steps": steps, "wall_s": wall, "all_s": all_s,
                               "first_call_s": first, "env_steps_per_s": sps})
    print(f"{env_name:10s} N={n:6d} rollout (policy + env + resets) {sps:12,.0f} env-steps/s  (first call {first:.1f} s)",
          flush=True)
    return sps


def split_env_spec(spec: str) -> tuple:
    """'hopper@standard' -> ('hopper', {'physics': 'standard'}); 'hopper' -> ('hopper', {})."""
    name, _, physics = spec.partition("@")
    return name, ({"physics": physics} if physics else {})


def _valid_spec(spec: str) -> bool:
    import envs_mjx

    name, params = split_env_spec(spec)
    return name in envs_mjx.ENV_NAMES and (not params or (envs_mjx.has_physics(name)
                                                          and params["physics"] in envs_mjx.PHYSICS_PRESETS))


def make_bench_env(spec: str):
    """The env of a bench spec: a task name, optionally with '@PRESET' (e.g. ant@standard)."""
    import envs_mjx

    name, params = split_env_spec(spec)
    return envs_mjx.make(name, **params)


def _train_config(env_name: str, algo: str, n: int, args):
    """The Config that `bench train` times: N envs, --unroll-length, --iterations, a Gaussian policy,
    and --value-gp-coef where given. env_name may carry '@PRESET'."""
    from cairl_jax.config import Config

    extra = {} if args.value_gp_coef is None else {"value_gp_coef": args.value_gp_coef}
    name, params = split_env_spec(env_name)
    return Config(env=name, algo=algo, num_envs=n, unroll_length=args.unroll_length,
                  num_iterations=args.iterations, policy="gaussian", env_params=tuple(params.items()), **extra)


def _bench_stages(env, env_name: str, n: int, algo: str, hp, expert, args, results: dict) -> dict:
    """Milliseconds per iteration of each stage of one seed's train step, each stage its own jitted
    program (`Trainer.stages`): acting (rollout, normaliser, log-probs), the reward estimator's update
    and relabel, the policy update (GAE, PPO epochs). Their sum need not equal the fused step: the
    fused program is one XLA computation, and it runs under the seed vmap of `_bench_train_row`."""
    import jax
    import numpy as np

    from cairl_jax.methods import METHODS
    from cairl_jax.train import make_trainer

    trainer = make_trainer(_train_config(env_name, algo, n, args), env, METHODS[algo])
    act, update_reward, update_policy = (jax.jit(f) for f in trainer.stages)
    state = jax.block_until_ready(jax.jit(trainer.init)(jax.random.PRNGKey(0), hp, expert))
    keys = jax.random.split(jax.random.PRNGKey(1), 4)
    calls = {"act": lambda: act(state, expert, keys[0], keys[1]),
             "update_reward": lambda: update_reward(state, hp, acted, keys[2]),
             "update_policy": lambda: update_policy(state, hp, acted, learned, keys[3])}
    row = {"env": env_name, "num_envs": n, "algo": algo, "unroll_length": args.unroll_length}
    acted = jax.block_until_ready(calls["act"]())  # compiles; its output feeds the later stages
    learned = jax.block_until_ready(calls["update_reward"]()[1])
    for name, fn in calls.items():
        jax.block_until_ready(fn())  # compile (or warm)
        times = []
        for _ in range(max(args.repeats, 1) * args.iterations):
            t0 = time.perf_counter()
            jax.block_until_ready(fn())
            times.append(time.perf_counter() - t0)
        row[f"{name}_ms"] = 1e3 * float(np.median(times))
    row["sum_ms"] = row["act_ms"] + row["update_reward_ms"] + row["update_policy_ms"]
    results.setdefault("stages", []).append(row)
    print(f"{env_name:10s} N={n:6d} {algo:8s} stages (ms/iteration): act {row['act_ms']:.1f}  reward update "
          f"{row['update_reward_ms']:.1f}  policy update {row['update_policy_ms']:.1f}", flush=True)
    return row


def _bench_train_row(env, env_name: str, n: int, n_seeds: int, algo: str, raw: float, hp, expert, mesh, args,
                     device) -> dict:
    """One timed training configuration: AOT compile, a first call, then `repeats` steady calls."""
    import jax

    from experiments import common

    shard = None if args.shard == "none" else args.shard
    config = _train_config(env_name, algo, n, args)
    trainer, seed_keys, init, run = common.make_seed_functions(config, n_seeds, shard=shard, env=env,
                                                               devices=None if mesh is None else list(mesh.devices.flat))
    t0 = time.perf_counter()
    box = {"states": jax.block_until_ready(init(seed_keys, hp, expert))}
    init_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    compiled = run.lower(box["states"], hp, expert, args.iterations).compile()
    aot_compile = time.perf_counter() - t0

    def call():
        box["states"], metrics = compiled(box["states"], hp, expert)  # the state is donated
        jax.block_until_ready((box["states"], metrics))

    t0 = time.perf_counter()
    call()
    first_call = aot_compile + time.perf_counter() - t0
    wall, all_s = _time_calls(call, args.repeats)
    trace_dir = None
    if args.trace:  # one more steady call, under the profiler (view with TensorBoard's profile plugin / xprof)
        trace_dir = os.path.join(args.trace, _slug(f"{env_name}_{n}_{algo}_s{n_seeds}"))
        with jax.profiler.trace(trace_dir):
            call()
        # the program's HLO, whose op metadata maps the trace's op names to the stages' named scopes
        common.write_atomic(os.path.join(trace_dir, "program.hlo.txt"), compiled.as_text())
    steps = n_seeds * config.batch_size * args.iterations
    sps = steps / wall
    return {"env": env_name, "num_envs": n, "algo": algo, "seeds": n_seeds, "shard": args.shard,
            "unroll_length": args.unroll_length, "iterations": args.iterations, "env_steps_per_call": steps,
            "wall_s": wall, "all_s": all_s, "train_env_steps_per_s": sps, "raw_env_steps_per_s": raw,
            "ratio_to_raw": sps / raw, "compile_s": first_call - wall, "aot_compile_s": aot_compile,
            "first_call_s": first_call, "init_first_call_s": init_first, **_memory(device),
            "program_memory": _program_memory(compiled), "trace_dir": trace_dir}


def bench_train(args) -> dict:
    """Training env-steps/s of each algo (the whole train step) against raw stepping, per env and N."""
    import jax
    import mujoco

    import envs_mjx
    from cairl_jax import sharding
    from cairl_jax.config import HParams
    from experiments import common

    shard = None if args.shard == "none" else args.shard
    mesh = None if shard is None else sharding.mesh()
    n_dev = 1 if mesh is None else sharding.num_devices(mesh)
    device = jax.devices()[0]
    try:
        from importlib.metadata import version

        mjx_version = version("mujoco-mjx")
    except Exception:
        mjx_version = None
    steps = args.unroll_length * args.iterations
    results = {"raw_steps": steps, "rows": [], "raw": [], "rollout": [],
               "meta": {"date": datetime.date.today().isoformat(), "jax": jax.__version__,
                        "jaxlib": getattr(__import__("jaxlib"), "__version__", None), "mujoco": mujoco.__version__,
                        "mujoco_mjx": mjx_version, "device": str(device.device_kind), "platform": device.platform,
                        "devices_used": n_dev, "shard": args.shard, "seeds": args.seeds,
                        "unroll_length": args.unroll_length, "iterations": args.iterations, "repeats": args.repeats,
                        "value_gp_coef": args.value_gp_coef,  # None: the config's default (1e-4)
                        # settings that change the compiled program without changing our code
                        "xla_flags": os.environ.get("XLA_FLAGS"),
                        "matmul_precision": jax.config.jax_default_matmul_precision,
                        "compilation_cache": jax.config.jax_compilation_cache_dir or os.environ.get("JAX_COMPILATION_CACHE_DIR"),
                        "command": "python -m experiments.bench " + " ".join(args.argv)}}
    def save():
        if args.out:
            os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
            common.write_json(args.out + ".json", results)
            common.write_atomic(args.out + ".md", train_markdown(results))

    for env_name in args.envs:
        env = make_bench_env(env_name)
        expert = dummy_expert(jax.random.PRNGKey(0), env.observation_size, env.action_size)
        # alpha does not change the work done; activation_coef adds a term to the reward discriminator's loss
        task = split_env_spec(env_name)[0]
        hp = (common.default_hparams(task) if task in common.ENV_DEFAULTS else HParams()).as_arrays()
        for n in args.num_envs:
            for n_seeds in args.seeds:
                raw = _bench_raw(env, env_name, n, n_seeds, steps, mesh, args.repeats, results)
                if args.stages and n_seeds == args.seeds[0]:
                    _bench_rollout(env, env_name, n, steps, args.unroll_length, args.repeats, results)
                    save()
                for algo in args.algos:
                    if args.stages and n_seeds == args.seeds[0] == 1:
                        _bench_stages(env, env_name, n, algo, hp, expert, args, results)
                    row = _bench_train_row(env, env_name, n, n_seeds, algo, raw, hp, expert, mesh, args, device)
                    base = next((r for r in results["rows"] if (r["env"], r["num_envs"], r["algo"], r["seeds"])
                                 == (env_name, n, algo, args.seeds[0])), row)
                    row["throughput_ratio_to_first_seeds"] = row["train_env_steps_per_s"] / base["train_env_steps_per_s"]
                    results["rows"].append(row)
                    print(f"{env_name:10s} N={n:6d} S={n_seeds:3d} {algo:8s} {row['train_env_steps_per_s']:12,.0f} "
                          f"env-steps/s  ratio {row['ratio_to_raw']:.2f}  x{row['throughput_ratio_to_first_seeds']:.2f} "
                          f"vs {args.seeds[0]} seed(s)  compile {row['compile_s']:.1f} s  "
                          f"peak {_fmt(row['peak_bytes_in_use'], ',d')} B", flush=True)
                    save()
    print(train_markdown(results), flush=True)
    save()
    return results


def main(argv=None) -> int:
    from experiments import common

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
                   help="comma-separated env names; brax:NAME is brax's own env on the mjx backend; NAME@PRESET "
                        "picks a physics preset (e.g. ant@standard; default fast)")
    e.add_argument("--num-envs", default="256,2048,8192,32768", help="comma-separated batch sizes")
    e.add_argument("--steps", type=int, default=100, help="steps per timed call (default 100)")
    e.add_argument("--repeats", type=int, default=3, help="timed calls; the median is reported (default 3)")
    e.add_argument("--json", default=None, help="also write the figures to this JSON file")
    t = sub.add_parser("train", help="training env-steps/s of each algo vs raw env stepping, compile time, memory")
    t.add_argument("--envs", default=None, help="comma-separated env names, NAME@PRESET for a physics preset "
                                                "(e.g. ant@standard; default hopper,ant,humanoid, fast physics)")
    t.add_argument("--num-envs", default=None, help="comma-separated env batch sizes N (default 2048,8192,32768)")
    t.add_argument("--algos", default=None, help="comma-separated methods (default cairl,gail,airl)")
    t.add_argument("--unroll-length", type=int, default=None, help="rollout steps per iteration (default 16)")
    t.add_argument("--iterations", type=int, default=None,
                   help="train iterations per timed call; raw stepping times unroll_length x this many steps (default 5)")
    t.add_argument("--repeats", type=int, default=None, help="timed calls after the first; the median is reported (default 3)")
    t.add_argument("--seeds", default="1",
                   help="comma-separated vmapped seed counts, each seed with N envs; rows report total steps/s "
                        "against the first count, e.g. 1,8 (default 1)")
    t.add_argument("--shard", choices=("none", "seeds", "envs"), default="none",
                   help="run over all local devices: split the seeds or each seed's env batch (default none)")
    t.add_argument("--out", default=None,
                   help="write OUT.json and OUT.md, rewritten after every row (default "
                        "docs/results/bench_train_<device>; 'none' writes nothing)")
    t.add_argument("--value-gp-coef", type=common.finite_float, default=None, metavar="C",
                   help="the value network's gradient penalty (config value_gp_coef; default 1e-4, 0 turns it off), "
                        "to measure what it costs")
    t.add_argument("--trace", default=None, metavar="DIR",
                   help="after each row's timed calls, run one more under jax.profiler.trace into DIR/<env>_<N>_<algo>_s<seeds> "
                        "(open with TensorBoard's profile plugin or xprof)")
    t.add_argument("--stages", action="store_true",
                   help="also time the acting stage alone (policy, env steps, auto-resets) per env and N, to split "
                        "the train step's overhead over raw stepping into acting and updates; and, with one seed, each "
                        "stage of the train step (act, reward update, policy update) per algo as its own program")
    t.add_argument("--quick", action="store_true",
                   help="a CPU smoke run: hopper, N=8, cairl, unroll 4, 1 iteration, 1 repeat (unless given)")
    b = sub.add_parser("brax-ppo", help="brax's own PPO on brax's env (mjx backend): train-steps/s, wall time, return")
    b.add_argument("--env", default="hopper", help="brax env name (default hopper)")
    b.add_argument("--num-envs", type=int, default=2048, help="parallel envs (default 2048)")
    b.add_argument("--timesteps", type=int, default=5_000_000, help="env steps to train (default 5,000,000)")
    b.add_argument("--evals", type=int, default=5, help="evaluations over the run, brax's num_evals (default 5)")
    b.add_argument("--unroll-length", type=int, default=5, help="brax's unroll_length (default 5)")
    b.add_argument("--batch-size", type=int, default=512, help="brax's batch_size (default 512)")
    b.add_argument("--num-minibatches", type=int, default=32, help="brax's num_minibatches (default 32)")
    b.add_argument("--json", default=None, help="also write the figures to this JSON file")
    g = sub.add_parser("merge", help="merge `bench train` JSON files (e.g. one command per env) into one record")
    g.add_argument("files", nargs="+", help="JSON files written by `bench train --out`")
    g.add_argument("--out", required=True, help="write OUT.json and OUT.md")
    args = p.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    from experiments import common

    if args.what == "merge":
        try:
            results = merge_train(args.files)
        except (OSError, ValueError, KeyError) as e:
            p.error(f"merge: {e}")
        out = os.path.splitext(args.out)[0] if args.out.endswith((".json", ".md")) else args.out
        common.write_json(out + ".json", results)
        common.write_atomic(out + ".md", train_markdown(results))
        print(train_markdown(results))
        return 0

    if args.what == "train":
        defaults = (dict(envs="hopper", num_envs="8", algos="cairl", unroll_length=4, iterations=1, repeats=1)
                    if args.quick else
                    dict(envs="hopper,ant,humanoid", num_envs="2048,8192,32768", algos="cairl,gail,airl",
                         unroll_length=16, iterations=5, repeats=3))
        for attr, value in defaults.items():
            if getattr(args, attr) is None:
                setattr(args, attr, value)
        args.envs = [x for x in args.envs.split(",") if x]
        args.algos = [x for x in args.algos.split(",") if x]
        try:
            args.num_envs = [int(x) for x in args.num_envs.split(",")]
        except ValueError:
            p.error(f"--num-envs: expected comma-separated integers, got {args.num_envs!r}")
        import envs_mjx
        from cairl_jax.methods import METHODS

        unknown = [x for x in args.envs if not _valid_spec(x)]
        if unknown:
            p.error(f"--envs: unknown {unknown}; valid: {', '.join(envs_mjx.ENV_NAMES)}, each optionally "
                    f"@{'/@'.join(envs_mjx.PHYSICS_PRESETS)}")
        bad = [a for a in args.algos if a not in METHODS or a == "bc"]
        if bad:
            p.error(f"--algos: unknown {bad}; valid: {', '.join(a for a in METHODS if a != 'bc')}")
        try:
            args.seeds = [int(x) for x in args.seeds.split(",")]
        except ValueError:
            p.error(f"--seeds: expected comma-separated integers, got {args.seeds!r}")
        if min(args.num_envs + args.seeds) < 1 or min(args.unroll_length, args.iterations, args.repeats) < 1:
            p.error("--num-envs, --unroll-length, --iterations, --repeats and --seeds must be >= 1")
        if args.value_gp_coef is not None and not args.value_gp_coef >= 0.0:
            p.error(f"--value-gp-coef: must be >= 0, got {args.value_gp_coef}")
        import jax

        if args.shard != "none":
            from cairl_jax import sharding

            m = sharding.mesh()
            try:
                for n in args.num_envs:
                    for n_seeds in args.seeds:
                        sharding.check_divisible(args.shard, m, seeds=n_seeds, num_envs=n)
            except ValueError as e:
                p.error(f"--shard {args.shard}: {e}")
        if args.out is None:
            args.out = os.path.join("docs", "results", f"bench_train_{_slug(jax.devices()[0].device_kind)}")
        elif args.out == "none":
            args.out = None
        elif args.out.endswith((".json", ".md")):
            args.out = os.path.splitext(args.out)[0]
        bench_train(args)
        return 0

    if args.what == "brax-ppo":
        if min(args.num_envs, args.timesteps, args.evals, args.unroll_length, args.batch_size, args.num_minibatches) < 1:
            p.error("--num-envs, --timesteps, --evals, --unroll-length, --batch-size and --num-minibatches must be >= 1")
        if (args.batch_size * args.num_minibatches) % args.num_envs:
            p.error(f"--batch-size x --num-minibatches ({args.batch_size * args.num_minibatches}) must be a multiple "
                    f"of --num-envs ({args.num_envs}), as brax's PPO requires")
        from brax import envs as brax_envs

        if args.env not in brax_envs._envs:
            p.error(f"--env: unknown brax env {args.env!r}; valid: {', '.join(sorted(brax_envs._envs))}")
        result = bench_brax_ppo(args)
        if args.json:
            common.write_json(args.json, result)
        return 0

    if args.what == "envs":
        args.envs = [x for x in args.envs.split(",") if x]
        try:
            args.num_envs = [int(x) for x in args.num_envs.split(",")]
        except ValueError:
            p.error(f"--num-envs: expected comma-separated integers, got {args.num_envs!r}")
        import envs_mjx

        unknown = [x for x in args.envs if not x.startswith("brax:") and not _valid_spec(x)]
        if unknown:
            p.error(f"--envs: unknown {unknown}; valid: {', '.join(envs_mjx.ENV_NAMES)} (each optionally "
                    f"@{'/@'.join(envs_mjx.PHYSICS_PRESETS)}) or brax:NAME")
        bench_envs(args, on_row=(lambda r: common.write_json(args.json, r)) if args.json else None)
        return 0
    from cairl_jax.methods import METHODS

    if args.env not in common.ENV_DEFAULTS:
        p.error(f"--env: unknown {args.env!r}; valid: {', '.join(common.ENV_DEFAULTS)}")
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
        common.write_json(args.json, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
