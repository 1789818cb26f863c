"""`bench train`: training env-steps/s of each method against raw stepping, compile time, memory;
`bench merge`: join `train` records into one table."""
from __future__ import annotations

import datetime
import json
import os
import time
from importlib.metadata import version

import jax
import jax.numpy as jnp
import numpy as np

import envs_mjx
from cairl_jax import multiseed, normalization, outputs, rollout, sharding, tasks
from cairl_jax.config import Config, HParams
from cairl_jax.methods import METHODS
from cairl_jax.train import make_policy, make_trainer
from experiments import flags
from experiments.bench.timing import (_fmt, _memory, _program_memory, _slug, _stepper, _time_calls, _valid_spec,
                                        dummy_expert, make_bench_env, split_env_spec)


def train_markdown(results: dict) -> str:
    meta = results["meta"]
    commands = meta.get("commands") or [meta["command"]]
    seeds = meta["seeds"] if isinstance(meta["seeds"], list) else [meta["seeds"]]
    lines = ["# Training throughput (`python -m experiments.bench train`)", "",
             *[f"- `{c}`" for c in commands], "",
             f"{meta['device']} x{meta['devices_used']} ({meta['platform']}), jax {meta['jax']}, mujoco {meta['mujoco']}, "
             f"mujoco-mjx {meta['mujoco_mjx']}, {meta['date']}. shard={meta['shard']}, seeds={','.join(map(str, seeds))}, "
             f"unroll_length={meta['unroll_length']}, {meta['iterations']} iterations per timed call, median of "
             f"{meta['repeats']} calls; policy gaussian, 2x256 networks, dummy expert of random numbers."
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
             "Update: PPO epochs x minibatches, and the rollouts the discriminators draw from (the task's own "
             "shape; records without it were measured at Config's).", "",
             "| env | N | algo | update | seeds | train env-steps/s | raw env-steps/s | train/raw | vs first seeds "
             "| compile s | peak mem GiB | program mem GiB |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    config_shape = {k: getattr(Config(), k) for k in tasks.UPDATE_SHAPE}
    gib = lambda b: None if b is None else b / 2 ** 30
    for r in results["rows"]:
        prog = (r.get("program_memory") or {}).get("total_bytes")
        u = r.get("update_shape", config_shape)
        lines.append(f"| {r['env']} | {r['num_envs']} | {r['algo']} | {u['ppo_epochs']} x {u['ppo_minibatches']}, "
                     f"{u['disc_rollouts']} | {r['seeds']} | {r['train_env_steps_per_s']:,.0f} | "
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


def _train_config(env_name: str, algo: str, n: int, args):
    """The Config that `bench train` times: N envs, --unroll-length, --iterations, a Gaussian policy, the
    task's own update shape (`tasks.UPDATE_SHAPE`: PPO epochs x minibatches, the discriminators' steps and
    rollouts, as its runs train), and --value-gp-coef where given. env_name may carry '@PRESET'."""
    extra = {} if args.value_gp_coef is None else {"value_gp_coef": args.value_gp_coef}
    name, params = split_env_spec(env_name)
    shape = {k: tasks.env_defaults(name)[k] for k in tasks.UPDATE_SHAPE} if name in tasks.ENV_DEFAULTS else {}
    return Config(env=name, algo=algo, num_envs=n, unroll_length=args.unroll_length, num_iterations=args.iterations,
                  policy="gaussian", env_params=tuple(params.items()), **shape, **extra)


def _bench_stages(env, env_name: str, n: int, algo: str, hp, expert, args, results: dict) -> dict:
    """Milliseconds per iteration of each stage of one seed's train step, each stage its own jitted
    program (`Trainer.stages`): acting (rollout, normaliser, log-probs), the reward estimator's update
    and relabel, the policy update (GAE, PPO epochs). Their sum need not equal the fused step: the
    fused program is one XLA computation, and it runs under the seed vmap of `_bench_train_row`."""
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
    shard = None if args.shard == "none" else args.shard
    config = _train_config(env_name, algo, n, args)
    trainer, seed_keys, init, run = multiseed.make_seed_functions(config, n_seeds, shard=shard, env=env,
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
        outputs.write_atomic(os.path.join(trace_dir, "program.hlo.txt"), compiled.as_text())
    steps = n_seeds * config.batch_size * args.iterations
    sps = steps / wall
    return {"env": env_name, "num_envs": n, "algo": algo, "seeds": n_seeds, "shard": args.shard,
            "unroll_length": args.unroll_length, "iterations": args.iterations, "env_steps_per_call": steps,
            "update_shape": {k: getattr(config, k) for k in tasks.UPDATE_SHAPE},
            "wall_s": wall, "all_s": all_s, "train_env_steps_per_s": sps, "raw_env_steps_per_s": raw,
            "ratio_to_raw": sps / raw, "compile_s": first_call - wall, "aot_compile_s": aot_compile,
            "first_call_s": first_call, "init_first_call_s": init_first, **_memory(device),
            "program_memory": _program_memory(compiled), "trace_dir": trace_dir}


def _train_meta(args, device, n_dev) -> dict:
    """What a bench train result was measured with: versions, device, settings, command."""
    import mujoco  # mujoco: the optional mjx extra (bench --help imports this module)

    try:
        mjx_version = version("mujoco-mjx")
    except Exception:
        mjx_version = None
    return {"date": datetime.date.today().isoformat(), "jax": jax.__version__,
            "jaxlib": getattr(__import__("jaxlib"), "__version__", None), "mujoco": mujoco.__version__,
            "mujoco_mjx": mjx_version, "device": str(device.device_kind), "platform": device.platform,
            "devices_used": n_dev, "shard": args.shard, "seeds": args.seeds,
            "unroll_length": args.unroll_length, "iterations": args.iterations, "repeats": args.repeats,
            "value_gp_coef": args.value_gp_coef,  # None: the config's default (1e-4)
            # settings that change the compiled program without changing our code
            "xla_flags": os.environ.get("XLA_FLAGS"),
            "matmul_precision": jax.config.jax_default_matmul_precision,
            "compilation_cache": jax.config.jax_compilation_cache_dir or os.environ.get("JAX_COMPILATION_CACHE_DIR"),
            "command": "python -m experiments.bench " + " ".join(args.argv)}


def bench_train(args) -> dict:
    """Training env-steps/s of each algo (the whole train step) against raw stepping, per env and N."""
    shard = None if args.shard == "none" else args.shard
    mesh = None if shard is None else sharding.mesh()
    n_dev = 1 if mesh is None else sharding.num_devices(mesh)
    device = jax.devices()[0]
    steps = args.unroll_length * args.iterations
    results = {"raw_steps": steps, "rows": [], "raw": [], "rollout": [], "meta": _train_meta(args, device, n_dev)}

    def save():
        if args.out:
            os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
            outputs.write_json(args.out + ".json", results)
            outputs.write_atomic(args.out + ".md", train_markdown(results))

    for env_name in args.envs:
        env = make_bench_env(env_name)
        expert = dummy_expert(jax.random.PRNGKey(0), env.observation_size, env.action_size)
        # alpha does not change the work done; activation_coef adds a term to the reward discriminator's loss
        task = split_env_spec(env_name)[0]
        hp = (tasks.default_hparams(task) if task in tasks.ENV_DEFAULTS else HParams()).as_arrays()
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


def add_parser(sub) -> None:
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
    t.add_argument("--value-gp-coef", type=flags.finite_float, default=None, metavar="C",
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
    t.set_defaults(run=run)


def run(args, p) -> int:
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
    if args.shard != "none":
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


def add_merge_parser(sub) -> None:
    g = sub.add_parser("merge", help="merge `bench train` JSON files (e.g. one command per env) into one record")
    g.add_argument("files", nargs="+", help="JSON files written by `bench train --out`")
    g.add_argument("--out", required=True, help="write OUT.json and OUT.md")
    g.set_defaults(run=run_merge)


def run_merge(args, p) -> int:
    try:
        results = merge_train(args.files)
    except (OSError, ValueError, KeyError) as e:
        p.error(f"merge: {e}")
    out = os.path.splitext(args.out)[0] if args.out.endswith((".json", ".md")) else args.out
    outputs.write_json(out + ".json", results)
    outputs.write_atomic(out + ".md", train_markdown(results))
    print(train_markdown(results))
    return 0
