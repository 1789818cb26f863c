"""One run as a typed value: `RunSpec` (what to run) and `RunResult` (what it left).

    from experiments.run import run
    from experiments.spec import RunSpec

    result = run(RunSpec(env="hopper", demos=4, seeds=3, iterations=300, out="runs", name="h"))
    result.evaluation["return_mean"], result.policy(0).act(obs), result.reward(0)

A field left at None (False for a switch) takes `python -m experiments.run`'s default, the task's
own where the setting is per task (`cairl_jax.tasks.ENV_DEFAULTS`). The command's parser is made from
these fields (each field's `setting` holds the flag's default; `flags.SPECS` its spelling and meaning)
and holds every check, so a spec and the flags it stands for are one run, validated once.
`RunSpec.argv()` is that command line.
"""
from __future__ import annotations

import dataclasses
import json
import os
from typing import NamedTuple

from cairl_jax import load_policy, load_reward, outputs
from experiments import common, flags


_NOT_LEGACY = object()


def setting(default=None, *, flag=None, text: str | None = None, recorded: bool = True, state: bool = False,
            safe: bool = False, legacy=_NOT_LEGACY):
    """A RunSpec field: its flag and what a resume does with it. flag: the command's default (the parser
    is made from the fields: `experiments.run.build_parser`; the flag's spelling and meaning are
    `flags.SPECS`'), text: that default as --help shows it (default: the value). recorded: saved in
    config.json["args"], and a flag given with --resume must equal it; state: it fixes what a checkpoint
    holds (a checkpoint of another value is refused); safe: --force may change it on resume (it changes
    neither the state nor the iterations done); legacy: what a run made before the flag existed meant
    (else today's default)."""
    meta = {"flag": flag, "text": text, "recorded": recorded, "state": state, "safe": safe}
    if legacy is not _NOT_LEGACY:
        meta["legacy"] = legacy
    return dataclasses.field(default=default, metadata=meta)


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """Every setting of `python -m experiments.run`, one field per flag (`--num-envs` is `num_envs`).

    None: the command's default (see `python -m experiments.run --help`). `env_param` is a tuple of
    "KEY=VALUE" strings, the repeated `--env-param` flag. Each field's `setting` says how a resume
    treats it (RUN_ARGS, STATE_ARGS, SAFE_OVERRIDES, LEGACY_ARGS below)."""
    env: str | None = setting(state=True)
    algo: str | None = setting(state=True)
    seeds: int | None = setting(state=True, flag=1)
    seed: int | None = setting(state=True, flag=0)
    iterations: int | None = setting(safe=True, text="per task, " + common.task_default_text("iterations"))
    num_envs: int | None = setting(state=True, text="per task, " + common.task_default_text("num_envs"))
    unroll_length: int | None = setting(state=True, text="per task, " + common.task_default_text("unroll_length"))
    alpha: float | None = setting(text="per task, Table 3: " + common.task_default_text("alpha"))
    policy_lr: float | None = setting(flag=flags.hparam_default("policy_lr"))
    disc_lr: float | None = setting(flag=flags.hparam_default("disc_lr"))
    gp_coef: float | None = setting(text=common.method_default_text("gp_coef"))
    shaping_coef: float | None = setting(flag=flags.hparam_default("shaping_coef"))
    activation_coef: float | None = setting(legacy=0.0, text="1e-4 on MuJoCo tasks, 0 on goal tasks")
    demos: int | None = setting(state=True, text="500 goal tasks, 100 imitation, 1000 transfer tasks")
    demos_file: str | None = setting(state=True, text="none")
    demo_actions: str | None = setting(legacy='sample', flag="mean")
    keep_falls: bool = setting(False, legacy=True)
    physics: str | None = setting(legacy=None, text="fast; demos are generated under the same one")
    demo_action_bound: float | None = setting(
        legacy=1.0, text="0.97 on MuJoCo tasks, whose experts act at the tanh bounds; 1 on goal tasks")
    theta: float | None = setting(legacy=None, text="5")
    k: float | None = setting(legacy=None, text="0.5")
    advantage_norm: str | None = setting(legacy='batch', flag=flags.config_default("advantage_norm"))
    value_clip: bool = setting(False, legacy=False)
    target_potential: str | None = setting(legacy='update', flag=flags.config_default("target_potential"))
    timeouts_as_terminals: bool = setting(False, legacy=False)
    obs_norm: str | None = setting(legacy='policy', flag=flags.config_default("obs_norm"))
    obs_norm_stats: str | None = setting(legacy='ema', flag=flags.config_default("obs_norm_stats"))
    bc_warm_start: int | None = setting(legacy=0, flag=flags.config_default("bc_warm_start"))
    lr_decay: str | None = setting(legacy='none', flag=flags.config_default("lr_decay"))
    reward_norm: str | None = setting(legacy='none', flag=flags.config_default("reward_norm"))
    policy_std: str | None = setting(legacy='state', flag=flags.config_default("policy_std"))
    ppo_target_kl: float | None = setting(legacy=0.0, flag=flags.config_default("ppo_target_kl"))
    ppo_adam: str | None = setting(legacy='table3', flag=flags.config_default("ppo_adam"))
    ppo_epochs: int | None = setting(legacy=3, text="per task, " + common.task_default_text("ppo_epochs"))
    ppo_minibatches: int | None = setting(legacy=5, text="per task, " + common.task_default_text("ppo_minibatches"))
    disc_steps: int | None = setting(legacy=15, text="per task, " + common.task_default_text("disc_steps"))
    disc_minibatch: int | None = setting(legacy=512, text="per task, " + common.task_default_text("disc_minibatch"))
    disc_rollouts: int | None = setting(text="per task, " + common.task_default_text("disc_rollouts"))
    env_param: tuple | None = setting(legacy=None, text="none")
    grid: str | None = setting(state=True, legacy=None, text="none: the seeds alone")
    shard: str | None = setting(legacy="none", flag="none")
    eval_episodes: int | None = setting(safe=True, text="500 goal tasks, 20 MuJoCo tasks")
    eval_every: int | None = setting(safe=True, legacy=0, flag=0, text="0: only the final evaluation")
    video: bool = setting(False, safe=True)
    time_budget: float | None = setting(safe=True, text="none")
    chunk: int | None = setting(state=True, flag=10)
    out: str | None = setting(recorded=False, flag="runs")
    name: str | None = setting(recorded=False, text="<env>-<algo>-<timestamp>")
    overwrite: bool = setting(False, recorded=False)
    no_plots: bool = setting(False, safe=True)
    checkpoint_every: int | None = setting(safe=True, flag=5)
    resume: str | None = setting(recorded=False, text="none")
    force: bool = setting(False, recorded=False)

    def argv(self) -> list:
        """The `experiments.run` command line of this spec: a flag for each field that is set."""
        out = []
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            flag = "--" + f.name.replace("_", "-")
            if value is None or value is False:
                continue
            if value is True:
                out.append(flag)
            elif f.name == "env_param":
                for item in value:
                    out += [flag, str(item)]
            else:
                out += [flag, repr(value) if isinstance(value, float) else str(value)]
        return out


