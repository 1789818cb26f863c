"""What a run learned, as files: policy.npz and reward.npz round-trip to the trained state's actions
and the estimator's rewards, and bad reward files are refused naming the file and the field."""
import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cairl_jax
import envs_mjx
from cairl_jax import normalization
from cairl_jax.config import Config, HParams
from cairl_jax.methods import METHODS
from cairl_jax.policy_io import save_policy
from cairl_jax.reward_io import save_reward, with_learned_reward
from cairl_jax.types import Transition


def _state(tiny_config, expert, algo):
    """A trainer's initial state with a non-trivial observation normaliser, and its estimator."""
    config = Config(**{**tiny_config.__dict__, "algo": algo, "policy": "gaussian"})
    env = envs_mjx.make("multigoal")
    trainer = cairl_jax.make_trainer(config, env, METHODS[algo])
    hp = HParams().as_arrays()
    state = trainer.init(jax.random.PRNGKey(1), hp, expert)
    stats = normalization.update(state.obs_stats, expert.obs * 3.0 + 1.0)
    return config, env, trainer, state._replace(obs_stats=stats), METHODS[algo].estimator(config, hp)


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
    wrapped = with_learned_reward(env, learned.reward)
    s = wrapped.reset(jax.random.PRNGKey(0))
    a = jnp.full((env.action_size,), 0.3)
    ns, true_ns = wrapped.step(s, a), env.step(s, a)
    np.testing.assert_allclose(ns.reward, learned.reward(s.obs[None], a[None])[0], rtol=1e-6)
    assert ns.metrics["true_reward"] == true_ns.reward
    np.testing.assert_allclose(learned.apply(learned.params, learned.obs_stats, batch.obs, batch.action), got, rtol=1e-5,
                               atol=1e-6)  # eager vs jitted: float32 rounding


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


