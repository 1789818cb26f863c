"""`bench brax-ppo`: brax's own PPO on brax's env (mjx backend), the speed reference."""
from __future__ import annotations

import datetime
import functools
import time

import jax
import numpy as np

from cairl_jax import outputs


def _shim_device_put_replicated(jax) -> bool:
    """brax.training replicates its state with jax.device_put_replicated (removed in JAX 0.11):
    give it back as a stack over the devices, placed on them. Returns True where it was missing."""
    if hasattr(jax, "device_put_replicated"):
        return False
    def device_put_replicated(x, devices):
        # One copy per device along a new leading axis, that axis split over the devices (what pmap takes).
        sharding = jax.sharding.NamedSharding(jax.sharding.Mesh(np.array(devices), ("d",)), jax.sharding.PartitionSpec("d"))
        return jax.tree_util.tree_map(lambda a: jax.device_put(np.stack([np.asarray(a)] * len(devices)), sharding), x)

    jax.device_put_replicated = device_put_replicated
    return True


def bench_brax_ppo(args) -> dict:
    """brax's PPO on brax's `args.env` (mjx backend): train-steps/s, wall time, final return."""
    shimmed = _shim_device_put_replicated(jax)
    from brax import envs as brax_envs  # brax: optional; imported after the shim
    from brax.training.agents.ppo import train as brax_ppo  # brax: optional; imported after the shim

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


def add_parser(sub) -> None:
    b = sub.add_parser("brax-ppo", help="brax's own PPO on brax's env (mjx backend): train-steps/s, wall time, return")
    b.add_argument("--env", default="hopper", help="brax env name (default hopper)")
    b.add_argument("--num-envs", type=int, default=2048, help="parallel envs (default 2048)")
    b.add_argument("--timesteps", type=int, default=5_000_000, help="env steps to train (default 5,000,000)")
    b.add_argument("--evals", type=int, default=5, help="evaluations over the run, brax's num_evals (default 5)")
    b.add_argument("--unroll-length", type=int, default=5, help="brax's unroll_length (default 5)")
    b.add_argument("--batch-size", type=int, default=512, help="brax's batch_size (default 512)")
    b.add_argument("--num-minibatches", type=int, default=32, help="brax's num_minibatches (default 32)")
    b.add_argument("--json", default=None, help="also write the figures to this JSON file")
    b.set_defaults(run=run)


def run(args, p) -> int:
    if min(args.num_envs, args.timesteps, args.evals, args.unroll_length, args.batch_size, args.num_minibatches) < 1:
        p.error("--num-envs, --timesteps, --evals, --unroll-length, --batch-size and --num-minibatches must be >= 1")
    if (args.batch_size * args.num_minibatches) % args.num_envs:
        p.error(f"--batch-size x --num-minibatches ({args.batch_size * args.num_minibatches}) must be a multiple "
                f"of --num-envs ({args.num_envs}), as brax's PPO requires")
    from brax import envs as brax_envs  # brax: the optional benchmark reference

    if args.env not in brax_envs._envs:
        p.error(f"--env: unknown brax env {args.env!r}; valid: {', '.join(sorted(brax_envs._envs))}")
    result = bench_brax_ppo(args)
    if args.json:
        outputs.write_json(args.json, result)
    return 0
