"""The flags that several commands share, each declared once: its spelling, type, metavar and what
it means. A command adds one with its own default (and, where its reading is narrower, its own
words for what it counts), e.g.

    flags.add(p, "num_envs", None, "per env, see README")
    flags.add(p, "seeds", 4, what="seeds per grid value, all lanes of one vmapped program")

The bench subcommands' --num-envs / --seeds (comma-separated lists of sizes) and evaluate's
--physics (a list of presets, or 'none') mean other things under the same names: they stay their own.
"""
from __future__ import annotations

import argparse
import math

import dataclasses

from cairl_jax import config as config_lib
from cairl_jax.demos import DEMO_ACTIONS


def finite_float(text: str) -> float:
    """argparse `type=` for float flags: a finite number (inf and nan are refused by name)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def nonnegative_float(text: str) -> float:
    """argparse `type=` for float flags that may be 0 but not below: a finite number >= 0."""
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def nonnegative_int(text: str) -> int:
    """argparse `type=` for count flags that may be 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


# name -> (argparse keyword arguments, what the flag means)
SPECS = {
    "seeds": (dict(type=int), "seeds, trained as one vmapped program"),
    "seed": (dict(type=int), "base random seed; seed i of a run uses split(PRNGKey(seed))[i]"),
    "iterations": (dict(type=int), "training iterations"),
    "num_envs": (dict(type=int), "parallel envs per seed"),
    "unroll_length": (dict(type=int), "steps per env per iteration (num_envs x unroll_length env steps each)"),
    "ppo_epochs": (dict(type=int), "PPO passes over each rollout"),
    "ppo_minibatches": (dict(type=int), "PPO minibatches per pass (ppo_epochs x ppo_minibatches gradient steps per iteration)"),
    "disc_steps": (dict(type=int), "gradient steps per discriminator per iteration"),
    "disc_minibatch": (dict(type=int), "rows from each of the policy and expert batches per discriminator step"),
    "disc_rollouts": (dict(type=int, metavar="K"), "the discriminators draw policy rows from this rollout and the "
                                                   "K-1 before it (Table 3's 'discriminator rollouts' read as a replay)"),
    "eval_episodes": (dict(type=int), "evaluation episodes per seed"),
    "chunk": (dict(type=int), "iterations per jitted chunk between progress updates"),
    "physics": (dict(metavar="PRESET"), "MuJoCo tasks: the simulation preset, 'fast' (brax's MJX models) or "
                                        "'standard' (Gymnasium v4's model files, as far as MJX allows)"),
    "demo_actions": (dict(metavar="MODE"), "how the shipped expert acts when the demos are generated: 'mean' (its "
                                           "deterministic mean action, the expert acting as one) or 'sample' "
                                           "(actions drawn with its noise)"),
    "keep_falls": (dict(action="store_true"), "keep generated demo episodes that ended in a fall (otherwise they are "
                                              "dropped and more are rolled out)"),
    "demo_action_bound": (dict(type=finite_float, metavar="B"), "clip the expert's actions to [-B, B] before "
                                                                "training, 0 < B <= 1; 1 keeps them as recorded"),
    "demos": (dict(type=int), "expert episodes to use"),
    "demos_file": (dict(metavar="PATH"), "a demo .npz (format of `python -m experiments.demos`) instead of the "
                                         "shipped expert's"),
    "theta": (dict(type=finite_float, metavar="DEG"), "slope_hopper / slope_walker2d: the floor's tilt in degrees, "
                                                      "in [1, 15]"),
    "k": (dict(type=finite_float), "crippled_ant: the front legs' joint and control ranges scaled by k, one of 0.01, "
                                   "0.25, 0.5, 0.75, 1 (the paper's)"),
    "env_param": (dict(action="append", metavar="NAME=VALUE"),
                  "a task parameter of envs_mjx.make, repeatable, e.g. episode_length=100, goal_radius=2, walls=false "
                  "(the multi-goal tasks), observation=full (multigoal_ant: the whole state, not the paper's [torso "
                  "xy, joint angles]); the demos use it too"),
    "eval_every": (dict(type=int, metavar="N"),
                   "also evaluate the policy (its mean action on the MuJoCo tasks, sampled actions on the goal tasks, "
                   "as the final evaluation; --eval-episodes episodes a seed) at the first chunk boundary past every N "
                   "iterations, into evals.jsonl; eval.json's last_quarter then says how low it went in the last "
                   "quarter of training"),
    "video": (dict(action="store_true"), "MuJoCo tasks: also write policy.gif, an animation of one episode of the "
                                         "final policy"),
    "time_budget": (dict(type=finite_float, metavar="SECONDS"),
                    "stop training at the first chunk boundary after SECONDS of wall time (compile included), then "
                    "evaluate and finish as usual; eval.json records the iterations done"),
    "grid": (dict(metavar="FIELD=V1,V2,..."),
             "vary one float hyperparameter (an HParams field, e.g. alpha=0.1,1,10) or the task's parameter (theta on "
             "slope_hopper / slope_walker2d, k on crippled_ant: each lane in its own env), or the number of expert "
             "episodes (experiments.run: demos=4,100, each lane with its own demo set, as --demos N would draw it), "
             "over lanes of the one program: every value with every seed (the seeds' keys are the same for each "
             "value); eval.json's grid holds a summary per value (python -m experiments.split_grid makes each "
             "value's lanes a run folder of its own)"),
    "shard": (dict(choices=("none", "seeds", "envs")),
              "run over all local devices: 'seeds' splits the lanes (seeds x grid values) over them, 'envs' each "
              "lane's env batch (parameters replicated); the count must divide evenly. Same results as one device "
              "up to reduction order"),
    "out": (dict(), "parent directory of run directories"),
    "name": (dict(), "run directory name"),
    "overwrite": (dict(action="store_true"), "replace an existing run directory of the same name"),
    "no_plots": (dict(action="store_true"), "skip the PNG figures"),
    "checkpoint_every": (dict(type=int), "save a checkpoint every K chunks, in <run dir>/checkpoints/ (last 3 kept)"),
    "resume": (dict(metavar="PATH"), "continue the run in PATH (a .partial or finished run directory) from its "
                                     "latest checkpoint"),
    "force": (dict(action="store_true"), "with --resume, let the safe flags differ from the saved config"),
    # The float hyperparameters that are `HParams` fields of the same name (HPARAM_FLAGS).
    "alpha": (dict(type=finite_float), "temperature alpha: the policy's reward is alpha * r minus alpha * log(pi/u)"),
    "policy_lr": (dict(type=finite_float), "policy/value learning rate"),
    "disc_lr": (dict(type=finite_float), "discriminator learning rate"),
    "gp_coef": (dict(type=finite_float), "gradient penalty eta"),
    "shaping_coef": (dict(type=finite_float), "CAIRL shaping regulariser lambda"),
    "activation_coef": (dict(type=finite_float), "CAIRL: L2 coefficient on r_theta's pre-softplus output, which "
                                                 "keeps the softplus unit from dying at its floor; not in the paper"),
    # The PPO / CAIRL choices that are `Config` fields of the same name: their defaults are Config's.
    "advantage_norm": (dict(choices=config_lib.ADVANTAGE_NORMS),
                       "standardise Eq. 19's advantages over the whole rollout ('batch'), over each PPO minibatch "
                       "('minibatch', as OpenAI baselines' PPO2), or not at all ('none')"),
    "value_clip": (dict(action="store_true"), "PPO2's clipped value loss, max((V - t)^2, (V_old + clip(V - V_old, "
                                              "-0.2, 0.2) - t)^2) (default: the plain squared error)"),
    "target_potential": (dict(choices=config_lib.TARGET_POTENTIALS),
                         "CAIRL: evaluate h_bar(s') = stop_grad(h(s')) once per discriminator update ('update') or "
                         "at every gradient step with the current parameters ('step', App. D.2)"),
    "timeouts_as_terminals": (dict(action="store_true"),
                              "end an episode cut by the time limit as a true terminal (value 0, CAIRL's h_bar = 0), "
                              "as OpenAI baselines' PPO2 does (default: a cut bootstraps)"),
    "obs_norm": (dict(choices=config_lib.OBS_NORMS),
                 "what the observation normaliser of every network averages: the policy's rollouts ('policy') "
                 "or those and the expert rows in equal parts ('pooled')"),
    "obs_norm_stats": (dict(choices=config_lib.OBS_NORM_STATS),
                       "how the observation normaliser weighs the rollouts over time: an EMA of decay 0.99 an "
                       "iteration ('ema': about the last 100 rollouts) or every rollout so far alike ('cumulative', "
                       "as OpenAI baselines' VecNormalize and brax's running statistics, which settle as training "
                       "goes on)"),
    "bc_warm_start": (dict(type=nonnegative_int, metavar="N"),
                      "N iterations of behavioural cloning on the demos before the first adversarial iteration "
                      "(not in the paper; 0: none). The policy, its observation normaliser and the envs carry on "
                      "from them; they run inside the state's init, before the progress bar starts"),
    "lr_decay": (dict(choices=config_lib.LR_DECAYS),
                 "scale the learning rates by 1 - i / --iterations at iteration i: the policy's ('policy', as "
                 "OpenAI baselines' PPO2 on MuJoCo) or the policy's and the discriminators' ('all'); 'none': "
                 "constant. A --resume with other --iterations moves the schedule"),
    "reward_norm": (dict(choices=config_lib.REWARD_NORMS),
                    "divide the policy's reward (its regulariser included) by the std of the discounted return, "
                    "an EMA over rollouts ('return', OpenAI baselines' VecNormalize on MuJoCo), or not ('none')"),
    "policy_std": (dict(choices=config_lib.POLICY_STDS),
                   "the policy's std: a network of the state ('state': App. D.2's std network) or one learned "
                   "vector for every state ('param', OpenAI baselines' PPO2 policies)"),
    "ppo_target_kl": (dict(type=nonnegative_float, metavar="KL"),
                      "stop each PPO update early, skipping its later minibatch steps, once a minibatch's "
                      "approximate KL to the rollout's policy passes 1.5 x KL (Spinning Up's PPO, SB3's "
                      "target_kl); 0: every step is taken"),
    "ppo_adam": (dict(choices=tuple(config_lib.PPO_ADAM_BETAS)),
                 "the policy and value networks' Adam: Table 3's Adam(0, 0.99) ('table3') or Adam's own betas (0.9, "
                 "0.999) ('standard', as OpenAI baselines' PPO2 and brax's PPO); the discriminators keep Table 3's"),
}

