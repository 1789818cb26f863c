"""Learning that actually happens: CAIRL's policy, trained from demos alone, reaches the goals."""
import jax
import numpy as np

from cairl_jax import tasks
import envs_mjx
from cairl_jax.config import Config, HParams
from cairl_jax.demos import collect_multigoal_demos
from cairl_jax.methods import METHODS
from cairl_jax.train import make_trainer


def test_cairl_reaches_multigoal_targets():
    env = envs_mjx.make("multigoal")
    demos = collect_multigoal_demos("multigoal", jax.random.PRNGKey(0), 300)
    expert = jax.tree_util.tree_map(jax.numpy.asarray, demos.transitions)
    config = Config(env="multigoal", algo="cairl", num_iterations=60)
    trainer = make_trainer(config, env, METHODS[config.algo])
    hp = HParams(alpha=1.0).as_arrays()
    evaluate = jax.jit(trainer.evaluate, static_argnums=2)
    state = jax.jit(trainer.init)(jax.random.PRNGKey(3), hp, expert)
    before = evaluate(state, jax.random.PRNGKey(4), 200)
    state, _ = jax.jit(trainer.run, static_argnums=3)(state, hp, expert, config.num_iterations)
    ev = evaluate(state, jax.random.PRNGKey(4), 200)
    length, goal = np.asarray(ev["length"]), np.asarray(ev["goal_index"])
    # Before training the policy wanders and takes far longer than the expert.
    assert np.mean(np.asarray(before["length"])) > 30, np.mean(np.asarray(before["length"]))
    # After 60 iterations it goes to a goal, about as fast as the expert (7.5 steps).
    assert np.mean(goal >= 0) > 0.9, np.mean(goal >= 0)
    assert np.mean(length) < 20, np.mean(length)


def test_hopper_at_its_default_setting_improves_its_true_return(tmp_path):
    """`experiments.run --env hopper` as shipped (CAIRL+softplus, 64 envs x 32 steps, 10 x 8 PPO steps,
    three discriminator rollouts), cut to 20 iterations: the env's own return of the episodes that end
    rises from the first iterations to the last (on the full default it climbs to the expert's)."""
    import json

    from experiments import run

    assert run.main(["--env", "hopper", "--iterations", "20", "--chunk", "20", "--demos", "3", "--eval-episodes", "2",
                     "--no-plots", "--out", str(tmp_path), "--name", "h"]) == 0
    config = json.loads((tmp_path / "h" / "config.json").read_text())["config"]
    d = tasks.env_defaults("hopper")
    assert {k: config[k] for k in ("num_envs", "ppo_epochs", "ppo_minibatches", "disc_rollouts")} == {
        k: d[k] for k in ("num_envs", "ppo_epochs", "ppo_minibatches", "disc_rollouts")}
    rows = [json.loads(line) for line in (tmp_path / "h" / "metrics.jsonl").read_text().splitlines()]
    ret = {r["iteration"]: r["episode_return"] for r in rows}
    first, last = np.nanmean([ret[i] for i in range(1, 5)]), np.nanmean([ret[i] for i in range(17, 21)])
    assert last > 2 * first, (first, last)
