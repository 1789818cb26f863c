"""Evaluate saved policies (a run directory, a shipped expert, or any policy file): return, length,
distance, falls, and for goal tasks the success rate and how near each path came to each goal.

    python -m experiments.evaluate runs/cairl_softplus-hopper-s0                # every seed of a run, in its env
    python -m experiments.evaluate experts/hopper.npz                          # our env, mean and sampled actions
    python -m experiments.evaluate experts/ant.npz --physics fast,standard --gymnasium --episodes 20
    python -m experiments.evaluate runs/cairl_softplus-slope_hopper-s0 --theta 10 --actions mean --video /tmp/h.gif
    python -m experiments.evaluate experts/hopper.npz --env slope_hopper --out /tmp/hopper_on_slope.json

POLICY is a policy file (.npz of cairl_jax.policy_io) or a run directory of `experiments.run`, whose
seeds' policy files (policy.npz, or policy_seed<i>.npz) are all evaluated. Each setting is one row
per policy: our MJX env under a physics preset (`--physics`; default: the policy's own), or
Gymnasium's `<Task>-v4` (MuJoCo C, `--gymnasium`) through our observation mapping, acting with the
deterministic mean action or sampled actions (`--actions`). A fall is an episode that ended on a true
terminal state before the time limit and not at a goal. In a goal task, success is ending within the
env's goal radius; "near" is the share of episodes whose path passed within `--near` of each goal
(the nearest one it came to), a reading that does not hang on that radius. Prints a table;
`--out F.json` also writes the numbers (per episode, with each path's closest approach to each goal)
and `F.md`, the table with the command and the date.
"""
from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys

import jax
import numpy as np

import envs_mjx
from cairl_jax import console, evaluation, outputs
from cairl_jax.policy_io import load_policy, read_policy
from experiments import common, flags

ACTIONS = ("mean", "sample")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m experiments.evaluate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policy", metavar="POLICY",
                   help="a policy file (.npz of cairl_jax.policy_io, e.g. experts/hopper.npz) or a run directory")
    p.add_argument("--env", default=None,
                   help="task to act in (default: the one the policy was trained in, from its metadata); any task "
                        "with the policy's observation and action sizes")
    p.add_argument("--theta", type=flags.finite_float, default=None,
                   help="slope in degrees, for slope_hopper / slope_walker2d (default: the policy's, else the task's)")
    p.add_argument("--k", type=flags.finite_float, default=None,
                   help="crippled legs' range factor, for crippled_ant (default: the policy's, else the task's)")
    p.add_argument("--physics", default=None,
                   help=f"comma-separated presets of our MJX env to evaluate in, of {', '.join(envs_mjx.PHYSICS_PRESETS)}; "
                        "'none' for no MJX rows (default: the policy's own preset; MuJoCo tasks only)")
    p.add_argument("--gymnasium", action="store_true",
                   help="also evaluate in Gymnasium's <Task>-v4 (MuJoCo C; hopper, walker2d, halfcheetah, ant, humanoid)")
    p.add_argument("--actions", default="mean,sample",
                   help="comma-separated: 'mean' (the deterministic mean action) and/or 'sample' (default mean,sample)")
    p.add_argument("--episodes", type=int, default=20, help="episodes per setting and policy (default 20)")
    p.add_argument("--near", type=flags.finite_float, default=None, metavar="M",
                   help="goal tasks: also count the episodes whose path passed within M (xy distance) of each goal "
                        "(default: 5 goal radii, e.g. 5 m on multigoal_ant)")
    flags.add(p, "seed", 0, what="random seed of the episodes")
    p.add_argument("--video", default=None, metavar="F.gif",
                   help="also render one episode of the first policy (first MJX setting, first --actions mode) to "
                        "F.gif and its frames, with their time steps, to F.png (MuJoCo tasks)")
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


def _writable_file(parser, flag, path, suffix):
    if not path.endswith(suffix):
        parser.error(f"--{flag}: {path!r} must end in {suffix}")
    common.check_output_file(parser, flag, path)


def policy_files(path: str) -> list:
    """The policy files of POLICY: itself, or a run directory's, one per seed. ValueError if neither."""
    if os.path.isdir(path):
        return outputs.run_artifacts(path, "policy")
    return [path]


