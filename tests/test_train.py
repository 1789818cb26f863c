"""The training step as a pure function: jit == eager, vmap over seeds and hyperparameters,
determinism, and learning that actually happens."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_mjx
from cairl_jax.config import Config, HParams
from cairl_jax.methods import METHODS, resolve
from cairl_jax.train import make_train, make_trainer
from cairl_jax import multiseed, tasks

CAIRL = METHODS["cairl"]


def _leaves_close(a, b, rtol=1e-5, atol=1e-6):
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=rtol, atol=atol)


@pytest.fixture(scope="module")
def tiny_trainer(tiny_config):
    return make_trainer(tiny_config, envs_mjx.make("multigoal"), CAIRL)


def test_jit_equals_eager(tiny_trainer, expert):
    """One train_step run op by op gives the same new state as the compiled step."""
    hp = HParams().as_arrays()
    state = tiny_trainer.init(jax.random.PRNGKey(0), hp, expert)
    eager_state, eager_metrics = tiny_trainer.step(state, hp, expert)
    jit_state, jit_metrics = jax.jit(tiny_trainer.step)(state, hp, expert)
    _leaves_close(eager_state.params, jit_state.params, rtol=1e-4, atol=1e-5)
    _leaves_close(eager_metrics, jit_metrics, rtol=1e-3, atol=1e-4)
    assert int(jit_state.iteration) == 1


def test_vmapped_seeds_equal_single_runs_and_are_deterministic(tiny_config, expert):
    """vmap(train)(keys)[i] == train(keys[i]); the same key twice gives bitwise-identical results."""
    train = make_train(tiny_config, envs_mjx.make("multigoal"), expert, CAIRL)
    keys = jax.random.split(jax.random.PRNGKey(1), 3)
    hp = HParams().as_arrays()
    batched_state, batched_metrics = jax.jit(jax.vmap(train, in_axes=(0, None)))(keys, hp)
    single = jax.jit(train)
    state1, metrics1 = single(keys[1], hp)
    _leaves_close(jax.tree_util.tree_map(lambda x: x[1], batched_state.params), state1.params, rtol=1e-4, atol=1e-5)
    _leaves_close(jax.tree_util.tree_map(lambda x: x[1], batched_metrics), metrics1, rtol=1e-3, atol=1e-4)
    state1_again, metrics1_again = single(keys[1], hp)
    for x, y in zip(jax.tree_util.tree_leaves((state1, metrics1)), jax.tree_util.tree_leaves((state1_again, metrics1_again))):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    # Different seeds really differ.
    p0 = jax.tree_util.tree_leaves(batched_state.params)[0]
    assert not np.allclose(np.asarray(p0[0]), np.asarray(p0[1]))


def test_vmap_over_float_hyperparameters(tiny_config, expert):
    """One program over a batch of alphas and learning rates equals separate runs with each value."""
    train = make_train(tiny_config, envs_mjx.make("multigoal"), expert, CAIRL)
    hp = HParams(alpha=jnp.array([1.0, 0.1]), policy_lr=jnp.array([1e-4, 3e-4]), disc_lr=jnp.array([4e-4, 1e-3]),
                 gp_coef=jnp.asarray(1e-4), shaping_coef=jnp.array([1e-4, 1e-2]))
    axes = HParams(alpha=0, policy_lr=0, disc_lr=0, gp_coef=None, shaping_coef=0, activation_coef=None)
    key = jax.random.PRNGKey(2)
    batched, _ = jax.jit(jax.vmap(train, in_axes=(None, axes)))(key, hp)
    second = HParams(alpha=0.1, policy_lr=3e-4, disc_lr=1e-3, gp_coef=1e-4, shaping_coef=1e-2).as_arrays()
    alone, _ = jax.jit(train)(key, second)
    _leaves_close(jax.tree_util.tree_map(lambda x: x[1], batched.params), alone.params, rtol=1e-4, atol=1e-5)
    leaf = jax.tree_util.tree_leaves(batched.params)[-1]
    assert not np.allclose(np.asarray(leaf[0]), np.asarray(leaf[1]))


def test_bad_config_fails_with_field_name():
    with pytest.raises(ValueError, match="num_envs"):
        make_trainer(Config(num_envs=0), envs_mjx.make("multigoal"), CAIRL)
    with pytest.raises(ValueError, match="valid"):
        resolve("nope")


def test_discriminator_replay_holds_the_previous_rollouts(tiny_config, expert):
    """disc_rollouts = 2: the discriminators see this rollout's rows and the previous one's (scored by
    the current policy and normaliser); before a previous rollout exists, this one's rows twice."""
    import dataclasses

    from cairl_jax import normalization

    trainer = make_trainer(dataclasses.replace(tiny_config, disc_rollouts=2), envs_mjx.make("multigoal"), CAIRL)
    hp = HParams().as_arrays()
    act, step = jax.jit(trainer.stages.act), jax.jit(trainer.step)
    keys = jax.random.split(jax.random.PRNGKey(5), 2)
    state0 = trainer.init(jax.random.PRNGKey(4), hp, expert)
    n = tiny_config.batch_size
    assert jax.tree_util.tree_leaves(state0.replay)[0].shape[:2] == (1, n)
    acted0 = act(state0, expert, *keys)
    assert acted0.disc_rows.obs.shape[0] == 2 * n
    np.testing.assert_array_equal(acted0.disc_rows.obs[n:], acted0.disc_rows.obs[:n])  # the empty slot
    state1, _ = step(state0, hp, expert)
    # the step stored rollout 0's raw rows (its own act used the state's key, so compare within a step)
    acted_in_step = act(state0, expert, *jax.random.split(state0.key, 5)[1:3])
    np.testing.assert_array_equal(state1.replay.action[0], acted_in_step.traj.action.reshape(n, -1))
    acted1 = act(state1, expert, *keys)
    past = acted1.disc_rows
    np.testing.assert_array_equal(past.action[n:], state1.replay.action[0])
    np.testing.assert_allclose(past.obs[n:], normalization.normalize(acted1.obs_stats, state1.replay.obs[0]), rtol=1e-6)
    np.testing.assert_allclose(past.log_prob[n:], trainer.policy.log_prob(state1.params["policy"], past.obs[n:],
                                                                         past.action[n:]), rtol=1e-5, atol=1e-5)
    assert not np.array_equal(past.action[n:], past.action[:n])
    np.testing.assert_array_equal(acted1.replay.action[0], acted1.traj.action.reshape(n, -1))  # newest first


