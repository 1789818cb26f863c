"""Train an expert with the project's own PPO on the environment's ground-truth reward.

    python -m experiments.expert --env hopper            # GPU recommended
    python -m experiments.expert --env hopper --num-envs 128 --iterations 20   # a CPU smoke run
    # an oracle: PPO on a transfer task's true reward, at the imitation runs' sizes
    python -m experiments.expert --env crippled_ant --num-envs 512 --ppo-epochs 3 --ppo-minibatches 5 --lr 1e-4 --out /tmp/oracle.npz
    # one of the multi-goal Ant's uni-modal experts (App. C.1): rewarded for walking to goal 2 only
    python -m experiments.expert --env multigoal_ant --goal 2 --seed 1   # -> experts/multigoal_ant-goal2-seed1.npz

On a transfer task (slope_hopper, slope_walker2d, crippled_ant) it is the oracle of Fig. 5: PPO on
the target env's own reward, which the imitation methods never see. There --out is required
(experts/ holds only the source envs' experts) and --iterations defaults to the task's
`experiments.run` budget. On multigoal_ant, --goal G trains in the task with the speed towards goal G
as reward (its episodes still end at any goal); `experiments.demos` merges such experts' episodes,
recorded in the multi-goal task itself, into the multi-modal demo set.

The trainer is the same one-jit `train_step` the imitation methods use, with the reward
estimator `env_reward()` (r = alpha * r_env, alpha = --reward-scale) and a tanh-Gaussian policy.
Writes the run under runs/expert-<env>-<time>/ (metrics.jsonl, checkpoints/, learning_curves.png,
eval.json; runs/.expert-<env>-<time>.partial until it finishes, where Ctrl-C or SIGTERM stops it
after the current chunk with a checkpoint, exit 130 / 143, as `experiments.run` does) and the policy file --out (default experts/<env>.npz), which `experiments.demos` and
`experiments.run` read. The policy file is written only after training and evaluation finished
with finite values; an existing one is replaced only with --overwrite. It holds the better, by
evaluation, of the final policy and the one of the chunk with the best mean training return
(PPO's return can fall back after a peak); its metadata says which ("policy_chosen"). Evaluation runs
--eval-episodes episodes with the mean action (by which the kept policy is chosen: demos use it)
and as many with sampled actions, and reports both with their falls.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time

import jax
import numpy as np

import envs_mjx
from cairl_jax import console, multiseed, outputs, rollout
from cairl_jax.config import Config, HParams
from cairl_jax.methods import ENV_REWARD
from cairl_jax.policy_io import save_policy
from cairl_jax.types import zero_transitions
from experiments import common, flags
from cairl_jax.rundir import RunDirectory, RunInUse, partial_dir

# PPO settings for the locomotion experts; iterations * num_envs * unroll_length env steps.
EXPERT_ENVS = ("hopper", "walker2d", "halfcheetah", "ant", "humanoid")
# Transfer tasks: PPO on the target env's true reward, a reference for the imitation runs (no expert).
ORACLE_ENVS = ("slope_hopper", "slope_walker2d", "crippled_ant")
# Goal tasks whose experts are uni-modal, one per goal (--goal); their demos are merged (experiments.demos).
GOAL_EXPERT_ENVS = ("multigoal_ant",)
EXPERT_DEFAULTS = {
    "hopper": dict(iterations=300),
    "walker2d": dict(iterations=400),
    "halfcheetah": dict(iterations=300),
    "ant": dict(iterations=400),
    "humanoid": dict(iterations=600),
    "multigoal_ant": dict(iterations=300),
    # the transfer tasks' oracles: the iterations of experiments.run's budget when it trained 512 envs x 32
    # steps (docs/results/fig5_gpu), at this command's own PPO shape
    "slope_hopper": dict(iterations=300),
    "slope_walker2d": dict(iterations=900),
    "crippled_ant": dict(iterations=300),
}
TRAINABLE_ENVS = EXPERT_ENVS + GOAL_EXPERT_ENVS + ORACLE_ENVS


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.expert", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", required=True, help=f"source task, one of {', '.join(EXPERT_ENVS)}; a goal task's "
                                                f"uni-modal expert, {', '.join(GOAL_EXPERT_ENVS)} (needs --goal); or a "
                                                f"transfer task for the oracle, one of {', '.join(ORACLE_ENVS)} (needs --out)")
    p.add_argument("--goal", type=int, default=None, metavar="G",
                   help=f"{', '.join(GOAL_EXPERT_ENVS)} only (required there): the goal index whose speed is the "
                        "reward (default out: experts/<env>-goal<G>-seed<SEED>.npz)")
    flags.add(p, "iterations", None, "per env: " + ", ".join(f"{k} {v['iterations']}" for k, v in EXPERT_DEFAULTS.items()),
              what="PPO iterations")
    flags.add(p, "num_envs", 2048)
    flags.add(p, "unroll_length", 32)
    p.add_argument("--ppo-epochs", type=int, default=4, help="passes over each rollout (default 4)")
    p.add_argument("--ppo-minibatches", type=int, default=16, help="minibatches per pass (default 16)")
    p.add_argument("--lr", type=flags.finite_float, default=3e-4, help="policy/value learning rate (default 3e-4)")
    p.add_argument("--reward-scale", type=flags.finite_float, default=0.1,
                   help="PPO reward = scale * env reward; keeps value targets O(10) (default 0.1)")
    p.add_argument("--time-budget", type=flags.finite_float, default=None, metavar="SECONDS",
                   help="stop training at the first chunk boundary after SECONDS of wall time (compile "
                        "included), then evaluate and write the policy as usual (default: no limit)")
    flags.add(p, "seed", 0)
    flags.add(p, "physics", "fast")
    flags.add(p, "eval_episodes", 64, what="final evaluation episodes, with mean actions and as many sampled")
    flags.add(p, "chunk", 10)
    p.add_argument("--checkpoint-every", type=int, default=5, help="checkpoint every K chunks (default 5; last 3 kept)")
    p.add_argument("--out", default=None, help="policy file to write (default experts/<env>.npz)")
    p.add_argument("--runs", default="runs", help="parent directory of the run directory (default runs)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.add_argument("--no-plots", action="store_true", help="skip learning_curves.png")
    return p


def parse(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.env not in TRAINABLE_ENVS:
        parser.error(f"--env: {args.env!r} has no expert recipe; valid choices: {', '.join(TRAINABLE_ENVS)}")
    if args.env in ORACLE_ENVS and args.out is None:
        parser.error(f"--out: required for the transfer task {args.env} (experts/ holds the source envs' experts only)")
    if (args.goal is None) == (args.env in GOAL_EXPERT_ENVS):
        parser.error(f"--goal: required for {args.env}, one expert per goal" if args.goal is None else
                     f"--goal: only {', '.join(GOAL_EXPERT_ENVS)} take a goal, not {args.env}")
    common.check_physics_flag(parser, args.physics)
    if args.goal is not None:
        if args.goal < 0:
            parser.error(f"--goal: a uni-modal expert's goal index is >= 0, got {args.goal}")
        try:
            envs_mjx.make(args.env, goal=args.goal)
        except ValueError as e:
            parser.error(f"--goal: {e}")
    try:
        envs_mjx.make(args.env, physics=args.physics)
    except ValueError as e:
        parser.error(f"--physics: {e}")
    if args.iterations is None:
        args.iterations = EXPERT_DEFAULTS[args.env]["iterations"]
    for flag in ("iterations", "num_envs", "unroll_length", "ppo_epochs", "ppo_minibatches", "eval_episodes",
                 "chunk", "checkpoint_every"):
        if getattr(args, flag) < 1:
            parser.error(f"--{flag.replace('_', '-')} must be >= 1, got {getattr(args, flag)}")
    if args.time_budget is not None and not args.time_budget > 0:
        parser.error(f"--time-budget must be > 0 seconds, got {args.time_budget}")
    for flag in ("lr", "reward_scale"):
        if not getattr(args, flag) > 0:
            parser.error(f"--{flag.replace('_', '-')} must be > 0, got {getattr(args, flag)}")
    args.out = args.out or os.path.join("experts", f"{args.env}.npz" if args.goal is None else
                                        f"{args.env}-goal{args.goal}-seed{args.seed}.npz")
    if os.path.exists(args.out) and not args.overwrite:
        parser.error(f"--out: {args.out} exists; pass --overwrite to replace it")
    common.check_output_file(parser, "out", args.out, make_parent=True)
    common.check_output_dir(parser, "runs", args.runs)
    return args


def expert_config(args):
    config = Config(env=args.env, algo="env_reward", num_envs=args.num_envs, unroll_length=args.unroll_length,
                    num_iterations=args.iterations, ppo_epochs=args.ppo_epochs, ppo_minibatches=args.ppo_minibatches,
                    policy="gaussian", env_params=_env_params(args))
    return config, HParams(alpha=args.reward_scale, policy_lr=args.lr)


def _env_params(args) -> tuple:
    """The trained-in env's params: the physics preset, and a goal expert's goal."""
    return (("physics", args.physics),) + ((("goal", args.goal),) if args.goal is not None else ())


def main(argv=None) -> int:
    args = parse(argv)
    config, hparams = expert_config(args)
    env = multiseed.make_env(config)
    try:
        rd = RunDirectory(_new_run_dir(args.runs, f"expert-{args.env}-{time.strftime('%Y%m%d-%H%M%S')}"))
    except RunInUse as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    with rd:
        code = _train_and_ship(args, argv, config, hparams, env, rd)
    return rd.exit_code if rd.exit_code is not None else code


def _new_run_dir(runs: str, name: str) -> str:
    """<runs>/<name>, or <runs>/<name>-<i> where a run, finished or partial, already has that name."""
    path, i = os.path.join(runs, name), 1
    while os.path.exists(path) or os.path.exists(partial_dir(path)):
        path, i = os.path.join(runs, f"{name}-{i}"), i + 1
    return path


class _Best:
    """On the host: the policy of the chunk with the best mean training return (PPO's return can
    fall back after a peak; the one kept is whichever of it and the final one evaluates better)."""

    def __init__(self):
        self.ret, self.iteration, self.policy, self.obs_stats = -float("inf"), 0, None, None

    def __call__(self, done, states, metrics):
        chunk_return = np.asarray(metrics["episode_return"])
        if np.isfinite(chunk_return).any() and np.nanmean(chunk_return) > self.ret:
            self.ret, self.iteration = float(np.nanmean(chunk_return)), done
            self.policy, self.obs_stats = jax.device_get(states.params["policy"]), jax.device_get(states.obs_stats)


def _train_and_ship(args, argv, config, hparams, env, rd) -> int:
    """Trains in the run directory `rd`, evaluates, writes eval.json and the policy file; the exit code."""
    from cairl_jax import plots  # matplotlib: only when a figure is written

    # The trainer samples "expert" rows every step; PPO on the env reward ignores them.
    dummy = zero_transitions(2, env.observation_size, env.action_size)
    fns = multiseed.make_seed_functions(config, 1, args.seed, env=env, method=ENV_REWARD)
    meta = {"run_config": {**outputs.config_dict(config, hparams), "argv": sys.argv[1:] if argv is None else list(argv)}}
    outputs.write_json(rd.path("config.json"), meta["run_config"])
    rd.open_store()
    history, best = {}, _Best()

    def on_chunk(first, metrics):
        for k, v in metrics.items():
            history.setdefault(k, []).append(np.asarray(v))

    trainer, states, wall = multiseed.train_seeds(
        config, hparams, dummy, 1, args.seed, args.chunk, on_chunk, label=f"expert {args.env}", functions=fns, progress_metric="episode_return", cancelled=rd.cancelled,
        after_chunk=rd.after_chunk(meta, config.num_iterations, args.chunk, args.checkpoint_every, args.time_budget,
                                   on_finite=best))
    hist = {k: np.concatenate(v, axis=1) for k, v in history.items()}
    with open(rd.path("metrics.jsonl"), "w") as f:
        for i in range(hist["episode_return"].shape[1]):
            f.write(json.dumps({"iteration": i + 1, **{k: outputs.finite_or_none(v[0, i]) for k, v in hist.items()}}) + "\n")
    code = rd.stopped_early()
    if code is not None:
        print(f"no policy file written; the run is in {rd.work_dir}", file=sys.stderr)
        return code
    rd.stop_at_once()
    states, result = console.interruptibly(_choose_and_evaluate, args, env, trainer, states, best, rd.done,
                                          cancelled=rd.cancelled, status="evaluating")
    result.update(train_seconds=wall, env_steps=rd.done * config.batch_size,
                  env_steps_per_s=rd.done * config.batch_size / wall)
    outputs.write_json(rd.path("eval.json"), result)
    if not args.no_plots:
        plots.learning_curves(hist, rd.path("learning_curves.png"))
    _save_expert(args, argv, config, env, states, result, rd.done)
    rd.finish()
    print(f"expert {args.env} ({args.physics} physics): return {result['return_mean']:.1f} ± {result['return_std']:.1f} "
          f"sampled ({result['falls']} falls), {result['mean_action_return_mean']:.1f} with mean actions "
          f"({result['mean_action_falls']} falls) over {result['episodes']} episodes (length {result['length_mean']:.0f}), "
          f"{result['env_steps']} env steps in {wall:.1f}s; wrote {args.out} and {rd.final_dir}"
          + (f"; goal {args.goal} reached in {result['mean_action_goal_reached']:.0%} (mean actions), "
             f"{result['goal_reached']:.0%} (sampled)" if args.goal is not None else ""))
    return 0


def _choose_and_evaluate(args, env, trainer, states, best, done):
    """(states, eval.json's numbers) of the policy kept: the final one or the best-training-return
    one, whichever does better with mean actions (the demos are drawn with them)."""
    eval_key = jax.random.PRNGKey(20_000 + args.seed)
    e = args.eval_episodes
    use_mean = np.arange(2 * e) < e  # mean-action and sampled episodes in one compiled program

    @jax.jit
    def evaluate(st):
        return rollout.evaluate(env, trainer.policy, st.params["policy"], st.obs_stats, eval_key, 2 * e,
                                env.episode_length, use_mean)

    def both(st):
        ev = jax.device_get(evaluate(jax.tree_util.tree_map(lambda x: x[0], st)))
        return ({k: np.asarray(v)[:e] for k, v in ev.items() if k != "positions"},
                {k: np.asarray(v)[e:] for k, v in ev.items() if k != "positions"})

    ev_mean, ev = both(states)
    chosen, chosen_at = "final", done
    if best.policy is not None and best.iteration != done:
        best_states = states._replace(params={**states.params, "policy": best.policy}, obs_stats=best.obs_stats)
        best_mean, best_sampled = both(best_states)
        print(f"evaluation (mean actions): final policy {np.mean(ev_mean['return']):.1f}, best-training-return "
              f"policy (iteration {best.iteration}) {np.mean(best_mean['return']):.1f}", file=sys.stderr)
        if np.mean(best_mean["return"]) > np.mean(ev_mean["return"]):
            states, ev_mean, ev, chosen, chosen_at = best_states, best_mean, best_sampled, "best training return", \
                best.iteration
    ret = ev["return"]
    result = {"return_mean": float(np.mean(ret)), "return_std": float(np.std(ret)),
              "length_mean": float(np.mean(ev["length"])), "falls": _falls(ev),
              "mean_action_return_mean": float(np.mean(ev_mean["return"])),
              "mean_action_return_std": float(np.std(ev_mean["return"])),
              "mean_action_falls": _falls(ev_mean),
              "episodes": int(ret.size), "policy_chosen": chosen, "policy_iteration": chosen_at}
    if args.goal is not None:  # how often each way of acting reached the expert's own goal
        result["goal_reached"] = float(np.mean(ev["goal_index"] == args.goal))
        result["mean_action_goal_reached"] = float(np.mean(ev_mean["goal_index"] == args.goal))
    return states, result


def _falls(ev) -> int:
    """Episodes that ended on a true terminal state that is no goal."""
    terminal = np.asarray(ev["terminated"]) > 0
    return int(np.sum(terminal & (np.asarray(ev["goal_index"]) < 0) if "goal_index" in ev else terminal))


def _save_expert(args, argv, config, env, states, result, done) -> None:
    """The policy file --out, its metadata holding both evaluations and how it was made."""
    final = jax.tree_util.tree_map(lambda x: x[0], states)
    metadata = {
        "env": args.env, "env_params": {**envs_mjx.params(args.env), **dict(config.env_params)}, "policy": config.policy,
        "hidden": list(config.hidden), "observation_size": env.observation_size, "action_size": env.action_size,
        "eval_return_mean": result["return_mean"], "eval_return_std": result["return_std"],
        "eval_length_mean": result["length_mean"], "eval_episodes": result["episodes"],
        "eval_falls": result["falls"], "eval_mean_action_return_mean": result["mean_action_return_mean"],
        "eval_mean_action_falls": result["mean_action_falls"],
        **{f"eval_{k}": result[k] for k in ("goal_reached", "mean_action_goal_reached") if k in result},
        "env_steps": result["env_steps"], "iterations": done, "train_seconds": round(result["train_seconds"], 1),
        "policy_chosen": result["policy_chosen"], "policy_iteration": result["policy_iteration"],
        "command": "python -m experiments.expert " + " ".join(sys.argv[1:] if argv is None else argv),
        "device": jax.devices()[0].device_kind, "jax": jax.__version__,
        "date": datetime.date.today().isoformat(),
    }
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    save_policy(args.out, final.params["policy"], final.obs_stats, metadata)


if __name__ == "__main__":
    sys.exit(console.command_status(main))
