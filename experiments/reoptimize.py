"""Re-optimise a learned reward: train a fresh policy, from scratch, with the project's PPO on an
imitation run's frozen reward (its reward.npz), and score it on the true reward.

    python -m experiments.reoptimize runs/hopper-cairl_softplus-s0
    python -m experiments.reoptimize runs/hopper-airl-s0 --iterations 200 --evals 10
    python -m experiments.reoptimize runs/slope_hopper-cairl_softplus-s0 --theta 10   # the reward in another env

Inverse RL recovers a reward to use again; this is the test of it. Every seed's reward file of RUN
is re-optimised (one compiled program for all of them: the reward's parameters are its arguments),
in the run's env or another given with --env / --theta / --k, at the run's budget unless
--iterations says otherwise. The learner's per-step reward is what the run's policy was trained on
in form: CAIRL's alpha (r_theta - log(pi/u)) (its KL regulariser), and alpha (r - log pi) for AIRL's
g, GAIL's and FAIRL's rewards (entropy-regularised, as MaxEnt IRL re-optimises). Alongside, with the
same PPO settings and budget, PPO on the true reward (the experts' recipe: 0.1 x the env reward, no
regulariser; --no-oracle skips it), and the run's own policies, all evaluated in the same env with
the same keys.

Writes OUT (default RUN/reoptimize-<env>): reoptimize.json (per seed, the curves: true return,
length, success on goal tasks, against env steps), report.md (the table, command, device, date),
curves.png, and each re-optimised policy as policy_seed<i>.npz (`cairl_jax.load_policy`).
"""
from __future__ import annotations

import argparse
import dataclasses
import datetime
import functools
import json
import os
import shutil
import sys
import time

import jax
import numpy as np

import envs_mjx
from cairl_jax import console, multiseed, outputs, reoptimize, tasks
from cairl_jax.config import Config
from cairl_jax.policy_io import load_policy, save_policy
from cairl_jax.reward_io import load_reward
from experiments import common, flags


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.reoptimize", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", metavar="RUN", help="a finished run directory of experiments.run (with reward.npz)")
    p.add_argument("--env", default=None, help="task to re-optimise in (default: the run's); same observation and "
                                               "action sizes as the run's")
    p.add_argument("--theta", type=flags.finite_float, default=None, help="slope in degrees (slope tasks; default: the run's)")
    p.add_argument("--k", type=flags.finite_float, default=None, help="crippled legs' range factor (crippled_ant; default: the run's)")
    flags.add(p, "iterations", None, "as many as the run trained, the same env-step budget", what="PPO iterations")
    flags.add(p, "num_envs", None, "the run's")
    flags.add(p, "unroll_length", None, "the run's")
    p.add_argument("--evals", type=int, default=10,
                   help="evaluations of the true return along training, for the curves (default 10)")
    flags.add(p, "eval_episodes", None, "the run's", what="episodes per evaluation")
    p.add_argument("--no-oracle", action="store_true", help="skip PPO on the true reward")
    flags.add(p, "seed", 0)
    p.add_argument("--out", default=None, help="output directory (default RUN/reoptimize-<env>)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output directory")
    return p


