"""What a run learned, as files: policy.npz and reward.npz round-trip to the trained state's actions
and the estimator's rewards, and bad reward files are refused naming the file and the field."""
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cairl_jax
import envs_mjx
from cairl_jax import normalization
from cairl_jax.config import Config, HParams
from cairl_jax.estimators import ALGOS
from cairl_jax.policy_io import save_policy
from cairl_jax.reward_io import save_reward, with_learned_reward


def _state(tiny_config, expert, algo):
    """A trainer's initial state with a non-trivial observation normaliser, and its estimator."""
    config = Config(**{**tiny_config.__dict__, "algo": algo, "policy": "gaussian"})
    env = envs_mjx.make("multigoal")
    trainer = cairl_jax.make_trainer(config, env)
    hp = HParams().as_arrays()
    state = trainer.init(jax.random.PRNGKey(1), hp, expert)
    stats = normalization.update(state.obs_stats, expert.obs * 3.0 + 1.0)
    return config, env, trainer, state._replace(obs_stats=stats), ALGOS[algo].build(config, hp)


def _meta(config, env):
    return {"env": "multigoal", "env_params": {}, "hidden": list(config.hidden), "gamma": config.gamma,
            "observation_size": env.observation_size, "action_size": env.action_size}


@pytest.mark.parametrize("algo,kind", [("cairl_softplus", "cairl"), ("airl_absorb", "airl"), ("fairl", "fairl")])
def test_reward_file_gives_the_estimators_rewards(tiny_config, expert, algo, kind, tmp_path):
    config, env, trainer, state, est = _state(tiny_config, expert, algo)
    path = tmp_path / "reward.npz"
    save_reward(path, algo, state.estimator_state, state.obs_stats, _meta(config, env))
    learned = cairl_jax.load_reward(path)
    assert learned.kind == kind and learned.metadata["algo"] == algo
    batch = jax.tree_util.tree_map(lambda x: x[:32], expert)._replace(extras={})
    normed = batch._replace(obs=normalization.normalize(state.obs_stats, batch.obs),
                            next_obs=normalization.normalize(state.obs_stats, batch.next_obs),
                            terminated=jnp.zeros_like(batch.terminated))
    if kind == "cairl":  # the policy's reward is r_theta(s, a): the chain's last estimator, annotated first
        want = est.reward(state.estimator_state, normed)
    elif kind == "airl":  # g(s, a): not the trainer's f - log pi, so checked against the network itself
        from cairl_jax.estimators.airl import ShapedRewardNet
        net = ShapedRewardNet(config.hidden, False)
        x = jnp.concatenate([normed.obs, jnp.zeros((32, 1))], -1)
        want = net.apply(state.estimator_state.params, x, normed.action, method=ShapedRewardNet.reward)
        h = net.apply(state.estimator_state.params, x, method=ShapedRewardNet.potential)
        np.testing.assert_allclose(learned.potential(batch.obs), h, rtol=1e-5, atol=1e-6)
    else:
        want = est.reward(state.estimator_state, normed)
    got = jax.jit(learned.reward)(batch.obs, batch.action)
    assert got.shape == (32,)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    assert (learned.potential is None) == (kind == "fairl")
    # In an env, the wrapper hands that reward to the learner and keeps the true one.
    wrapped = with_learned_reward(env, learned)
    s = wrapped.reset(jax.random.PRNGKey(0))
    a = jnp.full((env.action_size,), 0.3)
    ns, true_ns = wrapped.step(s, a), env.step(s, a)
    np.testing.assert_allclose(ns.reward, learned.reward(s.obs[None], a[None])[0], rtol=1e-6)
    assert ns.metrics["true_reward"] == true_ns.reward


def test_policy_file_acts_like_the_trained_state(tiny_config, expert, tmp_path):
    config, env, trainer, state, _ = _state(tiny_config, expert, "cairl")
    path = tmp_path / "policy.npz"
    save_policy(path, state.params["policy"], state.obs_stats,
                {**_meta(config, env), "policy": config.policy, "num_modes": config.num_modes})
    loaded = cairl_jax.load_policy(path)
    obs = expert.obs[:16]
    x = normalization.normalize(state.obs_stats, obs)
    np.testing.assert_allclose(jax.jit(loaded.act)(obs), trainer.policy.mode(state.params["policy"], x), atol=1e-6)
    key = jax.random.PRNGKey(5)
    np.testing.assert_allclose(loaded.act(obs, key), trainer.policy.sample(state.params["policy"], x, key)[0], atol=1e-6)
    np.testing.assert_allclose(loaded.log_prob(obs, expert.action[:16]),
                               trainer.policy.log_prob(state.params["policy"], x, expert.action[:16]), rtol=1e-5)


def test_bad_reward_files_name_file_and_field(tiny_config, expert, tmp_path):
    config, env, _, state, _ = _state(tiny_config, expert, "gail")
    path = tmp_path / "reward.npz"
    save_reward(path, "gail", state.estimator_state, state.obs_stats, _meta(config, env))
    with np.load(path) as d:
        fields = {k: d[k] for k in d.files}
    meta = json.loads(str(fields["metadata"]))
    cases = {
        "kind": (dict(fields, metadata=np.str_(json.dumps({**meta, "kind": "bogus"}))), "kind 'bogus'"),
        "hidden": (dict(fields, metadata=np.str_(json.dumps({**meta, "hidden": [4]}))), "do not match"),
        "missing": ({k: v for k, v in fields.items() if k != "obs_mean"}, "'obs_mean'"),
        "meta": (dict(fields, metadata=np.str_(json.dumps({"kind": "gail"}))), "'metadata' lacks"),
    }
    for name, (f, pattern) in cases.items():
        bad = tmp_path / f"{name}.npz"
        np.savez(bad, **f)
        with pytest.raises(ValueError, match=pattern) as err:
            cairl_jax.load_reward(bad)
        assert str(bad) in str(err.value), name
    with pytest.raises(ValueError, match="no such reward file"):
        cairl_jax.load_reward(tmp_path / "none.npz")
    with pytest.raises(ValueError, match="no reward to save"):
        save_reward(tmp_path / "x.npz", "bc", None, state.obs_stats, _meta(config, env))
    assert not (tmp_path / "x.npz").exists()
