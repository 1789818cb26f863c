"""Evaluate a saved policy (a shipped expert, or any policy file): return, length, distance and falls.

    python -m experiments.evaluate experts/hopper.npz                          # our env, fast physics, mean and sampled actions
    python -m experiments.evaluate experts/ant.npz --physics fast,standard --gymnasium --episodes 20
    python -m experiments.evaluate experts/hopper.npz --env slope_hopper --actions mean --out /tmp/hopper_on_slope.json

Each setting is one row: the policy acting in our MJX env under a physics preset (`--physics`), or in
Gymnasium's `<Task>-v4` (MuJoCo C, `--gymnasium`) through our observation mapping, with its
deterministic mean action or sampled actions (`--actions`). A fall is an episode that ended on a
true terminal state before the time limit. Prints a table; `--out F.json` also writes the numbers
(per episode) and `F.md`, the table with the command and the date.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys

import envs_mjx
from experiments import common

ACTIONS = ("mean", "sample")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.evaluate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policy", metavar="POLICY", help="policy file (.npz of cairl_jax.policy_io, e.g. experts/hopper.npz)")
    p.add_argument("--env", default=None,
                   help="task to act in (default: the one the policy was trained in, from its metadata); any MuJoCo "
                        "task with the policy's observation and action sizes")
    p.add_argument("--physics", default="fast",
                   help=f"comma-separated presets of our MJX env to evaluate in, of {', '.join(envs_mjx.PHYSICS_PRESETS)}; "
                        "'none' for no MJX rows (default fast)")
    p.add_argument("--gymnasium", action="store_true",
                   help="also evaluate in Gymnasium's <Task>-v4 (MuJoCo C; hopper, walker2d, halfcheetah, ant, humanoid)")
    p.add_argument("--actions", default="mean,sample",
                   help="comma-separated: 'mean' (the deterministic mean action) and/or 'sample' (default mean,sample)")
    p.add_argument("--episodes", type=int, default=20, help="episodes per setting (default 20)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--out", default=None, metavar="F.json", help="also write the results to F.json and the table to F.md")
    return p


def _split(parser, flag, value, valid, allow_none=False):
    items = [v.strip() for v in value.split(",") if v.strip()]
    if allow_none and items == ["none"]:
        return []
    bad = [v for v in items if v not in valid]
    if bad or not items:
        parser.error(f"--{flag}: {', '.join(bad) or 'nothing given'} not valid; choose from {', '.join(valid)}")
    return list(dict.fromkeys(items))


def parse(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    args.physics = _split(parser, "physics", args.physics, envs_mjx.PHYSICS_PRESETS, allow_none=True)
    args.actions = _split(parser, "actions", args.actions, ACTIONS)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    from cairl_jax.policy_io import load_policy

    try:
        _, _, metadata = load_policy(args.policy)
    except ValueError as e:
        parser.error(f"POLICY: {e}")
    args.env = args.env or metadata["env"]
    if args.env not in envs_mjx.ENV_NAMES or not envs_mjx.has_physics(args.env):
        mujoco_tasks = [n for n in envs_mjx.ENV_NAMES if envs_mjx.has_physics(n)]
        parser.error(f"--env: {args.env!r} is not a MuJoCo task; valid: {', '.join(mujoco_tasks)}")
    if not args.physics and not args.gymnasium:
        parser.error("nothing to evaluate: --physics none without --gymnasium")
    if args.gymnasium:
        from envs_mjx import gymnasium_v4

        try:
            gymnasium_v4.make(args.env).close()
        except ValueError as e:
            parser.error(f"--gymnasium: {e}")
    for physics in args.physics + (["standard"] if args.gymnasium else []):
        try:
            env = envs_mjx.make(args.env, physics=physics)
        except ValueError as e:
            parser.error(f"--physics: {e}")
        if (env.observation_size, env.action_size) != (metadata["observation_size"], metadata["action_size"]):
            parser.error(f"--env: {args.env} has observation/action sizes {env.observation_size}/{env.action_size}, "
                         f"the policy {metadata['observation_size']}/{metadata['action_size']} ({args.policy})")
    if args.out is not None:
        if not args.out.endswith(".json"):
            parser.error(f"--out: {args.out!r} must end in .json (the table goes beside it, as .md)")
        parent = os.path.dirname(os.path.abspath(args.out))
        if not os.path.isdir(parent) or not os.access(parent, os.W_OK):
            parser.error(f"--out: {parent} is not a writable directory")
    return args, metadata


def _policy_functions(args, metadata, physics: str):
    """(env, policy, params, stats) of the policy file in args.env under `physics`."""
    import jax

    from cairl_jax.config import Config
    from cairl_jax.policy_io import load_policy
    from cairl_jax.train import make_policy

    env = envs_mjx.make(args.env, physics=physics)
    policy = make_policy(Config(env=args.env, policy=metadata["policy"], hidden=tuple(metadata["hidden"])),
                         env.action_size)
    template = policy.init(jax.random.PRNGKey(0), env.observation_size)
    params, stats, _ = load_policy(args.policy, template)
    return env, policy, params, stats


def evaluate_mjx(args, metadata, physics: str, modes: list) -> dict:
    """{mode: [E] numpy arrays} of args.episodes episodes per action mode in our env under `physics`,
    all modes in one compiled program (a [modes x E] batch; see `networks.act`)."""
    import jax
    import numpy as np

    from cairl_jax import rollout

    env, policy, params, stats = _policy_functions(args, metadata, physics)
    e = args.episodes
    use_mean = np.repeat([m == "mean" for m in modes], e)
    run = jax.jit(lambda p, s, k: rollout.evaluate(env, policy, p, s, k, e * len(modes), env.episode_length, use_mean))
    ev = jax.device_get(run(params, stats, jax.random.PRNGKey(args.seed)))
    return {m: {"return": np.asarray(ev["return"][i * e:(i + 1) * e]), "length": np.asarray(ev["length"][i * e:(i + 1) * e]),
                "fell": np.asarray(ev["terminated"][i * e:(i + 1) * e]),
                "x_position": np.asarray(ev["x_position"][i * e:(i + 1) * e])} for i, m in enumerate(modes)}


def evaluate_gymnasium(args, metadata, actions: str) -> dict:
    """[E] numpy arrays of args.episodes episodes in Gymnasium's <Task>-v4."""
    import jax
    import numpy as np

    from cairl_jax import normalization
    from cairl_jax.networks import act as policy_act
    from envs_mjx import gymnasium_v4

    env, policy, params, stats = _policy_functions(args, metadata, "standard")
    base = jax.random.PRNGKey(args.seed)

    @jax.jit
    def act(obs, episode, t):  # the step's key is fold_in(fold_in(seed key, episode), t)
        k = jax.random.fold_in(jax.random.fold_in(base, episode), t)
        return policy_act(policy, params, normalization.normalize(stats, obs[None]), k, actions)[0]

    started = datetime.datetime.now()

    def step(obs, episode, t):
        return np.asarray(act(obs, episode, t))

    def progress(done, total):
        spent = (datetime.datetime.now() - started).total_seconds()
        print(f"\r  gymnasium/{actions}: {done}/{total} episodes, {spent:.0f} s, ETA {spent / done * (total - done):.0f} s",
              end="" if done < total else "\n", file=sys.stderr, flush=True)

    return gymnasium_v4.run_episodes(args.env, env.unwrapped, step, args.episodes, args.seed, progress)