# The flags above that set the `HParams` field of their name (a command gives each its default:
# `hparam_default`, or the task's where it is per task).
HPARAM_FLAGS = ("alpha", "policy_lr", "disc_lr", "gp_coef", "shaping_coef", "activation_coef")


def hparam_default(name: str) -> float:
    """The default of `HParams` field `name`."""
    return config_lib.HParams._field_defaults[name]


# The flags above that set the `Config` field of their name, with Config's default.
CONFIG_FLAGS = ("advantage_norm", "value_clip", "target_potential", "timeouts_as_terminals", "obs_norm", "obs_norm_stats",
                "bc_warm_start", "lr_decay", "reward_norm", "policy_std", "ppo_target_kl", "ppo_adam")


def config_default(name: str):
    """The default of `Config` field `name`: the one default of a CONFIG_FLAGS flag."""
    return {f.name: f.default for f in dataclasses.fields(config_lib.Config)}[name]

_AT_LEAST_1 = (lambda v: v >= 1, "must be >= 1")
# name -> (what a valid value satisfies, what the message says otherwise); `check` applies them.
RULES = {
    **{name: _AT_LEAST_1 for name in ("seeds", "iterations", "num_envs", "unroll_length", "ppo_epochs",
                                      "ppo_minibatches", "disc_steps", "disc_minibatch", "disc_rollouts",
                                      "eval_episodes", "chunk", "demos", "checkpoint_every")},
    "seed": (lambda v: v >= 0, "must be >= 0"),
    **{name: (lambda v: v > 0, "must be > 0") for name in ("alpha", "policy_lr", "disc_lr")},
    **{name: (lambda v: v >= 0, "must be >= 0") for name in ("gp_coef", "shaping_coef")},
    "demo_action_bound": (lambda v: 0 < v <= 1, "must be in (0, 1]"),
    "activation_coef": (lambda v: v >= 0, "must be >= 0"),
}