def _multigoal_trainer(config, expert, hp, **fields):
    """(trainer, state at init with PRNGKey(4)) of CAIRL on multigoal at `config` with `fields` replaced."""
    import dataclasses

    trainer = make_trainer(dataclasses.replace(config, **fields), envs_mjx.make("multigoal"), CAIRL)
    return trainer, trainer.init(jax.random.PRNGKey(4), hp, expert)


def test_pooled_obs_norm_averages_the_rollout_and_the_expert_rows(tiny_config, expert):
    """obs_norm="pooled": the first update's stats are the equal-parts mixture of the rollout's
    observations and the iteration's expert rows; "policy" (default) the rollout's alone. The
    normalised rows that the discriminators and PPO see use the new stats."""
    hp = HParams().as_arrays()
    keys = jax.random.split(jax.random.PRNGKey(5), 2)
    acted = {}
    for mode in ("policy", "pooled"):
        trainer, state = _multigoal_trainer(tiny_config, expert, hp, obs_norm=mode)
        acted[mode] = jax.jit(trainer.stages.act)(state, expert, *keys)
    pol, pooled = acted["policy"], acted["pooled"]
    np.testing.assert_array_equal(pol.traj.obs, pooled.traj.obs)  # same rollout: the stats are updated after it
    obs = np.asarray(pol.traj.obs, np.float64).reshape(-1, 2)
    np.testing.assert_allclose(pol.obs_stats.mean, obs.mean(0), rtol=1e-4, atol=1e-6)
    # the expert rows the stage drew, recovered from their normalised form under the pooled stats
    stats = pooled.obs_stats
    exp_obs = np.asarray(pooled.expert_rows.obs) * np.sqrt(np.asarray(stats.var) + 1e-8) + np.asarray(stats.mean)
    assert np.all(np.abs(np.asarray(pooled.expert_rows.obs)) < 10.0)  # none clipped, so the inversion holds
    mean = (obs.mean(0) + exp_obs.mean(0)) / 2
    var = (obs.var(0) + exp_obs.var(0)) / 2 + ((obs.mean(0) - exp_obs.mean(0)) / 2) ** 2
    np.testing.assert_allclose(stats.mean, mean, rtol=1e-3, atol=1e-4)
    np.testing.assert_allclose(stats.var, var, rtol=1e-3)
    assert np.all(np.asarray(stats.var) > np.asarray(pol.obs_stats.var))  # the expert's states lie further out
    np.testing.assert_allclose(pooled.policy_rows.obs,
                               (obs - np.asarray(stats.mean)) / np.sqrt(np.asarray(stats.var) + 1e-8), rtol=1e-4, atol=1e-5)
    with pytest.raises(ValueError, match="obs_norm"):
        make_trainer(Config(obs_norm="expert"), envs_mjx.make("multigoal"), CAIRL)


