"""Train an imitation learner from expert demonstrations, evaluate it, and write a run directory.

    python -m experiments.run --env multigoal --algo cairl --seeds 4
    python -m experiments.run --env slope_hopper          # CAIRL in the tilted env, hopper's demos
    python -m experiments.run --env hopper --algo gail --demos 4

Seeds are one vmapped program. Demos: the scripted expert (goal tasks) or the shipped expert of
the task's source env (experts/<source>.npz; generated on first use and cached, see README), or
--demos-file. Outputs (runs/<name>/): config.json, metrics.jsonl, metrics.csv, eval.json,
report.md, learning_curves.png, and trajectories.png (Fig. 2) + reward.png (Fig. 10/11) for goal
tasks or policy.png (frame strip of the final policy; policy.gif with --video) for MuJoCo tasks.
The directory appears only when the run has finished; until then it is runs/.<name>.partial,
locked by the process training in it. A name in use is refused (exit 2): an interrupted run's
.partial folder is resumed or replaced with --overwrite, never deleted by a new run, and one that
a live run holds is refused even then. --eval-every N adds evaluations during training (mean actions on the
MuJoCo tasks, as the final one).

Checkpoints (the whole vmapped training state, last 3 kept) go to <run dir>/checkpoints/ at
iteration 0 and every --checkpoint-every chunks. Ctrl-C or SIGTERM stops after the current chunk,
writes a checkpoint, keeps the .partial directory and exits 130 / 143 (while the demos are made or
the program compiles, or at a second signal, it stops at once); continue it with

    python -m experiments.run --resume runs/.<name>.partial

--resume also takes a finished run directory (e.g. with --force --iterations N to train longer).
Flags given with --resume must match the run's saved config.json; --force lets only the safe ones
differ: --iterations (not below the checkpoint's), --eval-episodes, --eval-every, --checkpoint-every,
--no-plots, --video, --time-budget.
If a metric or the state becomes NaN/Inf, the run stops (exit 3) naming the quantity and the
iteration; the last finite checkpoint is kept. A failure before the first checkpoint removes the
.partial directory. See docs/reliability.md.
"""
from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import sys
import time

import jax

from cairl_jax import console, evaluation, experts, multiseed, outputs, report, sharding, tasks
from cairl_jax.config import Config, HParams
from cairl_jax.demos import demo_summary, describe_demos, lane_transitions, load_demos
from cairl_jax.methods import METHODS
from cairl_jax.methods import method_hparams, resolve as resolve_algo
from cairl_jax.train import check_method

import envs_mjx
from experiments import common, flags
from cairl_jax.rundir import RunDirectory, RunInUse, lock_holder, partial_dir
from experiments.spec import LEGACY_ARGS, RUN_ARGS, SAFE_OVERRIDES, STATE_ARGS, RunResult, RunSpec

CHOICE_ENVS = tuple(tasks.ENV_DEFAULTS)


def env_table() -> str:
    """Every registered task with its parameters; those without expert demos yet are marked."""
    lines = ["registered tasks (envs_mjx.make(name, **params)):"]
    for name in envs_mjx.ENV_NAMES:
        ps = ", ".join(f"{k}={v}" for k, v in envs_mjx.params(name).items())
        mark = "" if name in CHOICE_ENVS else "  [no expert demos yet: not trainable by this command]"
        if name in CHOICE_ENVS and name not in tasks.GOAL_TASKS:
            d = tasks.env_defaults(name)
            mark = f"  [demos from {d.get('expert', d['source'])}]"
        lines.append(f"  {name:16s} {envs_mjx.describe(name)} ({ps}){mark}")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The command's flags, one per RunSpec field in its order: spelling and meaning from `flags.SPECS`,
    the default (and how --help shows it) from the field's `setting`."""
    p = argparse.ArgumentParser(
        prog="python -m experiments.run", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=env_table())
    algos = "; ".join(f"{k}: {v.description}" for k, v in METHODS.items())
    p.add_argument("--env", default="multigoal", help=f"task; one of {', '.join(CHOICE_ENVS)} (default multigoal)")
    p.add_argument("--algo", default=None, help=f"method (default: cairl on goal tasks, cairl_softplus -- the "
                   f"paper's r_theta -- on MuJoCo tasks); one of: {algos}; or a method of your own as "
                   "package.module:name of a cairl_jax.methods.Method, e.g. examples.lsgail:LS_GAIL")
    safe = ", ".join("--" + f.replace("_", "-") for f in SAFE_OVERRIDES)
    for field in dataclasses.fields(RunSpec):
        if field.name in ("env", "algo"):
            continue
        what = flags.SPECS[field.name][1] + ": " + safe if field.name == "force" else None
        flags.add(p, field.name, field.metadata["flag"], field.metadata["text"], what=what)
    return p