def check(p: argparse.ArgumentParser, args, names) -> None:
    """Each flag of `names` that is set (not None) satisfies its rule; otherwise p.error (exit 2) naming
    it, e.g. "--seeds must be >= 1, got 0". --demo-actions must be one of the demo modes."""
    for name in names:
        value = getattr(args, name, None)
        if value is None:
            continue
        if name == "demo_actions":
            if value not in DEMO_ACTIONS:
                p.error(f"--demo-actions: unknown mode {value!r}; valid choices: {', '.join(DEMO_ACTIONS)}")
            continue
        valid, rule = RULES[name]
        if not valid(value):
            p.error(f"--{name.replace('_', '-')} {rule}, got {value}")


def add(p: argparse.ArgumentParser, name: str, default, default_text: str | None = None, what: str | None = None):
    """Adds the shared flag `name` (e.g. "num_envs" -> --num-envs) to p with this command's default;
    its help is `what` (default: the shared description) and "(default <default_text or default>)"."""
    kwargs, meaning = SPECS[name]
    if kwargs.get("action") == "store_true":
        return p.add_argument("--" + name.replace("_", "-"), help=what or meaning, **kwargs)
    shown = default_text if default_text is not None else default
    return p.add_argument("--" + name.replace("_", "-"), default=default, help=f"{what or meaning} (default {shown})",
                          **kwargs)