def parse(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    path = os.path.join(args.run, "config.json")
    if not os.path.isfile(path):
        parser.error(f"RUN: {args.run} is not a run directory (no config.json)")
    try:
        with open(path) as f:
            saved = json.load(f)
        run_config = Config.from_dict(saved["config"])
        eval_path = os.path.join(args.run, "eval.json")
        with open(eval_path) as f:
            run_eval = json.load(f)
    except (OSError, ValueError, KeyError, TypeError) as e:
        parser.error(f"RUN: {args.run} is not a finished run directory ({type(e).__name__}: {e})")
    try:
        args.reward_files = outputs.run_artifacts(args.run, "reward")
        args.policy_files = outputs.run_artifacts(args.run, "policy")
        rewards = [load_reward(p) for p in args.reward_files]
    except ValueError as e:
        parser.error(f"RUN: {e}")
    for path, reward in zip(args.reward_files, rewards):  # the env wrapper hands the reward (s, a) only
        more = [k for k in reward.metadata.get("reads", ()) if k not in ("obs", "action")]
        if more:
            parser.error(f"RUN: {path}: its reward reads {', '.join(more)} besides (s, a); re-optimising it needs "
                         "a reward of the state and action alone")
    for flag in ("iterations", "num_envs", "unroll_length", "evals", "eval_episodes"):
        v = getattr(args, flag)
        if v is not None and v < 1:
            parser.error(f"--{flag.replace('_', '-')} must be >= 1, got {v}")
    args.env = args.env or run_config.env
    if args.env not in envs_mjx.ENV_NAMES:
        parser.error(f"--env: unknown task {args.env!r}; valid: {', '.join(envs_mjx.ENV_NAMES)}")
    env_params = _env_params(parser, args, run_config)
    try:
        env = envs_mjx.make(args.env, **env_params)
    except ValueError as e:
        parser.error(f"--env: {e}")
    meta = rewards[0].metadata
    if (env.observation_size, env.action_size) != (meta["observation_size"], meta["action_size"]):
        parser.error(f"--env: {args.env} has observation/action sizes {env.observation_size}/{env.action_size}, the "
                     f"run's reward {meta['observation_size']}/{meta['action_size']}")
    iterations = args.iterations or int(run_eval.get("iterations_done", run_config.num_iterations))
    args.config = dataclasses.replace(
        run_config, env=args.env, env_params=tuple(env_params.items()), num_iterations=iterations,
        num_envs=args.num_envs or run_config.num_envs, unroll_length=args.unroll_length or run_config.unroll_length)
    try:
        args.config.validate()
    except ValueError as e:
        parser.error(str(e))
    args.evals = min(args.evals, iterations)
    args.eval_episodes = args.eval_episodes or int(saved.get("args", {}).get("eval_episodes") or 20)
    args.hparams = saved.get("hparams", {})
    args.out = args.out or os.path.join(args.run, f"reoptimize-{args.env}")
    if os.path.exists(args.out) and not args.overwrite:
        parser.error(f"--out: {args.out} exists; pass --overwrite or choose another --out")
    common.check_output_dir(parser, "out", args.out)
    return args, rewards


def _env_params(parser, args, run_config) -> dict:
    """The env params to re-optimise in: the run's (in the run's task), its physics preset, and the flags'."""
    task_params = envs_mjx.params(args.env)
    env_params = dict(run_config.env_params) if args.env == run_config.env else {}
    if "physics" in task_params and "physics" not in env_params:
        env_params["physics"] = dict(run_config.env_params).get("physics", "fast")
    for name in ("theta", "k"):
        value = getattr(args, name)
        if value is not None:
            if name not in task_params:
                parser.error(f"--{name}: {args.env} has no parameter {name!r}; its parameters: {', '.join(task_params)}")
            env_params[name] = value
    return env_params


def main(argv=None) -> int:
    args, rewards = parse(argv)
    config, kind = args.config, rewards[0].kind
    env = multiseed.make_env(config)
    progs = reoptimize.programs(config, args.hparams, rewards, args.eval_episodes, args.seed)
    chunks = reoptimize.even_chunks(config.num_iterations, args.evals)
    work = args.out + ".partial"
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    started = time.perf_counter()
    jobs = [(f"{kind} reward, seed {i}", i) for i in range(len(rewards))] + ([] if args.no_oracle else [("true reward", None)])
    results = {"learned": [], "oracle": None}
    try:
        for j, (label, i) in enumerate(jobs):
            key = jax.random.PRNGKey(args.seed)  # every learner starts from the same policy and envs
            if i is None:
                state, step = progs.init_oracle(key), progs.run_oracle
            else:
                rp, rs = rewards[i].params, rewards[i].obs_stats
                state, step = progs.init_learner(rp, rs, key), functools.partial(progs.run_learner, rp, rs)

            def progress(point, j=j, label=label):
                spent = time.perf_counter() - started
                finished = j * config.num_iterations + point["iteration"]
                what = f"success {point['success']:.3f}" if "success" in point else f"true return {point['return']:.1f}"
                print(f"\rreoptimize {label}: iteration {point['iteration']}/{config.num_iterations}, {what}, "
                      f"{spent:.0f} s, ETA {spent / finished * (config.num_iterations * len(jobs) - finished):.0f} s",
                      end="", file=sys.stderr, flush=True)

            state, curve = reoptimize.train_curve(state, step, progs.score, chunks, config.batch_size, progress)
            print(file=sys.stderr)
            entry = {"label": label, "final": curve[-1], "curve": curve}
            if i is None:
                results["oracle"] = entry
                continue
            results["learned"].append({**entry, "reward_file": args.reward_files[i]})
            _save_policy(args, env, state, args.reward_files[i], curve[-1], os.path.join(work, f"policy_seed{i}.npz"),
                         argv)
        results["imitation"] = {"policy_files": args.policy_files, "per_seed": [
            progs.score(p.params, p.obs_stats) for p in map(load_policy, args.policy_files)]}
        record = {"run": args.run, "env": args.env, "env_params": dict(config.env_params), "kind": kind,
                  "algo": rewards[0].metadata["algo"], "regulariser": reoptimize.regulariser_of(rewards[0]).__name__, "alpha": progs.alpha,
                  "iterations": config.num_iterations, "env_steps": config.num_iterations * config.batch_size,
                  "eval_episodes": args.eval_episodes, "command": _command(argv), "device": _device(),
                  "date": datetime.date.today().isoformat(), "seconds": time.perf_counter() - started, **results}
        lines = _write(record, work, args.env in tasks.GOAL_TASKS)
        if os.path.exists(args.out):
            shutil.rmtree(args.out)
        os.replace(work, args.out)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    print("\n".join(lines[2:]))
    print(f"wrote {args.out}")
    return 0


def _save_policy(args, env, state, reward_file, final, path, argv) -> None:
    c = args.config
    save_policy(path, state.params["policy"], state.obs_stats,
                {"env": args.env, "env_params": dict(c.env_params), "policy": c.policy, "num_modes": c.num_modes,
                 "policy_std": c.policy_std,
                 "hidden": list(c.hidden), "observation_size": env.observation_size, "action_size": env.action_size,
                 "reward_file": reward_file, "eval_return_mean": final["return"], "command": _command(argv),
                 "date": datetime.date.today().isoformat(), "device": _device()})


def _write(record: dict, directory: str, goal_task: bool) -> list:
    """reoptimize.json, report.md and curves.png in `directory`; returns the report's lines."""
    outputs.write_json(os.path.join(directory, "reoptimize.json"), record)
    lines = report(record)
    outputs.write_atomic(os.path.join(directory, "report.md"), "\n".join(lines) + "\n")
    _plot(record, os.path.join(directory, "curves.png"), goal_task)
    return lines


def _command(argv) -> str:
    return "python -m experiments.reoptimize " + " ".join(sys.argv[1:] if argv is None else argv)


def _device() -> str:
    d = jax.devices()[0]
    return d.device_kind if d.platform != "cpu" else f"CPU, {os.cpu_count()} cores, jax {jax.__version__}"


def _stats(values, digits: int) -> str:
    v = np.asarray(values, np.float64)
    return f"{v.mean():.{digits}f} ± {v.std():.{digits}f}"


def report(record: dict) -> list:
    """The table of report.md: true return (and success on goal tasks) of the imitation run's
    policies, of fresh policies trained on its learned reward, and of PPO on the true reward."""
    goal = "success" in record["imitation"]["per_seed"][0]
    cols = ["true return", "episode length"] + (["success"] if goal else ["distance"])
    key = ["return", "length"] + (["success"] if goal else ["distance"])

    def row(name, finals):
        return f"| {name} | {len(finals)} | " + " | ".join(_stats([f[k] for f in finals], 3 if k == "success" else 1) for k in key) + " |"

    lines = [f"# Re-optimising the {record['algo']} run's reward in {record['env']}", "",
             f"`{record['command']}` ({record['device']}, {record['date']}); {record['iterations']} PPO iterations "
             f"= {record['env_steps']:,} env steps per policy, {record['eval_episodes']} evaluation episodes each "
             f"(sampled actions, mean ± std over seeds).", "",
             f"| policy | seeds | {' | '.join(cols)} |", "|---|---|" + "---|" * len(cols),
             row(f"the imitation run's ({record['algo']})", record["imitation"]["per_seed"]),
             row(f"PPO on its learned reward ({record['kind']}, {record['regulariser']} regulariser, "
                 f"alpha {record['alpha']:g})", [e["final"] for e in record["learned"]])]
    if record["oracle"] is not None:
        lines.append(row(f"PPO on the true reward (x{reoptimize.ORACLE_REWARD_SCALE:g})", [record["oracle"]["final"]]))
    lines += ["", "Curves of the true return against env steps: curves.png; numbers: reoptimize.json."]
    return lines


def _plot(record: dict, path: str, goal_task: bool) -> None:
    from cairl_jax import plots  # matplotlib: only when the curves are drawn

    metric = "success" if goal_task else "return"
    curves = {f"{e['label']}": ([p["env_steps"] for p in e["curve"]], [p[metric] for p in e["curve"]])
              for e in record["learned"] + ([record["oracle"]] if record["oracle"] else [])}
    plots.curves_against_steps(curves, path, f"true {metric}", f"re-optimised in {record['env']}")


if __name__ == "__main__":
    sys.exit(console.command_status(main))