def parse(argv=None):
    """-> (args, metadata of the first policy file). args.policies lists the files, args.task_params
    the env params (theta / k) every setting uses."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.actions = _split(parser, "actions", args.actions, ACTIONS)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.near is not None and not args.near > 0:
        parser.error(f"--near must be > 0, got {args.near}")
    try:
        args.policies = policy_files(args.policy)
        metas = [read_policy(p)[2] for p in args.policies]
    except ValueError as e:
        parser.error(f"POLICY: {e}")
    metadata = metas[0]
    args.env = args.env or metadata["env"]
    if args.env not in envs_mjx.ENV_NAMES:
        parser.error(f"--env: unknown task {args.env!r}; valid: {', '.join(envs_mjx.ENV_NAMES)}")
    trained = metadata.get("env_params", {}) if args.env == metadata["env"] else {}
    args.task_params = _task_params(parser, args, trained)
    mujoco = envs_mjx.has_physics(args.env)
    if not mujoco:
        if args.physics not in (None, "none"):
            parser.error(f"--physics: {args.env} is a point-mass task with no physics presets")
        if args.gymnasium or args.video:
            parser.error(f"--{'gymnasium' if args.gymnasium else 'video'}: {args.env} is not a MuJoCo task")
        args.physics = [None]
    else:
        default = trained.get("physics", "fast")
        args.physics = _split(parser, "physics", args.physics or default, envs_mjx.PHYSICS_PRESETS, allow_none=True)
    if not args.physics and not args.gymnasium:
        parser.error("nothing to evaluate: --physics none without --gymnasium")
    if args.video is not None and not args.physics:
        parser.error("--video: renders an MJX setting; give --physics")
    if args.gymnasium:
        from envs_mjx import gymnasium_v4  # gymnasium: only with --gymnasium

        if args.task_params:
            parser.error(f"--gymnasium: {args.env} has no Gymnasium v4 counterpart")
        try:
            gymnasium_v4.make(args.env).close()
        except ValueError as e:
            parser.error(f"--gymnasium: {e}")
    env = _check_sizes(parser, args, metas)
    if args.near is None and hasattr(env, "goal_radius"):  # a goal task: "near" defaults to its radius's scale
        args.near = evaluation.NEAR_GOAL_RADII * env.goal_radius
    if args.out is not None:
        _writable_file(parser, "out", args.out, ".json")
    if args.video is not None:
        _writable_file(parser, "video", args.video, ".gif")
    return args, metadata


def _check_sizes(parser, args, metas):
    """Builds the env of every setting and refuses a policy whose observation/action sizes differ; the last env.
    A task parameter out of range is reported under its own flag, a preset that fails under --physics."""
    try:
        make_env(args, None)
    except ValueError as e:
        given = [f"--{n}" for n in common.TASK_FIELDS if getattr(args, n) is not None]
        parser.error(f"{'/'.join(given) or '--env'}: {e}")
    for physics in [p for p in args.physics if p is not None] + (["standard"] if args.gymnasium else []) or [None]:
        try:
            env = make_env(args, physics)
        except ValueError as e:
            parser.error(f"--physics: {e}")
        for path, meta in zip(args.policies, metas):
            if (env.observation_size, env.action_size) != (meta["observation_size"], meta["action_size"]):
                parser.error(f"--env: {args.env} has observation/action sizes {env.observation_size}/{env.action_size}, "
                             f"the policy {meta['observation_size']}/{meta['action_size']} ({path})")
    return env


def _task_params(parser, args, trained: dict) -> dict:
    """theta / k for args.env: the flag's value, else the policy's own (`trained`), else the task's;
    multigoal_ant's goal and observation: the policy's own."""
    task_params, out = envs_mjx.params(args.env), {}
    for name in common.TASK_FIELDS:
        value = getattr(args, name)
        if value is not None and name not in task_params:
            parser.error(f"--{name}: {args.env} has no parameter {name!r}; its parameters: {', '.join(task_params)}")
        if name in task_params:
            out[name] = value if value is not None else trained.get(name, task_params[name])
    if "goal" in task_params:  # a uni-modal goal expert is scored on its own goal's reward
        out["goal"] = int(trained.get("goal", task_params["goal"]))
    if trained.get("observation") not in (None, task_params.get("observation")):
        out["observation"] = trained["observation"]  # multigoal_ant's full observation: the policy's input
    return out


def make_env(args, physics):
    return envs_mjx.make(args.env, **args.task_params, **envs_mjx.physics_params(args.env, physics))


def _loaded(path):
    return load_policy(path)


def _where(args, physics) -> str:
    params = "".join(f", {k}={v}" if isinstance(v, str) else f", {k}={v:g}" for k, v in args.task_params.items())
    return f"mjx{params}" if physics is None else f"mjx, {physics} physics{params}"


def evaluate_mjx(args, physics, modes: list) -> list:
    """`evaluation.policy_episodes` of every policy file in our env under `physics`, one compilation."""
    return evaluation.policy_episodes(make_env(args, physics), [_loaded(path) for path in args.policies], args.episodes,
                                      jax.random.PRNGKey(args.seed), modes, args.near)


def evaluate_gymnasium(args, path, actions: str) -> dict:
    """[E] numpy arrays of args.episodes episodes of the policy file `path` in Gymnasium's <Task>-v4."""
    from envs_mjx import gymnasium_v4  # gymnasium: only for a Gymnasium evaluation

    started = datetime.datetime.now()

    def progress(done, total):
        spent = (datetime.datetime.now() - started).total_seconds()
        print(f"\r  gymnasium/{actions}: {done}/{total} episodes, {spent:.0f} s, ETA {spent / done * (total - done):.0f} s",
              end="" if done < total else "\n", file=sys.stderr, flush=True)

    return gymnasium_v4.policy_episodes(args.env, _loaded(path), args.episodes, args.seed, actions, progress)