def explicit_flags(argv) -> dict:
    """The flags actually present on the command line (dest -> value), without defaults; exits 2
    with argparse's message on an unknown or malformed flag."""
    p = build_parser()
    for action in p._actions:
        action.default = argparse.SUPPRESS
    return vars(p.parse_args(argv))


def _resume_args(parser, args, argv):
    """Fills `args` from the saved config of args.resume; exits 2 naming any flag that differs."""
    given = explicit_flags(argv)
    for flag in ("out", "name", "overwrite"):
        if flag in given:
            parser.error(f"--{flag} cannot be combined with --resume (the run directory is PATH)")
    path = os.path.normpath(args.resume)
    _check_not_in_use(parser, path)
    cfg_path = os.path.join(path, "config.json")
    if not os.path.isfile(cfg_path):
        parser.error(f"--resume: {path} is not a run directory (no config.json)")
    try:
        with open(cfg_path) as f:
            saved_config = json.load(f)
        saved = saved_config.get("args")
    except (OSError, ValueError, AttributeError) as e:
        parser.error(f"--resume: cannot read {cfg_path}: {e}")
    args.eval_actions = _saved_eval_actions(path, saved_config)
    if saved is None:
        parser.error(f"--resume: {cfg_path} records no run arguments (written before checkpoints existed)")
    differ = [k for k in RUN_ARGS if k in given and given[k] != saved.get(k)]
    if differ:
        detail = "; ".join(f"{k} (saved {saved.get(k)!r}, given {given[k]!r})" for k in differ)
        unsafe = [k for k in differ if k not in SAFE_OVERRIDES]
        if not args.force or unsafe:
            hint = ("; --force allows only " + ", ".join(SAFE_OVERRIDES)) if args.force else \
                "; pass --force to override the safe fields (" + ", ".join(SAFE_OVERRIDES) + ")"
            parser.error(f"--resume: flags differ from the saved config of {path} in field(s) "
                         f"{', '.join(unsafe if args.force else differ)}: {detail}{hint}")
    for k in RUN_ARGS:  # a flag added after the run was made takes its default
        setattr(args, k, given[k] if k in given else saved.get(k, LEGACY_ARGS.get(k, parser.get_default(k))))
    ckpt_dir = os.path.join(path, "checkpoints")
    if not os.path.isdir(ckpt_dir) or not any(d.isdigit() for d in os.listdir(ckpt_dir)):
        parser.error(f"--resume: no checkpoint in {ckpt_dir}")
    _check_checkpoint_belongs(parser, ckpt_dir, saved)
    base = os.path.basename(path)
    parent = os.path.dirname(path)
    if base.startswith(".") and base.endswith(".partial"):
        args.out, args.name = parent, base[1:-len(".partial")]
    else:
        args.out, args.name = parent, base
        if os.path.exists(os.path.join(parent, f".{base}.partial")):
            parser.error(f"--resume: {os.path.join(parent, f'.{base}.partial')} exists; resume that one instead")
    return args


def _check_checkpoint_belongs(parser, ckpt_dir, saved):
    """The latest readable checkpoint's recorded run arguments must match config.json's (e.g. not copied
    in from a run on another env); read from its JSON metadata only, before anything is built."""
    from cairl_jax.checkpoint import CheckpointStore  # orbax: only with --resume

    try:
        store = CheckpointStore(ckpt_dir, create=False)
    except Exception as e:
        parser.error(f"--resume: cannot open the checkpoints in {ckpt_dir}: {e}")
    with store:
        steps = store.steps()
        if not steps:
            parser.error(f"--resume: no complete checkpoint in {ckpt_dir}")
        unreadable = []
        for step in reversed(steps):  # the newest step whose metadata reads: the one a restore starts from
            try:
                meta = store.read_meta(step)
                break
            except Exception as e:  # a damaged step: the restore passes over it too
                unreadable.append(f"step {step}: {e}")
        else:
            parser.error(f"--resume: cannot read the metadata of any checkpoint in {ckpt_dir}: {'; '.join(unreadable)}")
    ck_args = (meta.get("run_config") or {}).get("args") or {}
    differ = [k for k in STATE_ARGS if k in saved and ck_args.get(k) != saved.get(k)]
    if differ:
        detail = "; ".join(f"{k} (checkpoint {ck_args.get(k)!r}, run {saved.get(k)!r})" for k in differ)
        parser.error(f"--resume: checkpoint {ckpt_dir}/{step} belongs to another run; field(s) "
                     f"{', '.join(differ)} differ from config.json: {detail}")


