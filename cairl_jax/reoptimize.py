"""Re-optimising a learned reward: a fresh policy trained from scratch with our PPO on an imitation run's
frozen reward (its reward files), beside PPO on the true reward, each scored on the true reward.

    progs = programs(config, run_hparams, [load_reward(p) for p in reward_files], eval_episodes=20)
    state = progs.init_learner(reward.params, reward.obs_stats, key)
    state, curve = train_curve(state, functools.partial(progs.run_learner, reward.params, reward.obs_stats),
                               progs.score, even_chunks(iterations, 10), config.batch_size, print)

The learner's per-step reward is what the run's policy was trained on in form: CAIRL's alpha (r_theta -
log(pi/u)) (its KL regulariser), and alpha (r - log pi) for AIRL's g, GAIL's and FAIRL's rewards
(entropy-regularised, as MaxEnt IRL re-optimises); a method of one's own brings its own regulariser.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import numpy as np

from cairl_jax import methods, multiseed, outputs, rollout
from cairl_jax.config import Config, HParams
from cairl_jax.methods import ENV_REWARD, Method
from cairl_jax.reward_io import with_learned_reward
from cairl_jax.train import make_trainer
from cairl_jax.types import zero_transitions


# The per-step regulariser the re-optimising learner adds to each kind of learned reward; a "method"
# file's is its method's own (`regulariser_of`).
REGULARISERS = {"cairl": methods.kl_to_uniform, "airl": methods.entropy_bonus, "gail": methods.entropy_bonus,
                "fairl": methods.entropy_bonus}


def regulariser_of(reward) -> Callable:
    """The regulariser a re-optimising learner adds to the loaded reward `reward` (a LearnedReward)."""
    if reward.kind in REGULARISERS:
        return REGULARISERS[reward.kind]
    return methods.resolve(reward.metadata["algo"]).regulariser


ORACLE_REWARD_SCALE = 0.1  # the experts' reward scale (the expert command's default --reward-scale)


def even_chunks(iterations: int, evals: int) -> list:
    """Iterations per chunk: `evals` chunks as even as they go (at most two sizes: two compilations)."""
    base, extra = divmod(iterations, evals)
    return [base + 1] * extra + [base] * (evals - extra)


class Programs(NamedTuple):
    """The compiled pieces of a re-optimisation: the learner on a reward file's parameters (rp, rs),
    PPO on the true reward, and the evaluation in the true env (its score dict per policy)."""

    init_learner: Callable  # (rp, rs, key) -> TrainState
    run_learner: Callable  # (rp, rs, state, n) -> (state, metrics [n])
    init_oracle: Callable  # key -> TrainState
    run_oracle: Callable  # (state, n) -> (state, metrics [n])
    score: Callable  # (policy params, obs stats) -> {"return", "length", and "success" or "distance"}
    alpha: float


def programs(config: Config, run_hparams: dict, rewards, eval_episodes: int, seed: int = 0) -> Programs:
    """The programs that re-optimise `rewards` (`cairl_jax.load_reward`'s LearnedReward, one per seed of a
    run, all of one kind) with `config`'s PPO in its env, at the run's hyperparameters `run_hparams` (its
    config.json's "hparams") and its reward's alpha; the oracle at ORACLE_REWARD_SCALE; the score over
    `eval_episodes` sampled-action episodes with the key PRNGKey(20_000 + seed)."""
    env = multiseed.make_env(config)
    hp_run = {k: float(v) for k, v in run_hparams.items() if k in HParams._fields and v is not None}
    alpha = float(rewards[0].metadata.get("alpha", hp_run.get("alpha", 1.0)))
    hp = HParams(**{**hp_run, "alpha": alpha}).as_arrays()
    hp_oracle = HParams(**{**hp_run, "alpha": ORACLE_REWARD_SCALE}).as_arrays()
    # The trainer samples "expert" rows every step; PPO on a fixed reward ignores them.
    dummy = zero_transitions(2, env.observation_size, env.action_size)
    apply = rewards[0].apply

    def learner(reward_params, reward_stats):  # the reward's parameters are arguments: one program for every file
        wrapped = with_learned_reward(env, lambda o, a: apply(reward_params, reward_stats, o, a))
        return make_trainer(config, wrapped, Method(ENV_REWARD.estimator, regulariser_of(rewards[0])))

    oracle = make_trainer(config, env, ENV_REWARD)
    eval_key = jax.random.PRNGKey(20_000 + seed)
    evaluate = jax.jit(lambda p, s: rollout.evaluate(env, oracle.policy, p, s, eval_key, eval_episodes,
                                                     env.episode_length, "sample"))

    def score(policy_params, obs_stats) -> dict:
        ev = jax.device_get(evaluate(policy_params, obs_stats))
        out = {"return": float(np.mean(ev["return"])), "length": float(np.mean(ev["length"]))}
        if "goal_index" in ev:
            out["success"] = float(np.mean(np.asarray(ev["goal_index"]) >= 0))
        if "x_position" in ev:
            out["distance"] = float(np.mean(ev["x_position"]))
        return out

    return Programs(jax.jit(lambda rp, rs, key: learner(rp, rs).init(key, hp, dummy)),
                    jax.jit(lambda rp, rs, st, n: learner(rp, rs).run(st, hp, dummy, n), static_argnums=3),
                    jax.jit(lambda key: oracle.init(key, hp_oracle, dummy)),
                    jax.jit(lambda st, n: oracle.run(st, hp_oracle, dummy, n), static_argnums=1), score, alpha)


def train_curve(state, step, score, chunks, steps_per_iteration, progress):
    """Trains `state` with step(state, n) over `chunks`, scoring the policy before and after each
    chunk: (final state, [{"iteration", "env_steps", score..., "learned_return"}])."""
    curve = [{"iteration": 0, "env_steps": 0, **score(state.params["policy"], state.obs_stats)}]
    for n in chunks:
        state, metrics = step(state, n)
        done = curve[-1]["iteration"] + n
        curve.append({"iteration": done, "env_steps": done * steps_per_iteration,
                      **score(state.params["policy"], state.obs_stats),
                      # the training episodes' own return (of the learned reward, for a learner)
                      "learned_return": outputs.finite_or_none(np.nanmean(np.asarray(metrics["episode_return"])))})
        progress(curve[-1])
    return state, curve