def table(rows: list) -> list:
    goal = any("success" in r["summary"] for r in rows)
    several = len({r["policy"] for r in rows}) > 1
    near = [r["summary"]["near_radius"] for r in rows if "near_radius" in r["summary"]]
    last = "success" if goal else "distance"
    if near:
        last += f" | near each goal (within {near[0]:g})"
    lines = [f"| {'policy | ' if several else ''}where | actions | return | length | falls | {last} |",
             f"|{'---|' * (6 + several + bool(near))}"]
    for r in rows:
        s = r["summary"]
        tail = f"{s['success']:.3f}" if goal else f"{s.get('distance_mean', float('nan')):.1f}"
        if near:
            tail += " | " + " / ".join(f"{x:.2f}" for x in s.get("near_shares", []))
        lines.append(f"| {os.path.basename(r['policy']) + ' | ' if several else ''}{r['where']} | {r['actions']} | "
                     f"{s['return_mean']:.1f} ± {s['return_std']:.1f} | {s['length_mean']:.0f} | "
                     f"{s['falls']}/{s['episodes']} | {tail} |")
    return lines


def render_video(args, physics, actions: str) -> None:
    """One episode of the first policy: args.video (GIF) and its frames with time steps beside it (PNG)."""
    loaded = _loaded(args.policies[0])
    env = make_env(args, physics)
    sample = actions == "sample"
    from envs_mjx import render  # mujoco rendering: only when a video is asked for

    render.render_episode(env, lambda k, obs: loaded.act(obs[None], k if sample else None)[0],
                          jax.random.PRNGKey(args.seed), args.video[:-len(".gif")] + ".png", args.video)


def main(argv=None) -> int:
    args, metadata = parse(argv)
    rows = []

    def add(path, where, actions, ev):
        rows.append({"policy": path, "where": where, "actions": actions, "summary": evaluation.episode_summary(ev, args.near),
                     "per_episode": {k: np.asarray(v).tolist() for k, v in ev.items()}})
        print(table(rows)[-1], file=sys.stderr, flush=True)

    label = args.policy if len(args.policies) == 1 else f"{args.policy} ({len(args.policies)} policies)"
    for physics in args.physics:
        print(f"evaluating {label} in {_where(args, physics).replace('mjx', args.env, 1)}, {'/'.join(args.actions)} "
              f"actions, {args.episodes} episodes each (one compilation)", file=sys.stderr, flush=True)
        evaluated = console.interruptibly(evaluate_mjx, args, physics, args.actions,
                                         status="  compiling and rolling out")  # a status line: it takes a while
        for path, per_mode in zip(args.policies, evaluated):
            for actions, ev in per_mode.items():
                add(path, _where(args, physics), actions, ev)
    if args.gymnasium:
        gym_id = envs_mjx_gym_id(args.env)
        for path in args.policies:
            for actions in args.actions:
                print(f"evaluating {path} in Gymnasium {gym_id}, {actions} actions, {args.episodes} episodes",
                      file=sys.stderr, flush=True)
                add(path, f"Gymnasium {gym_id}", actions, evaluate_gymnasium(args, path, actions))
    if args.video is not None:
        console.interruptibly(render_video, args, args.physics[0], args.actions[0], status="rendering the video")
    lines = [f"{label} in {args.env}, {args.episodes} episodes per row (seed {args.seed}):", ""] + table(rows)
    print("\n".join(lines))
    if args.out is not None:
        command = "python -m experiments.evaluate " + " ".join(sys.argv[1:] if argv is None else argv)
        when = datetime.date.today().isoformat()
        d = jax.devices()[0]
        device = (f"{d.device_kind}, jax {jax.__version__}" if d.platform != "cpu"
                  else f"CPU, {os.cpu_count()} cores ({platform.processor() or platform.machine()}), jax {jax.__version__}")
        outputs.write_json(args.out, {"policy": args.policy, "policies": args.policies, "env": args.env,
                                     "env_params": args.task_params, "episodes": args.episodes, "seed": args.seed,
                                     "command": command, "date": when, "device": device, "rows": rows})
        md = args.out[:-len(".json")] + ".md"
        outputs.write_atomic(md, "\n".join([f"# {os.path.basename(os.path.normpath(args.policy))} in {args.env}", "",
                                           f"`{command}` ({device}, {when})", ""] + table(rows)) + "\n")
        print(f"wrote {args.out} and {md}")
    if args.video is not None:
        print(f"wrote {args.video} and {args.video[:-len('.gif')]}.png")
    return 0


def envs_mjx_gym_id(task: str) -> str:
    from envs_mjx.gymnasium_v4 import GYM_IDS  # gymnasium: only with --gymnasium

    return GYM_IDS.get(task, "?")


if __name__ == "__main__":
    sys.exit(console.command_status(main))