def _saved_eval_actions(path: str, saved_config: dict) -> str:
    """The evaluation mode a run in `path` was made with, which its resume keeps: config.json's, else its
    eval.json's, else "sample" (runs made before the mode was recorded sampled their actions)."""
    if "eval_actions" in saved_config:
        return saved_config["eval_actions"]
    try:
        with open(os.path.join(path, "eval.json")) as f:
            return json.load(f).get("eval_actions", "sample")
    except (OSError, ValueError, AttributeError):
        return "sample"


def parse(argv=None):
    """Parse and validate every flag; exits with status 2 and a message before anything is built."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.resume is not None:
        args = _resume_args(parser, args, argv)
    elif args.force:
        parser.error("--force only applies with --resume")
    _check_env_and_algo(parser, args)
    if args.resume is None:
        args.eval_actions = tasks.eval_actions(args.env)
    defaults = tasks.env_defaults(args.env)
    goal_task = args.env in tasks.GOAL_TASKS
    if args.resume is None and args.demos_file is not None and args.demos is not None:
        parser.error("--demos and --demos-file exclude each other (the file's episodes are all used)")
    if args.resume is None and (args.grid or "").partition("=")[0] == common.DEMOS_FIELD and (
            args.demos is not None or args.demos_file is not None):
        parser.error("--grid demos=... excludes --demos and --demos-file (the grid gives each lane its demos)")
    for flag in ("iterations", "alpha", "demos", "num_envs", "unroll_length", "demo_action_bound", "activation_coef",
                 *tasks.UPDATE_SHAPE):
        if getattr(args, flag) is None:
            setattr(args, flag, defaults[flag])
    own = method_hparams(resolve_algo(args.algo), HParams())  # HParams' defaults, the method's own in their place
    for flag in flags.HPARAM_FLAGS:
        if getattr(args, flag) is None:
            setattr(args, flag, getattr(own, flag))
    if args.eval_episodes is None:
        args.eval_episodes = 500 if goal_task else 20
    flags.check(parser, args, ("demo_actions",))
    common.check_physics_flag(parser, args.physics, args.env)
    if args.physics is None and not goal_task:
        args.physics = "fast"  # recorded in config.json and eval.json like any choice
    if args.video and goal_task:
        parser.error(f"--video: {args.env} is not a MuJoCo task (its figures are trajectories.png and reward.png)")
    _check_ranges(parser, args)
    args.task_params = common.task_params(parser, args)
    args.grid_spec = common.parse_grid(parser, args)
    args.lanes = args.grid_spec.lanes(args.seeds)
    args.demos = max(_demo_counts(args))  # config.json's; the memory check's
    config = Config(env=args.env, algo=args.algo, num_envs=args.num_envs, unroll_length=args.unroll_length,
                    num_iterations=args.iterations, policy=defaults["policy"],
                    **common.ppo_config_fields(args, args.env),
                    env_params=tuple({**envs_mjx.physics_params(args.env, args.physics), **args.task_params}.items()),
                    vary_task_param=args.grid_spec.hparam == "task_param")
    try:
        config.validate()
    except ValueError as e:
        parser.error(str(e))
    common.check_output_dir(parser, "out", args.out)
    hparams = HParams(**{name: getattr(args, name) for name in flags.HPARAM_FLAGS})
    _check_method(parser, config, hparams)
    _check_memory(parser, args, config)
    _check_shard(parser, args, config)
    _check_demos(parser, args, goal_task)
    name = args.name or f"{args.env}-{args.algo.replace(':', '.')}-{time.strftime('%Y%m%d-%H%M%S')}"
    if os.sep in name or name.startswith("."):
        parser.error(f"--name: {name!r} must be a plain directory name")
    final_dir = os.path.join(args.out, name)
    _check_run_name(parser, args, final_dir)
    return args, config, hparams, final_dir


def _check_not_in_use(parser, work_dir) -> None:
    holder = lock_holder(work_dir)
    if holder is not None:
        parser.error(f"{work_dir} is in use by process {holder}, a run training in it; wait for it to end, "
                     f"or choose another --name")


def _check_run_name(parser, args, final_dir) -> None:
    """A run folder, finished or interrupted, is never replaced without --overwrite, and never one
    that a live run is training in (its lock)."""
    work_dir = partial_dir(final_dir)
    _check_not_in_use(parser, work_dir)
    if args.resume is not None:
        return
    if os.path.exists(work_dir) and not args.overwrite:
        parser.error(f"--name {os.path.basename(final_dir)}: an interrupted run of this name is in {work_dir}; "
                     f"resume it with `python -m experiments.run --resume {work_dir}`, or choose another --name "
                     f"(--overwrite replaces it)")
    if os.path.exists(final_dir) and not args.overwrite:
        parser.error(f"run directory {final_dir} exists; pass --overwrite or choose another --name")


def _check_env_and_algo(parser, args) -> None:
    """--env trainable here; --algo a shipped method or package.module:name (default: the task's)."""
    if args.env in envs_mjx.ENV_NAMES and args.env not in CHOICE_ENVS:
        parser.error(f"--env: {args.env!r} has no expert demonstrations yet; trainable now: {', '.join(CHOICE_ENVS)}")
    if args.env not in CHOICE_ENVS:
        parser.error(f"--env: unknown env {args.env!r}; valid choices: {', '.join(CHOICE_ENVS)}")
    if args.algo is None:
        args.algo = tasks.env_defaults(args.env)["algo"]
    if args.algo not in METHODS:
        if ":" not in args.algo:
            parser.error(f"--algo: unknown algo {args.algo!r}; valid choices: {', '.join(METHODS)}, or "
                         "package.module:name of a cairl_jax.methods.Method")
        try:
            resolve_algo(args.algo)
        except ValueError as e:
            parser.error(f"--algo: {e}")


def _check_ranges(parser, args) -> None:
    """Every numeric flag inside its range (exit 2 naming the flag)."""
    flags.check(parser, args, ("seeds", "iterations", "num_envs", "unroll_length", "demos", "eval_episodes", "chunk",
                               "checkpoint_every", *tasks.UPDATE_SHAPE, "demo_action_bound", *flags.HPARAM_FLAGS))
    if args.eval_every < 0:
        parser.error(f"--eval-every must be >= 0 iterations, got {args.eval_every}")
    if args.time_budget is not None and not args.time_budget > 0:
        parser.error(f"--time-budget must be > 0 seconds, got {args.time_budget}")


def _check_memory(parser, args, config):
    """Refuses (exit 2, with the numbers) a run whose training state and rollouts, or whose demos,
    cannot fit the device: before anything is built or compiled, where it would hang or die out of memory."""
    have, what = multiseed.available_memory()
    need = multiseed.training_memory(config, args.lanes)
    if need > have:
        lanes = f"--seeds {args.seeds}" + (f" x {len(args.grid_spec.values)} --grid values" if args.grid else "")
        parser.error(f"--num-envs {args.num_envs} x --unroll-length {args.unroll_length} x {lanes}: "
                     f"training needs at least {multiseed.gib(need)}, more than {what} ({multiseed.gib(have)}); lower them")
    if args.demos_file is None:
        source = args.env if args.env in tasks.GOAL_TASKS else tasks.env_defaults(args.env)["source"]
        env = multiseed.make_env(config)
        copies = args.lanes if _demos_grid(args) else 1  # a demos grid holds the largest set's rows per lane
        demo_bytes = copies * args.demos * envs_mjx.episode_length(source) * 4 * (
            2 * env.observation_size + env.action_size + 5)
        if demo_bytes > have:
            parser.error(f"--demos {args.demos}: {args.demos} episodes of up to {envs_mjx.episode_length(source)} steps "
                         f"need up to {multiseed.gib(demo_bytes)}, more than {what} ({multiseed.gib(have)})")


def _check_shard(parser, args, config) -> None:
    """--shard's axis (the lanes, or each lane's envs) divides evenly over the local devices."""
    args.shard_axis = None if args.shard in (None, "none") else args.shard
    if args.shard_axis is not None:
        try:
            sharding.check_divisible(args.shard_axis, sharding.mesh(), seeds=args.lanes, num_envs=config.num_envs)
        except ValueError as e:
            parser.error(f"--shard {args.shard}: {e} (seeds here are the lanes: --seeds x grid values)")


def _check_turned_demos(parser, args) -> None:
    """multigoal_ant's default demos (`experts.turned_ant_demos`): a quarter per goal, the ant expert's
    mean actions in episodes that reach the goal, recorded in the run's observation (--env-param)."""
    for n in _demo_counts(args):
        if n % 4:
            parser.error(f"--demos {n}: {args.env}'s demos are turned onto its 4 goals: need a multiple of 4")
    if args.demo_actions != "mean" or args.keep_falls:
        parser.error(f"--demo-actions/--keep-falls: {args.env}'s demos take the ant expert's mean actions in episodes "
                     "that reach the goal; for others, make a file (python -m experiments.demos) and pass --demos-file")


def _check_demos(parser, args, goal_task):
    """Validates --demos-file, or that the shipped expert exists, before anything is compiled."""
    if args.demos_file is not None:
        try:
            env = envs_mjx.make(args.env, **envs_mjx.physics_params(args.env, args.physics), **args.task_params)
            demos = load_demos(args.demos_file, env.observation_size, env.action_size)
        except ValueError as e:
            parser.error(f"--demos-file: {e}")
        args.demos = int(demos.metadata["num_episodes"])
    elif not goal_task:
        defaults = tasks.env_defaults(args.env)
        source = defaults.get("expert", defaults["source"])  # multigoal_ant's demos come from the ant expert
        if "expert" in defaults:
            _check_turned_demos(parser, args)
        path = experts.expert_path(source)
        try:
            experts.load_expert_policy(source, path)
        except ValueError as e:
            parser.error(f"--env {args.env}: {e}")
        if args.physics == "standard":
            try:
                envs_mjx.make(source, physics="standard")
            except ValueError as e:
                parser.error(f"--physics: {e}")


def main(argv=None) -> int:
    return _main(argv)[0]


class RunFailed(RuntimeError):
    """A run that did not finish. `code` is the command's exit status: 2 a setting refused (the
    message names the flag), 3 a NaN/Inf in training, 130 / 143 interrupted; `run_dir` where its
    files were kept (None where nothing was written)."""

    def __init__(self, code: int, message: str, run_dir: str | None = None):
        super().__init__(message)
        self.code, self.run_dir = code, run_dir


def run(spec: RunSpec) -> RunResult:
    """Trains, evaluates and writes the run of `spec` as `python -m experiments.run *spec.argv()`
    does (the same checks, outputs, resume and interrupts), and reads it back.

    Raises RunFailed where the command would exit non-zero; a refused setting's message is also
    printed on stderr, as the command prints it."""
    argv, stderr = spec.argv(), _TailOfStderr(sys.stderr)
    try:
        sys.stderr = stderr
        code, final_dir = _main(argv)
    except SystemExit as e:  # parse's checks (argparse has printed "...: error: MESSAGE") or a --resume refusal
        code = e.code if isinstance(e.code, int) else 2
        said = e.code if isinstance(e.code, str) else stderr.last_error()
        raise RunFailed(code, said or f"experiments.run {' '.join(argv)}: exit {code}") from None
    finally:
        sys.stderr = stderr.stream
    if code != 0:
        kept = partial_dir(final_dir)
        raise RunFailed(code, f"experiments.run {' '.join(argv)}: exit {code}", kept if os.path.isdir(kept) else None)
    return RunResult.read(final_dir)


class _TailOfStderr:
    """stderr as it is, keeping its last few KB so that `run` can raise with the message printed."""

    def __init__(self, stream, keep: int = 4096):
        self.stream, self.keep, self.tail = stream, keep, ""

    def write(self, text):
        self.tail = (self.tail + text)[-self.keep:]
        return self.stream.write(text)

    def last_error(self):
        lines = [line for line in self.tail.splitlines() if "error: " in line]
        return lines[-1].split("error: ", 1)[1] if lines else None

    def __getattr__(self, name):
        return getattr(self.stream, name)


def _main(argv) -> tuple:
    """(exit status, the run's final directory)."""
    args, config, hparams, final_dir = parse(argv)
    restored = _restore(args, config, hparams, final_dir) if args.resume is not None else None
    try:
        rd = RunDirectory(final_dir, f"python -m experiments.run --resume {partial_dir(final_dir)}",
                          resuming=restored is not None)
    except RunInUse as e:  # taken between the checks and here
        print(f"error: {e}", file=sys.stderr)
        return 2, final_dir
    with rd:
        code = _train_and_write(args, config, hparams, argv, rd, restored)
    return (rd.exit_code if rd.exit_code is not None else code), final_dir


def _check_method(parser, config, hparams) -> None:
    """The method's reward and metrics have the shapes the train step needs (by shapes alone, before
    anything is written or compiled); exit 2 naming the method and what was found otherwise."""
    try:
        check_method(config, multiseed.make_env(config), resolve_algo(config.algo), hparams)
    except ValueError as e:
        parser.error(str(e))


def _refuse(message: str):
    """Exit 2 with `message` as argparse's errors print it: a --resume refused after the flags' checks."""
    print(f"python -m experiments.run: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def _restore(args, config, hparams, final_dir):
    """(expert, demos, states, start) from --resume's latest readable checkpoint, read where the run
    lies now (a corrupt step changes nothing on disk); a finished run becomes .partial again."""
    from cairl_jax.checkpoint import CheckpointError, CheckpointMismatch, CheckpointStore  # orbax: only with --resume

    src_ckpt = os.path.join(os.path.normpath(args.resume), "checkpoints")
    with CheckpointStore(src_ckpt, create=False) as src:
        start = src.latest_step()
        if start is None:
            _refuse(f"--resume: no complete checkpoint in {src_ckpt}")
        if start > args.iterations:
            _refuse(f"--resume: the checkpoint is at iteration {start}, past --iterations {args.iterations}")
        expert, demos = _make_expert(args)
        lane_hp, axes, keys = _lanes(args, hparams)
        template = multiseed.state_template(config, lane_hp, expert, args.lanes, args.seed, keys, axes,
                                            _expert_axis(args))
        try:
            states, _, start, skipped = src.restore_last_good(template)
        except CheckpointMismatch as e:  # a checkpoint of another config: say which, keep the files
            _refuse(f"--resume: cannot restore checkpoint {src_ckpt}/{start}: {e}; nothing was changed")
        except CheckpointError as e:
            _refuse(f"--resume: {e}; nothing was changed")
        for step, why in skipped:
            print(f"warning: checkpoint {src_ckpt}/{step} cannot be read ({why}); resuming from iteration "
                  f"{start}, the last one that can (the unreadable steps are removed)", file=sys.stderr)
    work_dir = partial_dir(final_dir)
    if os.path.normpath(args.resume) == os.path.normpath(final_dir):
        os.replace(final_dir, work_dir)  # a finished run becomes in-progress again while it trains
    with CheckpointStore(os.path.join(work_dir, "checkpoints"), create=False) as store:
        store.discard_after(start)  # unreadable steps, and none can be newer than the one restored
    return expert, demos, states, start


def _train_and_write(args, config, hparams, argv, rd, restored) -> int:
    """Trains inside the run directory `rd`, then evaluates and writes every output; the exit code."""
    expert, demos, states, start = restored or (None, None, None, 0)
    rd.done = start
    run_config = {**outputs.config_dict(config, hparams), "seeds": args.seeds, "lanes": args.lanes, "seed": args.seed,
                  "demos": args.demos,
                  "args": {k: getattr(args, k) for k in RUN_ARGS}, "eval_actions": args.eval_actions,
                  "argv": sys.argv[1:] if argv is None else list(argv)}
    outputs.write_json(rd.path("config.json"), run_config)
    rd.open_store(create=not rd.resuming)
    if expert is None:
        expert, demos = console.interruptibly(_make_expert, args, cancelled=rd.cancelled,
                                             status="making or loading the demos")
    # built once: the training, the evaluations during it and the final one share them
    lane_hp, axes, keys = _lanes(args, hparams)
    functions = multiseed.make_seed_functions(config, args.lanes, args.seed, shard=args.shard_axis, keys=keys,
                                              hp_axes=axes, expert_axis=_expert_axis(args))
    trainer, evaluate = functions[0], multiseed.seed_evaluator(functions[0], args.eval_actions)
    states, wall = _train(args, config, lane_hp, expert, rd, {"run_config": run_config}, states, start, functions,
                          evaluate)
    code = rd.stopped_early()
    if code is not None:
        return code
    rd.stop_at_once()
    history = outputs.read_metrics(rd.path("metrics.jsonl"))
    outputs.write_metrics_csv(rd.path("metrics.csv"), history)
    ev = console.interruptibly(evaluate, states, jax.random.PRNGKey(20_000 + args.seed), args.eval_episodes,
                              cancelled=rd.cancelled, status=f"evaluating {args.eval_episodes} episodes x {args.lanes} seed(s)")
    facts = _facts(args)
    result = _results(args, config, facts, ev, demos, wall, history, rd)
    outputs.write_json(rd.path("eval.json"), result)
    _write_artifacts(args, config, hparams, states, result, rd.work_dir, argv, facts)
    if not args.no_plots:
        console.interruptibly(report.write_figures, rd.work_dir, config, _lane_hparams(args, hparams, 0), trainer,
                              states, ev, history, 30_000 + args.seed, args.video, cancelled=rd.cancelled,
                              status="plotting and rendering")
    report.write_report(rd.path("report.md"), facts, result)
    rd.finish()
    print(report.summary_line(facts, result, wall))
    for row in result.get("grid", ()):
        print(f"  {args.grid_spec.field}={row['value']:g}: {report.grid_row_text(row, args.env in tasks.GOAL_TASKS)}")
    print(f"wrote {rd.final_dir}")
    return 0


def _results(args, config, facts, ev, demo_sets, wall, history, rd) -> dict:
    """eval.json: the final evaluation's numbers (`report`), with the last quarter on MuJoCo tasks, the
    unadapted expert on a transfer task, a row per value of a grid (with --grid demos=... its demo set's
    summary), and where and how long it trained. The expert's figures are of the largest demo set."""
    near = report.near_goals(ev, config)
    counts = _demo_counts(args)
    demos = demo_sets[counts.index(max(counts))]
    if args.env in tasks.GOAL_TASKS:
        result = report.goal_results(ev, demos, wall, args.lanes, near)
    else:
        result = report.mujoco_results(ev, demos, wall, _reference(args), near)
        result["last_quarter"] = evaluation.last_quarter(history, rd.done, result["expert"]["reference_return"],
                                                      outputs.read_jsonl(rd.path(EVALS)))
    result["eval_actions"] = args.eval_actions  # of every evaluation in eval.json and evals.jsonl
    result["iterations_done"] = rd.done
    result["env_params"] = dict(config.env_params)  # the physics preset, where the task has one
    result["env_steps"] = rd.done * config.batch_size * args.lanes
    result["device"], result["date"] = jax.devices()[0].device_kind, datetime.date.today().isoformat()  # where it trained
    if report.is_transfer(args.env):  # the reference a transfer run is measured against: the expert, unadapted
        source = tasks.env_defaults(args.env)["source"]
        result["unadapted_expert"] = experts.expert_in_envs(source, {"target": args.env}, args.eval_episodes,
                                                            20_000 + args.seed, "mean", args.physics)["target"]
    if args.grid:
        result["grid_field"] = args.grid_spec.field
        result["grid"] = report.grid_rows(ev, facts, None if report.is_transfer(args.env)
                                          else result["expert"].get("reference_return"))
        if _demos_grid(args):
            for row, d in zip(result["grid"], demo_sets):
                row["demos"] = demo_summary(d)
    return result


# The evaluations during training (--eval-every): a row per evaluation and seed.
EVALS = "evals.jsonl"


def _evaluate_during_training(args, evaluate, path, cancelled=None):
    """rd.after_chunk's on_finite: every args.eval_every iterations, the return of each seed (with the
    run's `args.eval_actions`) into `path` (one JSON row per seed), and a line saying it; `cancelled`
    as for `console.interruptibly`."""
    def on_finite(done, states, metrics):
        first = done - next(iter(metrics.values())).shape[1]
        if not args.eval_every or done // args.eval_every == first // args.eval_every:
            return
        ev = console.interruptibly(evaluate, states, jax.random.fold_in(jax.random.PRNGKey(30_000 + args.seed), done),
                                  args.eval_episodes, cancelled=cancelled,
                                  status=f"  evaluating at iteration {done}")
        returns = ev["return"].mean(axis=1)
        with open(path, "a") as f:
            for s, (r, length) in enumerate(zip(returns, ev["length"].mean(axis=1))):
                f.write(json.dumps({"iteration": done, "seed": s, "return_mean": outputs.finite_or_none(r),
                                    "length_mean": outputs.finite_or_none(length),
                                    "actions": args.eval_actions}) + "\n")
        print(f"\n  evaluation at iteration {done}: {args.eval_actions}-action return by seed "
              f"{', '.join(f'{r:.1f}' for r in returns)}", file=sys.stderr)

    return on_finite


def _train(args, config, hparams, expert, rd, meta, states, start, functions, evaluate):
    """multiseed.train_seeds (with `functions`) writing metrics.jsonl after every chunk, the evaluations
    of --eval-every (`evaluate`) and rd's checkpoints. Returns (final states, training seconds: those of
    the run so far, a resumed run's earlier ones included, evaluations during training not)."""
    jl_path = rd.path("metrics.jsonl")
    wall = {"before": 0.0, "chunk_start": time.perf_counter()}  # wall_s: training seconds, compile included
    if rd.resuming:
        wall["before"] = outputs.truncate_jsonl(jl_path, start)
        outputs.truncate_jsonl(rd.path(EVALS), start)
    trained_before = wall["before"]  # a resumed run's seconds before this process
    evaluate_now = _evaluate_during_training(args, evaluate, rd.path(EVALS), rd.cancelled)

    def on_finite(done, states, metrics):  # evaluation seconds are not training seconds
        t = time.perf_counter()
        evaluate_now(done, states, metrics)
        wall["evaluating"] = wall.get("evaluating", 0.0) + time.perf_counter() - t
        wall["chunk_start"] += time.perf_counter() - t

    after_chunk = rd.after_chunk(meta, config.num_iterations, args.chunk, args.checkpoint_every, args.time_budget,
                                 on_finite=on_finite)
    with open(jl_path, "a" if rd.resuming else "w") as jl:
        def on_chunk(first, metrics):
            names, n = sorted(metrics), next(iter(metrics.values())).shape[1]
            now = time.perf_counter()
            for i in range(n):  # a chunk's seconds spread evenly over its iterations
                elapsed = wall["before"] + (now - wall["chunk_start"]) * (i + 1) / n
                for s in range(args.lanes):
                    row = {"iteration": first + i + 1, "seed": s, "wall_s": round(elapsed, 3),
                           **{k: outputs.finite_or_none(metrics[k][s, i]) for k in names}}
                    jl.write(json.dumps(row) + "\n")
            wall["before"], wall["chunk_start"] = wall["before"] + now - wall["chunk_start"], now
            jl.flush()

        _, states, seconds = multiseed.train_seeds(
            config, hparams, expert, args.lanes, args.seed, args.chunk, on_chunk,
            label=f"{args.env}/{args.algo} " + (f"{args.lanes} lanes" if args.grid else f"x{args.seeds}"),
            states=states, start=start, after_chunk=after_chunk, shard=args.shard_axis,
            after_init=None if rd.resuming else (lambda s: rd.save(0, s, meta)), cancelled=rd.cancelled,
            functions=functions)
    return states, trained_before + seconds - wall.get("evaluating", 0.0)


def _demos_grid(args) -> bool:
    return args.grid_spec.field == common.DEMOS_FIELD


def _demo_counts(args) -> tuple:
    """The numbers of expert episodes the lanes learn from: --grid demos=...'s values, else (--demos,)."""
    return args.grid_spec.values if _demos_grid(args) else (args.demos,)


def _expert_axis(args):
    """The expert batch's vmap axis: 0 with --grid demos=... (a batch per lane), else None (one for all)."""
    return 0 if _demos_grid(args) else None


def _make_expert(args):
    """(training Transition, [Demos] per demo count) for the run's flags: one batch for every lane, or
    with --grid demos=... a batch per lane (`lane_transitions`), each set drawn as `--demos N` alone
    draws it; prints what each set holds."""
    made = []
    for n in _demo_counts(args):
        made.append(experts.task_demos(args.env, jax.random.PRNGKey(10_000 + args.seed), n, args.demos_file,
                                       args.demo_action_bound, args.demo_actions, args.keep_falls, args.physics,
                                       task_params=args.task_params))
        print("demos: " + describe_demos(demo_summary(made[-1][1])), file=sys.stderr, flush=True)
    if not _demos_grid(args):
        return made[0][0], [made[0][1]]
    return lane_transitions([e for e, _ in made], args.seeds), [d for _, d in made]


def _lanes(args, hparams):
    """(lane hparams, vmap axes, keys) of the run's seeds x its --grid values (`multiseed.lanes`)."""
    return multiseed.lanes(hparams, args.seeds, args.seed, args.grid_spec.hparam, args.grid_spec.values)


def _lane_hparams(args, hparams, lane: int) -> HParams:
    """Lane `lane`'s own HParams: the run's, with its --grid value set (lanes are value-major)."""
    if args.grid_spec.hparam is None:
        return hparams
    return hparams._replace(**{args.grid_spec.hparam: args.grid_spec.values[lane // args.seeds]})


def _reference(args):
    """(return, where from) that eval.json normalises by: the expert's own mean-action return in this env
    (`common.expert_reference_return`); None (the demos' return) on a transfer task, whose reward is its own."""
    return None if report.is_transfer(args.env) else common.expert_reference_return(args.env, args.physics)


def _facts(args) -> report.RunFacts:
    return report.RunFacts(args.env, args.algo, args.seeds, args.num_envs, args.unroll_length, args.eval_episodes,
                           args.physics, args.demo_action_bound, tuple(common.changed_training_flags(args)),
                           args.grid_spec.field, args.grid_spec.values, "python -m experiments.evaluate")


def _write_artifacts(args, config, hparams, states, result, work_dir, argv, facts) -> None:
    """Each lane's policy and learned reward (`report.save_learned`), a grid lane's value in its metadata."""
    meta = {"command": "python -m experiments.run " + " ".join(sys.argv[1:] if argv is None else argv),
            "demos": list(_demo_counts(args)) if _demos_grid(args) else args.demos}  # a lane's own: its "grid"
    report.save_learned(work_dir, config, [_lane_hparams(args, hparams, i) for i in range(args.lanes)], states,
                        result, meta, facts)


if __name__ == "__main__":
    sys.exit(console.command_status(main))