def test_cumulative_obs_norm_stats_weigh_every_rollout_so_far_alike(tiny_config, expert):
    """obs_norm_stats="cumulative": after two acting stages the normaliser's mean is the plain mean of
    both rollouts' observations; "ema" (default) keeps 0.99 of the first and 0.01 of the second."""
    hp = HParams().as_arrays()
    keys = jax.random.split(jax.random.PRNGKey(7), 4)
    for mode, w in (("cumulative", 0.5), ("ema", 0.99)):
        trainer, state = _multigoal_trainer(tiny_config, expert, hp, obs_norm_stats=mode)
        act = jax.jit(trainer.stages.act)
        first = act(state, expert, *keys[:2])
        second = act(state._replace(envs=first.envs, obs_stats=first.obs_stats), expert, *keys[2:])
        m1, m2 = (np.asarray(a.traj.obs, np.float64).reshape(-1, 2).mean(0) for a in (first, second))
        assert np.abs(m1 - m2).max() > 1e-3  # the two rollouts differ, so the weights are told apart
        np.testing.assert_allclose(second.obs_stats.mean, w * m1 + (1 - w) * m2, rtol=1e-4, atol=1e-6)
    with pytest.raises(ValueError, match="obs_norm_stats"):
        make_trainer(Config(obs_norm_stats="window"), envs_mjx.make("multigoal"), CAIRL)


def test_ppo_adam_reaches_the_policy_update(tiny_config, expert):
    """ppo_adam="standard" changes the PPO stage's result from the same state and rows (two gradient
    steps: Adam's first step is the same for any betas); an unknown name is refused."""
    hp = HParams().as_arrays()
    keys = jax.random.split(jax.random.PRNGKey(8), 3)
    policies = {}
    for name in ("table3", "standard"):
        trainer, state = _multigoal_trainer(tiny_config, expert, hp, ppo_adam=name)
        acted = jax.jit(trainer.stages.act)(state, expert, *keys[:2])
        learned = jax.jit(trainer.stages.update_reward)(state, hp, acted, keys[2])[1]
        params = jax.jit(trainer.stages.update_policy)(state, hp, acted, learned, keys[2])[0]
        policies[name] = jax.tree_util.tree_leaves(params["policy"])
    assert max(float(jnp.abs(a - b).max()) for a, b in zip(*policies.values())) > 0
    with pytest.raises(ValueError, match="ppo_adam"):
        make_trainer(Config(ppo_adam="sgd"), envs_mjx.make("multigoal"), CAIRL)


def test_bc_warm_start_is_the_bc_methods_iterations_on_the_policy_only(tiny_config, expert):
    """bc_warm_start=2: init's policy, normaliser, envs and key are those of two iterations of the BC
    method from the same init; value, estimator, replay and iteration stay at a plain init, and PPO's
    optimiser starts fresh."""
    import dataclasses

    env, hp, key = envs_mjx.make("multigoal"), HParams().as_arrays(), jax.random.PRNGKey(3)
    warm = jax.jit(make_trainer(dataclasses.replace(tiny_config, bc_warm_start=2), env, CAIRL).init)(key, hp, expert)
    plain = jax.jit(make_trainer(tiny_config, env, CAIRL).init)(key, hp, expert)
    bc = make_trainer(dataclasses.replace(tiny_config, algo="bc"), env, METHODS["bc"])
    ref = jax.jit(bc.run, static_argnums=3)(jax.jit(bc.init)(key, hp, expert), hp, expert, 2)[0]
    _leaves_close(warm.params["policy"], ref.params["policy"])
    _leaves_close((warm.obs_stats, warm.envs, warm.key), (ref.obs_stats, ref.envs, ref.key))
    assert not np.allclose(warm.params["policy"]["mean"]["params"]["Dense_0"]["kernel"],
                           plain.params["policy"]["mean"]["params"]["Dense_0"]["kernel"])  # it did train
    _leaves_close((warm.params["value"], warm.estimator_state, warm.replay, warm.opt_state, warm.iteration),
                  (plain.params["value"], plain.estimator_state, plain.replay, plain.opt_state, plain.iteration))
    with pytest.raises(ValueError, match="bc_warm_start"):
        make_trainer(Config(bc_warm_start=-1), env, CAIRL)


