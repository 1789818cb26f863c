"""A new adversarial-imitation method in a few lines, trained through the library's own loop.

"State-only GAIL": a discriminator on s' alone (learning from observations), whose reward is
log D - log(1 - D) = d(s'). It is built from the library's pieces (`discriminator`,
`Discriminator`'s parts and its default logistic loss, `gradient_penalty`) without editing any
library file:

    python examples/custom_method.py --iterations 50
"""
from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp

import envs_mjx
from cairl_jax import Config, HParams, Method, make_trainer
from cairl_jax.demos import collect_multigoal_demos, episode_stats
from cairl_jax.estimators import Discriminator, disc_optimizer, discriminator, gradient_penalty
from cairl_jax.methods import entropy_bonus
from cairl_jax.networks import scalar_mlp


def state_only_gail(hp: HParams, hidden=(64, 64), num_steps=5, minibatch_size=256):
    net = scalar_mlp(hidden)

    def logit_of_next_obs(params, next_obs):
        return net.apply(params, next_obs)[..., 0]

    def logits(params, batch):
        return logit_of_next_obs(params, batch.next_obs)

    parts = Discriminator(
        init=lambda key, sample: net.init(key, sample.next_obs),
        logits=logits,
        reward=logits,  # log D - log(1 - D)
        regularisers=(gradient_penalty(lambda b: b.next_obs, logit_of_next_obs, hp.gp_coef),),
    )
    return discriminator(parts, disc_optimizer(hp.disc_lr), num_steps=num_steps, minibatch_size=minibatch_size)


# The method as a value, for `experiments.run --algo examples.custom_method:STATE_ONLY_GAIL`.
STATE_ONLY_GAIL = Method(lambda config, hp: state_only_gail(hp, config.hidden), entropy_bonus, "state-only GAIL")


def main(iterations: int = 50, hidden=(64, 64), eval_episodes: int = 200, seed: int = 0) -> dict:
    env = envs_mjx.make("multigoal")
    demos = collect_multigoal_demos("multigoal", jax.random.PRNGKey(seed + 1), 200)
    expert = jax.tree_util.tree_map(jnp.asarray, demos.transitions)
    config = Config(env="multigoal", num_iterations=iterations, hidden=hidden, policy="gaussian")
    # A method: its estimator as a function of the config and the (traceable) hyperparameters, and the
    # policy's per-step regulariser (here soft RL's entropy bonus).
    method = Method(lambda config, hp: state_only_gail(hp, hidden), entropy_bonus, "state-only GAIL")
    trainer = make_trainer(config, env, method)
    hp = HParams(alpha=0.1).as_arrays()
    state = jax.jit(trainer.init)(jax.random.PRNGKey(seed), hp, expert)
    state, metrics = jax.jit(trainer.run, static_argnums=3)(state, hp, expert, iterations)
    ev = jax.jit(trainer.evaluate, static_argnums=2)(state, jax.random.PRNGKey(seed + 2), eval_episodes)
    stats = episode_stats(ev["length"], ev["goal_index"].astype(jnp.int32))
    stats["first_episode_length"] = float(metrics["episode_length"][0])
    return stats


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--iterations", type=int, default=50, help="training iterations (default 50)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    a = parser.parse_args()
    print(main(a.iterations, seed=a.seed))
