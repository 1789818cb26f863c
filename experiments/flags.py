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
}


def add(p: argparse.ArgumentParser, name: str, default, default_text: str | None = None, what: str | None = None):
    """Adds the shared flag `name` (e.g. "num_envs" -> --num-envs) to p with this command's default;
    its help is `what` (default: the shared description) and "(default <default_text or default>)"."""
    kwargs, meaning = SPECS[name]
    shown = default_text if default_text is not None else default
    return p.add_argument("--" + name.replace("_", "-"), default=default, help=f"{what or meaning} (default {shown})",
                          **kwargs)