def test_per_minibatch_advantages_and_value_clip_change_only_what_they_should(tiny_config, expert):
    """advantage_norm="minibatch" standardises each PPO minibatch's advantages: with one minibatch per
    epoch that is the whole batch, so it equals "batch"; with two it does not; `ppo/grad_steps` counts
    the steps each shape took. value_clip at one epoch
    and one minibatch cannot bind (V = V_old at the only step), so it equals the plain loss too."""
    import dataclasses

    hp = HParams().as_arrays()
    state = make_trainer(tiny_config, envs_mjx.make("multigoal"), CAIRL).init(jax.random.PRNGKey(0), hp, expert)

    grad_steps = {}

    def params_after(**fields):
        config = dataclasses.replace(tiny_config, **fields)
        new_state, metrics = jax.jit(make_trainer(config, envs_mjx.make("multigoal"), CAIRL).step)(state, hp, expert)
        grad_steps[config.ppo_epochs, config.ppo_minibatches] = float(metrics["ppo/grad_steps"])
        assert float(metrics["est/state/grad_steps"]) == float(metrics["est/reward/grad_steps"]) == config.disc_steps
        return new_state.params

    one = dict(ppo_minibatches=1, ppo_epochs=1)
    plain_one = params_after(**one)
    _leaves_close(params_after(advantage_norm="minibatch", **one), plain_one, rtol=1e-4, atol=1e-6)
    _leaves_close(params_after(value_clip=True, **one), plain_one, rtol=1e-4, atol=1e-6)
    two_batch, two_minibatch = params_after(ppo_minibatches=2), params_after(ppo_minibatches=2, advantage_norm="minibatch")
    gap = max(float(jnp.max(jnp.abs(a - b))) for a, b in zip(jax.tree_util.tree_leaves(two_batch),
                                                             jax.tree_util.tree_leaves(two_minibatch)))
    assert gap > 1e-6
    # the update's shape is what the step runs: epochs x minibatches PPO steps, disc_steps per discriminator
    assert grad_steps == {(1, 1): 1.0, (tiny_config.ppo_epochs, 2): 2.0 * tiny_config.ppo_epochs}
    with pytest.raises(ValueError, match="advantage_norm"):
        make_trainer(Config(advantage_norm="rollout"), envs_mjx.make("multigoal"), CAIRL)
    with pytest.raises(ValueError, match="target_potential"):
        make_trainer(Config(target_potential="epoch"), envs_mjx.make("multigoal"), CAIRL)


def test_timeouts_as_terminals_turn_time_limit_cuts_into_terminals(tiny_config, expert):
    """With timeouts_as_terminals every time-limit cut of the rollout (and of the expert rows) is a true
    terminal and nothing is left truncated; without it the cuts stay truncations."""
    import dataclasses

    env = envs_mjx.make("multigoal", episode_length=3)  # the untrained policy hardly reaches a goal in 3 steps
    hp = HParams().as_arrays()
    cut_expert = expert._replace(truncated=jnp.ones_like(expert.truncated))
    rows = {}
    for flag in (False, True):
        trainer = make_trainer(dataclasses.replace(tiny_config, timeouts_as_terminals=flag), env, CAIRL)
        state = trainer.init(jax.random.PRNGKey(0), hp, cut_expert)
        k = jax.random.split(jax.random.PRNGKey(1))
        rows[flag] = jax.jit(trainer.stages.act)(state, cut_expert, k[0], k[1])
    plain, cut = rows[False], rows[True]
    assert float(jnp.sum(plain.traj.truncated)) > 0  # the limit cut episodes
    np.testing.assert_array_equal(cut.traj.terminated, jnp.maximum(plain.traj.terminated, plain.traj.truncated))
    assert float(jnp.sum(cut.traj.truncated)) == 0.0
    assert float(jnp.min(cut.expert_rows.terminated)) == 1.0 and float(jnp.min(plain.expert_rows.terminated)) == 0.0
    assert float(jnp.sum(cut.expert_rows.truncated)) == 0.0 and float(jnp.min(plain.expert_rows.truncated)) == 1.0