_FIELDS = dataclasses.fields(RunSpec)
# What `experiments.run --resume` reads from the fields' `setting`s.
RUN_ARGS = tuple(f.name for f in _FIELDS if f.metadata["recorded"])
STATE_ARGS = tuple(f.name for f in _FIELDS if f.metadata["state"])
SAFE_OVERRIDES = tuple(f.name for f in _FIELDS if f.metadata["safe"])
LEGACY_ARGS = {f.name: f.metadata["legacy"] for f in _FIELDS if "legacy" in f.metadata}


class RunResult(NamedTuple):
    """A finished run directory, read back.

    run_dir: its path; config: config.json (the resolved settings, `args` among them); evaluation:
    eval.json (the final mean-action evaluation, per seed and pooled, with `last_quarter` on MuJoCo
    tasks, and `grid`: a summary per value of a --grid run); policy_files / reward_files: one per seed,
    per lane of a grid (value-major; no reward file for methods without a learned reward, e.g. bc or
    PPO on the task's reward)."""
    run_dir: str
    config: dict
    evaluation: dict
    policy_files: tuple
    reward_files: tuple

    @classmethod
    def read(cls, run_dir: str) -> "RunResult":
        """The result in a finished run directory; ValueError naming the file where one is missing."""
        found = {}
        for name in ("config.json", "eval.json"):
            path = os.path.join(run_dir, name)
            if not os.path.isfile(path):
                raise ValueError(f"{path}: no such file (not a finished experiments.run directory)")
            with open(path) as f:
                found[name] = json.load(f)
        seeds = int(found["config.json"].get("lanes", found["config.json"].get("seeds", 1)))  # a grid's seeds x values
        files = {kind: tuple(os.path.join(run_dir, outputs.artifact_name(kind, i, seeds)) for i in range(seeds))
                 for kind in ("policy", "reward")}
        rewards = files["reward"] if all(os.path.isfile(p) for p in files["reward"]) else ()
        return cls(run_dir, found["config.json"], found["eval.json"], files["policy"], rewards)

    def policy(self, seed_index: int = 0):
        """Seed `seed_index`'s policy as pure functions of raw observations (`cairl_jax.load_policy`)."""
        return load_policy(self.policy_files[seed_index])

    def reward(self, seed_index: int = 0):
        """Seed `seed_index`'s learned reward (`cairl_jax.load_reward`); ValueError where the method has none."""
        if not self.reward_files:
            raise ValueError(f"{self.run_dir}: the method {self.config.get('algo')!r} wrote no reward file")
        return load_reward(self.reward_files[seed_index])
