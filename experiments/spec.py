"""One run as a typed value: `RunSpec` (what to run) and `RunResult` (what it left).

    from experiments.run import run
    from experiments.spec import RunSpec

    result = run(RunSpec(env="hopper", demos=4, seeds=3, iterations=300, out="runs", name="h"))
    result.evaluation["return_mean"], result.policy(0).act(obs), result.reward(0)

A field left at None (False for a switch) takes `python -m experiments.run`'s default, the task's
own where the setting is per task (`experiments.common.ENV_DEFAULTS`): the command's parser holds
every default and every check, so a spec and the flags it stands for are one run, validated once.
`RunSpec.argv()` is that command line.
"""
from __future__ import annotations

import dataclasses
import json
import os
from typing import NamedTuple

from cairl_jax import load_policy, load_reward
from experiments import common


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """Every setting of `python -m experiments.run`, one field per flag (`--num-envs` is `num_envs`).

    None: the command's default (see `python -m experiments.run --help`). `env_param` is a tuple of
    "KEY=VALUE" strings, the repeated `--env-param` flag."""
    env: str | None = None
    algo: str | None = None
    seeds: int | None = None
    seed: int | None = None
    iterations: int | None = None
    num_envs: int | None = None
    unroll_length: int | None = None
    alpha: float | None = None
    policy_lr: float | None = None
    disc_lr: float | None = None
    gp_coef: float | None = None
    shaping_coef: float | None = None
    activation_coef: float | None = None
    demos: int | None = None
    demos_file: str | None = None
    demo_actions: str | None = None
    keep_falls: bool = False
    physics: str | None = None
    demo_action_bound: float | None = None
    theta: float | None = None
    k: float | None = None
    advantage_norm: str | None = None
    value_clip: bool = False
    target_potential: str | None = None
    timeouts_as_terminals: bool = False
    obs_norm: str | None = None
    bc_warm_start: int | None = None
    lr_decay: str | None = None
    reward_norm: str | None = None
    policy_std: str | None = None
    ppo_epochs: int | None = None
    ppo_minibatches: int | None = None
    disc_steps: int | None = None
    disc_minibatch: int | None = None
    disc_rollouts: int | None = None
    env_param: tuple | None = None
    eval_episodes: int | None = None
    eval_every: int | None = None
    video: bool = False
    time_budget: float | None = None
    chunk: int | None = None
    out: str | None = None
    name: str | None = None
    overwrite: bool = False
    no_plots: bool = False
    checkpoint_every: int | None = None
    resume: str | None = None
    force: bool = False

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


class RunResult(NamedTuple):
    """A finished run directory, read back.

    run_dir: its path; config: config.json (the resolved settings, `args` among them); evaluation:
    eval.json (the final mean-action evaluation, per seed and pooled, with `last_quarter` on MuJoCo
    tasks); policy_files / reward_files: one per seed (no reward file for methods without a learned
    reward, e.g. bc or PPO on the task's reward)."""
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
        seeds = int(found["config.json"].get("seeds", 1))
        files = {kind: tuple(os.path.join(run_dir, common.artifact_name(kind, i, seeds)) for i in range(seeds))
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