def test_lanes_take_their_task_parameter_from_the_hparams():
    """With config.vary_task_param, lane i of one vmapped init starts in the env built with
    hparams.task_param[i] (NaN: the env of env_params) and keeps that value (NaN: the env's own) in
    its state."""
    import dataclasses

    from cairl_jax.types import Transition

    config = Config(env="slope_hopper", algo="gail", num_envs=4, unroll_length=4, policy="gaussian",
                    env_params=(("theta", 5.0),), vary_task_param=True)
    env = envs_mjx.make("slope_hopper", theta=5.0)
    expert = Transition(*(jnp.zeros((8,) + s) for s in [(env.observation_size,), (env.action_size,), (),
                                                         (env.observation_size,), (), (), ()]), extras={})
    hp = HParams().as_arrays()
    lanes = hp._replace(task_param=jnp.array([12.0, jnp.nan]))
    axes = HParams(*[0 if f == "task_param" else None for f in HParams._fields])
    key = jax.random.PRNGKey(0)
    states = jax.jit(jax.vmap(make_trainer(config, env, METHODS["gail"]).init, in_axes=(None, axes, None)))(
        key, lanes, expert)
    np.testing.assert_allclose(states.task_param, [12.0, 5.0])  # the NaN lane: the env's own theta
    built = dataclasses.replace(config, env_params=(("theta", 12.0),), vary_task_param=False)
    alone = jax.jit(make_trainer(built, envs_mjx.make("slope_hopper", theta=12.0), METHODS["gail"]).init)(
        key, hp, expert)
    np.testing.assert_allclose(states.envs.state.obs[0], alone.envs.state.obs, atol=1e-6)
    assert np.max(np.abs(states.envs.state.obs[0] - states.envs.state.obs[1])) > 0  # the NaN lane: theta 5


def test_learning_rates_decay_linearly_to_zero_at_the_last_iteration(tiny_config, expert):
    """lr_decay: lr * (1 - i / N) at iteration i for the policy ("policy") or for the policy and the
    discriminators ("all"). A step at i = N changes neither the policy nor the discriminators (rates 0);
    at i = 0 it changes both, and the metrics carry the policy's rate."""
    import dataclasses

    from cairl_jax.train import learning_rates

    hp = HParams(policy_lr=2e-4, disc_lr=4e-4)
    n = tiny_config.num_iterations
    for decay, scaled in (("none", ()), ("policy", ("policy_lr",)), ("all", ("policy_lr", "disc_lr"))):
        at = learning_rates(dataclasses.replace(tiny_config, lr_decay=decay))
        for i in (0, 1, n, n + 2):
            got = at(hp, jnp.int32(i))
            for name in ("policy_lr", "disc_lr"):
                want = getattr(hp, name) * (max(0.0, 1 - i / n) if name in scaled else 1.0)
                np.testing.assert_allclose(float(getattr(got, name)), want, rtol=1e-6)
    trainer = make_trainer(dataclasses.replace(tiny_config, lr_decay="all"), envs_mjx.make("multigoal"), CAIRL)
    step = jax.jit(trainer.step)
    state = trainer.init(jax.random.PRNGKey(0), hp.as_arrays(), expert)
    from cairl_jax.estimators.base import DiscriminatorState

    def trained(s):  # the policy's and the discriminators' parameters (their optimisers' moments move anyway)
        parts = jax.tree_util.tree_leaves(s.estimator_state, is_leaf=lambda x: isinstance(x, DiscriminatorState))
        return s.params["policy"], [p.params for p in parts if isinstance(p, DiscriminatorState)]
    for i, moves in ((0, True), (n, False)):
        start = state._replace(iteration=jnp.int32(i))
        new, metrics = step(start, hp.as_arrays(), expert)
        np.testing.assert_allclose(float(metrics["policy_lr"]), 2e-4 * (1 - i / n), rtol=1e-6)
        before, after = jax.tree_util.tree_leaves(trained(start)), jax.tree_util.tree_leaves(trained(new))
        changed = [not np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(before, after)]
        assert any(changed) if moves else not any(changed), (i, sum(changed), len(changed))
    with pytest.raises(ValueError, match="lr_decay"):
        make_trainer(Config(lr_decay="cosine"), envs_mjx.make("multigoal"), CAIRL)