def test_policy_file_of_a_param_std_policy_loads_as_that_policy(tmp_path):
    """A policy with one log-std vector (policy_std "param") is written with its kind and loads as it:
    the same mean and sampled actions and log-densities as the network it was saved from."""
    from cairl_jax.networks import tanh_gaussian_policy

    policy = tanh_gaussian_policy(2, (8,), std="param")
    params = policy.init(jax.random.PRNGKey(0), 3)
    params["std"]["raw"] = jnp.array([-0.7, 0.4])  # a learned vector, not the initial zeros
    stats = normalization.RunningStats(jnp.array([0.5, -1.0, 2.0]), jnp.array([4.0, 1.0, 0.25]), jnp.int32(3))
    path = tmp_path / "policy.npz"
    save_policy(path, params, stats, {"env": "multigoal", "env_params": {}, "policy": "gaussian", "hidden": [8],
                                      "policy_std": "param", "observation_size": 3, "action_size": 2})
    loaded = cairl_jax.load_policy(path)
    obs = jax.random.normal(jax.random.PRNGKey(1), (5, 3))
    x, key = normalization.normalize(stats, obs), jax.random.PRNGKey(2)
    np.testing.assert_allclose(loaded.act(obs), policy.mode(params, x), atol=1e-6)
    np.testing.assert_allclose(loaded.act(obs, key), policy.sample(params, x, key)[0], atol=1e-6)
    actions = policy.sample(params, x, key)[0]
    np.testing.assert_allclose(loaded.log_prob(obs, actions), policy.log_prob(params, x, actions), rtol=1e-5)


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
    with pytest.raises(ValueError, match="unknown algo 'nosuch'"):
        save_reward(tmp_path / "x.npz", "nosuch", state.estimator_state, state.obs_stats, _meta(config, env))
    assert not (tmp_path / "x.npz").exists()


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A finished one-seed multigoal CAIRL run directory (a tiny budget: its files, not its skill)."""
    from experiments import run

    out = tmp_path_factory.mktemp("runs")
    argv = ["--env", "multigoal", "--algo", "cairl", "--iterations", "2", "--num-envs", "8", "--unroll-length", "8",
            "--demos", "20", "--eval-episodes", "10", "--chunk", "1", "--no-plots", "--out", str(out), "--name", "mg"]
    assert run.main(argv) == 0
    return out / "mg"


def test_run_writes_loadable_policy_and_reward_and_evaluate_scores_the_run(tiny_run, tmp_path, capsys):
    from experiments import evaluate

    policy, reward = cairl_jax.load_policy(tiny_run / "policy.npz"), cairl_jax.load_reward(tiny_run / "reward.npz")
    assert policy.metadata["algo"] == "cairl" and reward.kind == "cairl" and reward.metadata["regulariser"] == "kl_to_uniform"
    obs = jnp.zeros((5, 2))
    assert policy.act(obs).shape == (5, 2) and reward.reward(obs, policy.act(obs)).shape == (5,)
    out = tmp_path / "ev.json"
    assert evaluate.main([str(tiny_run), "--episodes", "4", "--actions", "mean", "--out", str(out)]) == 0
    (row,) = json.loads(out.read_text())["rows"]
    assert row["where"] == "mjx" and row["summary"]["episodes"] == 4 and 0.0 <= row["summary"]["success"] <= 1.0
    assert "| mjx | mean |" in (tmp_path / "ev.md").read_text()
    # near: each path's closest approach to each goal; an episode ending at goal g came within the
    # goal radius (0.5) of it, so it counts as near g within the default 5 radii
    ep, s = row["per_episode"], row["summary"]
    distance = np.asarray(ep["goal_distance"])
    assert distance.shape == (4, 4) and s["near_radius"] == 2.5 and "near each goal (within 2.5)" in (tmp_path / "ev.md").read_text()
    for d, g, near in zip(distance, ep["goal_index"], ep["near_goal"]):
        assert near == (int(np.argmin(d)) if d.min() <= 2.5 else -1)
        if g >= 0:
            assert d[int(g)] <= 0.5 + 1e-6 and near == g
    assert s["near_shares"] == [float(np.mean(np.asarray(ep["near_goal"]) == g)) for g in range(4)]
    # the run's own evaluation counts the same: an episode ending at goal g passed near g, so near
    # shares bound goal shares, pooled and by seed
    run_summary = json.loads((tiny_run / "eval.json").read_text())["summary"]
    assert run_summary["near_radius"] == 2.5 and sum(run_summary["near_shares"]) <= 1.0
    for near, ended in [(run_summary["near_shares"], run_summary["goal_shares"]),
                        *zip(run_summary["seed_near_shares"], run_summary["seed_goal_shares"])]:
        assert all(n >= e for n, e in zip(near, ended)), (near, ended)
    assert "Episodes whose path passed within 2.5 of each goal" in (tiny_run / "report.md").read_text()
    for bad, message in [(["--physics", "fast"], "point-mass task"), (["--gymnasium"], "not a MuJoCo task"),
                         (["--env", "hopper"], "observation/action sizes")]:
        with pytest.raises(SystemExit) as exc:
            evaluate.main([str(tiny_run)] + bad)
        assert exc.value.code == 2 and message in capsys.readouterr().err, bad
    with pytest.raises(SystemExit):
        evaluate.main([str(tmp_path)])
    assert "not a run directory" in capsys.readouterr().err


def _constant_reward(path, value):
    """Rewrites a CAIRL reward file so that r_theta(s, a) = value everywhere (last layer: 0 weights)."""
    with np.load(path) as d:
        fields = {k: d[k] for k in d.files}
    fields["param/params/reward_net/Dense_2/kernel"] = np.zeros_like(fields["param/params/reward_net/Dense_2/kernel"])
    fields["param/params/reward_net/Dense_2/bias"] = np.full_like(fields["param/params/reward_net/Dense_2/bias"], value)
    np.savez(path, **fields)


def test_reoptimize_learns_from_the_reward_file_and_reports_against_the_run(tiny_run, tmp_path, capsys, monkeypatch):
    """A reward of -10 per step (written into the run's reward file) pays for ending episodes fast:
    PPO on it, never seeing the true reward, learns to reach the goals."""
    import shutil

    from experiments import reoptimize

    run_dir = tmp_path / "mg"
    shutil.copytree(tiny_run, run_dir)
    _constant_reward(run_dir / "reward.npz", -10.0)
    out = tmp_path / "re"
    argv = [str(run_dir), "--iterations", "24", "--evals", "2", "--num-envs", "64", "--unroll-length", "16",
            "--eval-episodes", "200", "--no-oracle", "--out", str(out)]
    assert reoptimize.main(argv) == 0
    record = json.loads((out / "reoptimize.json").read_text())
    (learned,) = record["learned"]
    before, after = learned["curve"][0], learned["curve"][-1]
    assert [p["iteration"] for p in learned["curve"]] == [0, 12, 24] and after["env_steps"] == 24 * 64 * 16
    assert after["success"] > before["success"] + 0.2, (before, after)
    assert after["length"] < before["length"]
    assert record["kind"] == "cairl" and record["regulariser"] == "kl_to_uniform" and record["oracle"] is None
    assert len(record["imitation"]["per_seed"]) == 1
    report = (out / "report.md").read_text()
    assert "| PPO on its learned reward (cairl, kl_to_uniform regulariser" in report and "| the imitation run's (cairl) |" in report
    assert cairl_jax.load_policy(out / "policy_seed0.npz").metadata["reward_file"].endswith("reward.npz")
    assert (out / "curves.png").is_file() and not (tmp_path / "re.partial").exists()
    # bad input: one message naming the flag or the directory, exit 2, nothing written
    for bad, message in [([str(run_dir), "--out", str(out)], "exists; pass --overwrite"),
                         ([str(tmp_path / "none")], "not a run directory"),
                         ([str(run_dir), "--theta", "3", "--out", str(tmp_path / "x")], "--theta: multigoal has no parameter"),
                         ([str(run_dir), "--env", "hopper", "--out", str(tmp_path / "x")], "observation/action sizes"),
                         ([str(run_dir), "--iterations", "0", "--out", str(tmp_path / "x")], "--iterations must be >= 1")]:
        with pytest.raises(SystemExit) as exc:
            reoptimize.main(bad)
        assert exc.value.code == 2 and message in capsys.readouterr().err, bad
    # a reward of s' (a state-only GAIL's): the env wrapper gives (s, a) only, so it is refused by name
    from cairl_jax.methods import resolve

    monkeypatch.syspath_prepend(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    algo, config = "examples.custom_method:STATE_ONLY_GAIL", Config(env="multigoal", hidden=(8, 8))
    z = jnp.zeros(2)
    est_state = resolve(algo).estimator(config, HParams().as_arrays()).init(
        jax.random.PRNGKey(0), Transition(jnp.zeros((2, 2)), jnp.zeros((2, 2)), z, jnp.zeros((2, 2)), z, z, z, {}))
    env = envs_mjx.make("multigoal")
    assert save_reward(run_dir / "reward.npz", algo, est_state, normalization.init(2), _meta(config, env), config)
    with pytest.raises(SystemExit) as exc:
        reoptimize.main([str(run_dir), "--out", str(tmp_path / "x")])
    assert exc.value.code == 2 and "its reward reads next_obs besides (s, a)" in capsys.readouterr().err
    (run_dir / "reward.npz").unlink()
    with pytest.raises(SystemExit):
        reoptimize.main([str(run_dir), "--out", str(tmp_path / "x")])
    assert "reward.npz: no such file" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("algo, reads", [("examples.lsgail:LS_GAIL", ["obs", "action"]),
                                         ("examples.pugail:PU_GAIL", ["obs", "action"]),
                                         ("examples.wasserstein_critic:WASSERSTEIN", ["obs", "action"]),
                                         ("examples.log_odds_gail:LOG_ODDS_GAIL", ["obs", "action"]),
                                         ("examples.cairl_potential_penalty:CAIRL_POTENTIAL_PENALTY", ["obs", "action"]),
                                         ("examples.cairl_least_squares_potential:CAIRL_LS_POTENTIAL", ["obs", "action"]),
                                         ("examples.custom_method:STATE_ONLY_GAIL", ["next_obs"])])
def test_a_users_methods_reward_file_gives_its_training_time_reward(tiny_config, expert, algo, reads, tmp_path,
                                                                    monkeypatch):
    """Any method's reward file (kind "method"): loading imports the method named in it and gives
    estimator.reward on the batch the trainer builds (observations normalised), from raw inputs; the
    inputs it reads are recorded, and one not passed is named. A method that cannot be imported is
    named with the file."""
    from cairl_jax.methods import resolve

    monkeypatch.syspath_prepend(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    config = Config(**{**tiny_config.__dict__, "algo": algo})
    env = envs_mjx.make("multigoal")
    hp = HParams(gp_coef=0.5)
    est = resolve(algo).estimator(config, hp.as_arrays())
    batch = jax.tree_util.tree_map(lambda x: x[:32], expert)._replace(extras={})
    est_state = est.init(jax.random.PRNGKey(3), batch)
    # a trained state, not the initial one: one update against the same states with other actions
    est_state, _ = jax.jit(est.update)(est_state, batch, batch._replace(action=-batch.action), jax.random.PRNGKey(4))
    stats = normalization.update(normalization.init(env.observation_size), expert.obs * 3.0 + 1.0)
    path = tmp_path / "reward.npz"
    assert save_reward(path, algo, est_state, stats, _meta(config, env), config, hp)
    learned = cairl_jax.load_reward(path)
    assert learned.kind == "method" and learned.metadata["algo"] == algo and learned.metadata["reads"] == reads
    assert learned.metadata["hparams"]["gp_coef"] == 0.5 and learned.metadata["config"]["hidden"] == list(config.hidden)
    normed = batch._replace(obs=normalization.normalize(stats, batch.obs),
                            next_obs=normalization.normalize(stats, batch.next_obs))
    want = est.reward(est_state, normed)
    inputs = {} if "next_obs" not in reads else {"next_obs": batch.next_obs}
    got = jax.jit(learned.reward)(batch.obs, batch.action, **inputs)
    assert got.shape == (32,) and float(jnp.std(want)) > 0
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    # the potential h(s) comes back where the method learns one (the CAIRL variants do)
    assert (est.potential is not None) == ("cairl" in algo) == learned.metadata["potential"]
    if est.potential is not None:
        h = jax.jit(learned.potential)(batch.obs)
        assert h.shape == (32,) and float(jnp.std(h)) > 0
        np.testing.assert_allclose(h, est.potential(est_state, normed), rtol=1e-5, atol=1e-6)
    else:
        assert learned.potential is None
    if "next_obs" in reads:
        with pytest.raises(ValueError, match="reads next_obs; pass next_obs="):
            learned.reward(batch.obs, batch.action)
    # the method's name no longer imports: refused naming the file and the method
    with np.load(path) as data:
        fields = {k: data[k] for k in data.files}
    meta = json.loads(str(fields["metadata"]))
    fields["metadata"] = np.str_(json.dumps({**meta, "algo": "gone_module_xyz:M"}))
    np.savez(tmp_path / "moved.npz", **fields)
    with pytest.raises(ValueError, match=r"moved.npz: its method 'gone_module_xyz:M' cannot be rebuilt .*cannot import"):
        cairl_jax.load_reward(tmp_path / "moved.npz")


def test_methods_without_a_learned_reward_write_no_file(tiny_config, expert, tmp_path):
    from cairl_jax.methods import ENV_REWARD

    assert ENV_REWARD.reward_file is None
    config = Config(**{**tiny_config.__dict__, "algo": "bc"})
    assert not save_reward(tmp_path / "r.npz", "bc", None, normalization.init(2), _meta(config, envs_mjx.make("multigoal")))
    assert not (tmp_path / "r.npz").exists()