def summarize(ev: dict) -> dict:
    import numpy as np

    return {"return_mean": float(np.mean(ev["return"])), "return_std": float(np.std(ev["return"])),
            "length_mean": float(np.mean(ev["length"])), "falls": int(np.sum(ev["fell"] > 0)),
            "fall_rate": float(np.mean(ev["fell"] > 0)), "distance_mean": float(np.mean(ev["x_position"])),
            "episodes": int(np.size(ev["return"]))}


def table(rows: list) -> list:
    lines = ["| where | actions | return | length | falls | distance |", "|---|---|---|---|---|---|"]
    for r in rows:
        s = r["summary"]
        lines.append(f"| {r['where']} | {r['actions']} | {s['return_mean']:.1f} ± {s['return_std']:.1f} | "
                     f"{s['length_mean']:.0f} | {s['falls']}/{s['episodes']} | {s['distance_mean']:.1f} |")
    return lines


def main(argv=None) -> int:
    args, metadata = parse(argv)
    import numpy as np

    rows = []

    def add(where, actions, ev):
        rows.append({"where": where, "actions": actions, "summary": summarize(ev),
                     "per_episode": {k: np.asarray(v).tolist() for k, v in ev.items()}})
        print(table(rows)[-1], file=sys.stderr, flush=True)

    for physics in args.physics:
        print(f"evaluating {args.policy} in {args.env}, {physics} physics, {'/'.join(args.actions)} actions, "
              f"{args.episodes} episodes each (one compilation)", file=sys.stderr, flush=True)
        for actions, ev in evaluate_mjx(args, metadata, physics, args.actions).items():
            add(f"mjx, {physics} physics", actions, ev)
    if args.gymnasium:
        for actions in args.actions:
            print(f"evaluating {args.policy} in Gymnasium {envs_mjx_gym_id(args.env)}, {actions} actions, "
                  f"{args.episodes} episodes", file=sys.stderr, flush=True)
            add(f"Gymnasium {envs_mjx_gym_id(args.env)}", actions, evaluate_gymnasium(args, metadata, actions))
    lines = [f"{args.policy} in {args.env}, {args.episodes} episodes per row (seed {args.seed}):", ""] + table(rows)
    print("\n".join(lines))
    if args.out is not None:
        import jax

        command = "python -m experiments.evaluate " + " ".join(sys.argv[1:] if argv is None else argv)
        when = datetime.date.today().isoformat()
        d = jax.devices()[0]
        device = (f"{d.device_kind}, jax {jax.__version__}" if d.platform != "cpu"
                  else f"CPU, {os.cpu_count()} cores ({platform.processor() or platform.machine()}), jax {jax.__version__}")
        common.write_json(args.out, {"policy": args.policy, "env": args.env, "episodes": args.episodes,
                                     "seed": args.seed, "command": command, "date": when, "device": device,
                                     "rows": rows})
        md = args.out[:-len(".json")] + ".md"
        common.write_atomic(md, "\n".join([f"# {os.path.basename(args.policy)} in {args.env}", "",
                                           f"`{command}` ({device}, {when})", ""] + table(rows)) + "\n")
        print(f"wrote {args.out} and {md}")
    return 0


def envs_mjx_gym_id(task: str) -> str:
    from envs_mjx.gymnasium_v4 import GYM_IDS

    return GYM_IDS.get(task, "?")


if __name__ == "__main__":
    sys.exit(main())