def test_param_std_is_one_learned_vector_for_every_state():
    """policy_std="param": the sampling noise tanh^-1(a) - tanh^-1(mode) = std * eps is the same in every
    state for one key (one vector of log-stds, starting at std 1); with the state's std network it is not."""
    from cairl_jax.networks import tanh_gaussian_policy, tanh_gmm_policy

    obs = jax.random.normal(jax.random.PRNGKey(1), (2, 5)) * 3.0
    key = jax.random.PRNGKey(2)
    noise = {}
    for std in ("param", "state"):
        policy = tanh_gaussian_policy(3, (8,), std=std)
        params = policy.init(jax.random.PRNGKey(0), 5)
        one_key = lambda o: policy.sample(params, o[None], key)[0][0]  # noqa: E731
        noise[std] = [np.arctanh(np.asarray(one_key(o))) - np.arctanh(np.asarray(policy.mode(params, o[None])[0]))
                      for o in obs]
    np.testing.assert_allclose(noise["param"][0], noise["param"][1], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(noise["param"][0], jax.random.normal(key, (1, 3))[0], rtol=1e-4, atol=1e-5)  # std 1
    assert np.max(np.abs(noise["state"][0] - noise["state"][1])) > 1e-4
    gmm = tanh_gmm_policy(2, 4, (8,), std="param").init(jax.random.PRNGKey(0), 5)
    assert gmm["std"]["raw"].shape == (8,)
    with pytest.raises(ValueError, match="policy_std"):
        make_trainer(Config(policy_std="layer"), envs_mjx.make("multigoal"), CAIRL)


def test_reward_norm_and_param_std_reach_the_train_step(tiny_config, expert):
    """reward_norm="return" divides the policy's reward by the return std it tracks (state.return_stats:
    updated once a step, untouched without it); policy_std="param" trains its one log-std vector."""
    import dataclasses

    env, hp = envs_mjx.make("multigoal"), HParams().as_arrays()
    out = {}
    for norm in ("none", "return"):
        config = dataclasses.replace(tiny_config, reward_norm=norm, policy_std="param")
        trainer = make_trainer(config, env, CAIRL)
        state = trainer.init(jax.random.PRNGKey(0), hp, expert)
        out[norm] = (state, *jax.jit(trainer.step)(state, hp, expert))
    start, plain, plain_metrics = out["none"]
    _, scaled, scaled_metrics = out["return"]
    assert int(plain.return_stats.moments.count) == 0 and int(scaled.return_stats.moments.count) == 1
    assert scaled.return_stats.returns.shape == (tiny_config.num_envs,)
    inv_std = float(jax.lax.rsqrt(scaled.return_stats.moments.var[0] + 1e-8))
    np.testing.assert_allclose(float(scaled_metrics["policy_reward"]), float(plain_metrics["policy_reward"]) * inv_std,
                               rtol=1e-4)
    assert start.params["policy"]["std"]["raw"].shape == (tiny_config.num_modes * env.action_size,)
    assert float(jnp.max(jnp.abs(plain.params["policy"]["std"]["raw"] - start.params["policy"]["std"]["raw"]))) > 0


def test_minibatch_epochs_stops_once_its_bound_is_passed_and_counts_the_steps_it_applied():
    """SGD (lr 0.1) on (w - 10)^2 from w = 0: w goes 0, 2, 3.6, ...; stopping once the metric w
    (taken before each step) passes 2.5 applies two steps and skips every later one, in every epoch."""
    import optax

    from cairl_jax import ppo

    def loss(w, rows):
        return (w - 10.0) ** 2 + 0.0 * jnp.sum(rows), {"approx_kl": w}

    rows, opt, w0 = jnp.zeros(8), optax.sgd(0.1), jnp.float32(0.0)
    run = lambda stop: ppo.minibatch_epochs(loss, opt, w0, opt.init(w0), rows, jax.random.PRNGKey(0), 3, 4, stop)
    w, _, metrics = run(lambda m: m["approx_kl"] > 2.5)
    assert float(w) == pytest.approx(3.6, rel=1e-6) and float(metrics["grad_steps"]) == 2.0
    # its metrics: the two steps applied and the one that stopped (w = 0, 2, 3.6), not the skipped ones
    assert float(metrics["approx_kl"]) == pytest.approx((0 + 2 + 3.6) / 3, rel=1e-6)
    # train's "not within the bound" test stops at a NaN KL too (here the KL turns NaN from w = 3.6 on)
    nan_loss = lambda w, rows: (loss(w, rows)[0], {"approx_kl": jnp.where(w > 2.5, jnp.nan, w)})
    _, _, nan_metrics = ppo.minibatch_epochs(nan_loss, opt, w0, opt.init(w0), rows, jax.random.PRNGKey(0), 3, 4,
                                             lambda m: ~(m["approx_kl"] <= 10.0))
    assert float(nan_metrics["grad_steps"]) == 2.0
    w_all, _, metrics_all = run(None)
    assert float(metrics_all["grad_steps"]) == 12.0 and float(w_all) == pytest.approx(10 - 10 * 0.8 ** 12, rel=1e-5)


def test_the_ppo_target_kl_reaches_the_step(tiny_config, expert):
    """With a tiny target KL the update takes its first step (the KL to the rollout's policy is 0
    there) and skips the rest; at 0 (off) it takes all epochs x minibatches; a negative one is refused."""
    import dataclasses

    hp = HParams().as_arrays()
    env = envs_mjx.make("multigoal")
    state = make_trainer(tiny_config, env, CAIRL).init(jax.random.PRNGKey(0), hp, expert)
    steps = {}
    for target in (0.0, 1e-9):
        config = dataclasses.replace(tiny_config, ppo_target_kl=target, ppo_epochs=2, ppo_minibatches=2)
        _, metrics = jax.jit(make_trainer(config, env, CAIRL).step)(state, hp, expert)
        steps[target] = float(metrics["ppo/grad_steps"])
    assert steps == {0.0: 4.0, 1e-9: 1.0}
    with pytest.raises(ValueError, match="ppo_target_kl"):
        make_trainer(Config(ppo_target_kl=-0.1), env, CAIRL)


def test_runs_score_the_mean_action_on_mujoco_tasks_and_sample_on_goal_tasks(tiny_config, expert):
    """`tasks.eval_actions` is what run and sweep evaluate with: the mean action on the MuJoCo tasks
    (the paper's score, as the experts' reference returns), sampled actions on the goal tasks; the
    seeds' evaluator with "mean" gives exactly `rollout.evaluate` of the policy's mode, which differs
    from sampling."""
    from cairl_jax import rollout

    assert [tasks.eval_actions(e) for e in ("hopper", "walker2d", "slope_hopper", "crippled_ant", "humanoid")] == \
        ["mean"] * 5
    assert [tasks.eval_actions(e) for e in ("multigoal", "multigoal_asym", "multigoal_ant")] == ["sample"] * 3
    env = envs_mjx.make("multigoal")
    trainer = make_trainer(tiny_config, env, CAIRL)
    state = trainer.init(jax.random.PRNGKey(0), HParams().as_arrays(), expert)
    states = jax.tree_util.tree_map(lambda x: x[None], state)
    key = jax.random.PRNGKey(5)
    got = {a: multiseed.seed_evaluator(trainer, a)(states, key, 16) for a in ("mean", "sample")}
    want = rollout.evaluate(env, trainer.policy, state.params["policy"], state.obs_stats, key, 16, env.episode_length,
                            "mean")
    np.testing.assert_allclose(got["mean"]["positions"][0], want["positions"], atol=1e-4)
    np.testing.assert_allclose(got["mean"]["return"][0], want["return"], atol=1e-6)
    assert not np.allclose(got["mean"]["positions"][0], got["sample"]["positions"][0], atol=1e-2)
