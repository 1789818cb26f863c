"""The examples' shared driver: train a `Method` on the multi-goal task through `make_trainer`, from
the scripted expert's demos, and report episode length and success."""
import argparse

import jax
import jax.numpy as jnp

import envs_mjx
from cairl_jax import Config, HParams, Method, make_trainer
from cairl_jax.demos import collect_multigoal_demos, episode_stats


def train(method: Method, config: Config, hp: HParams = HParams(), demos: int = 200, seed: int = 0,
          eval_episodes: int = 200):
    """(evaluation stats, per-iteration metrics) of `method` trained for config.num_iterations."""
    env = envs_mjx.make(config.env)
    expert = jax.tree_util.tree_map(jnp.asarray, collect_multigoal_demos(config.env, jax.random.PRNGKey(seed + 1),
                                                                         demos).transitions)
    trainer = make_trainer(config, env, method)
    hp = hp.as_arrays()
    state = jax.jit(trainer.init)(jax.random.PRNGKey(seed), hp, expert)
    state, metrics = jax.jit(trainer.run, static_argnums=3)(state, hp, expert, config.num_iterations)
    ev = jax.jit(trainer.evaluate, static_argnums=2)(state, jax.random.PRNGKey(seed + 2), eval_episodes)
    return episode_stats(ev["length"], ev["goal_index"].astype(jnp.int32)), metrics


def cli(method: Method, doc: str) -> None:
    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--iterations", type=int, default=50, help="training iterations (default 50)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    args = parser.parse_args()
    stats, _ = train(method, Config(env="multigoal", num_iterations=args.iterations), seed=args.seed)
    print({k: v for k, v in stats.items() if k in ("episode_length_mean", "success", "right_ratio")})
