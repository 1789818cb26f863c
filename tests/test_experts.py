"""Expert policies: the shipped files load and act; policy files round-trip and reject bad input;
`experiments.expert` and `experiments.demos` write what they promise and refuse bad flags."""
import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cairl_jax import normalization
from cairl_jax.policy_io import read_policy, save_policy
from cairl_jax.train import make_policy
from cairl_jax.config import Config
from experiments import common, demos as demos_cli, expert as expert_cli

SOURCES = ("hopper", "walker2d", "halfcheetah", "ant", "humanoid")


@pytest.mark.parametrize("source", SOURCES)
def test_shipped_expert_loads_and_gives_finite_actions_of_the_right_shape(source):
    env, policy, params, stats, meta = common.load_expert_policy(source)
    assert meta["env"] == source and meta["observation_size"] == env.observation_size
    for k in ("eval_return_mean", "command", "device", "date"):
        assert k in meta
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 3))  # one program, not op by op
    action, log_prob = policy.sample(params, normalization.normalize(stats, state.obs), jax.random.PRNGKey(1))
    assert action.shape == (3, env.action_size) and np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1)
    assert np.all(np.isfinite(log_prob))


def _small_policy(tmp_path):
    policy = make_policy(Config(policy="gaussian", hidden=(8, 8)), 2)
    params = policy.init(jax.random.PRNGKey(0), 3)
    stats = normalization.update(normalization.init(3), jax.random.normal(jax.random.PRNGKey(1), (10, 3)))
    meta = {"env": "x", "env_params": {}, "policy": "gaussian", "hidden": [8, 8], "observation_size": 3,
            "action_size": 2}
    path = tmp_path / "p.npz"
    save_policy(path, params, stats, meta)
    return policy, params, stats, meta, path


def test_policy_file_round_trip(tmp_path):
    policy, params, stats, meta, path = _small_policy(tmp_path)
    p2, s2, m2 = read_policy(path, template_params=params)
    for a, b in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(p2)):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(stats, s2):
        np.testing.assert_array_equal(a, b)
    assert m2 == meta
    obs = jnp.ones((4, 3))
    np.testing.assert_array_equal(policy.log_prob(params, obs, jnp.zeros((4, 2))),
                                  policy.log_prob(p2, obs, jnp.zeros((4, 2))))


def test_bad_policy_files_name_file_and_field(tmp_path):
    policy, params, stats, meta, path = _small_policy(tmp_path)
    with np.load(path) as d:
        fields = {k: d[k] for k in d.files}
    leaf = next(k for k in fields if k.startswith("param/"))
    cases = {
        "missing": ({k: v for k, v in fields.items() if k != "obs_var"}, "'obs_var'"),
        "version": (dict(fields, format_version=np.int64(9)), "'format_version'"),
        "nan": (dict(fields, **{leaf: np.full_like(fields[leaf], np.nan)}), "non-finite"),
        "extra": (dict(fields, junk=np.zeros(1)), "junk"),
        "meta": (dict(fields, metadata=np.str_(json.dumps({"env": "x"}))), "'metadata' lacks"),
    }
    for name, (f, pattern) in cases.items():
        bad = tmp_path / f"{name}.npz"
        np.savez(bad, **f)
        with pytest.raises(ValueError, match=pattern) as err:
            read_policy(bad)
        assert str(bad) in str(err.value), name
    other = make_policy(Config(policy="gaussian", hidden=(16, 8)), 2).init(jax.random.PRNGKey(0), 3)
    with pytest.raises(ValueError, match="do not match the expected network"):
        read_policy(path, template_params=other)
    with pytest.raises(ValueError, match="no such policy file"):
        read_policy(tmp_path / "none.npz")


def test_expert_cli_writes_a_loadable_policy_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "hopper.npz"
    argv = ["--env", "hopper", "--iterations", "2", "--num-envs", "4", "--unroll-length", "4", "--ppo-minibatches", "2",
            "--chunk", "1", "--eval-episodes", "2", "--no-plots", "--out", str(out), "--runs", str(tmp_path / "runs")]
    assert expert_cli.main(argv) == 0
    _, _, _, _, meta = common.load_expert_policy("hopper", str(out))
    assert meta["iterations"] == 2 and meta["env_steps"] == 2 * 4 * 4 and np.isfinite(meta["eval_return_mean"])
    # both ways of acting are evaluated, with their falls, and the preset is recorded
    assert np.isfinite(meta["eval_mean_action_return_mean"]) and 0 <= meta["eval_mean_action_falls"] <= 2
    assert 0 <= meta["eval_falls"] <= 2 and meta["env_params"]["physics"] == "fast"
    (run_dir,) = os.listdir(tmp_path / "runs")
    assert {"eval.json", "metrics.jsonl", "config.json", "checkpoints"} <= set(os.listdir(tmp_path / "runs" / run_dir))
    with pytest.raises(SystemExit) as exc:
        expert_cli.main(argv)
    assert exc.value.code == 2 and "--overwrite" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--env", "multigoal"], "has no expert recipe"),
    (["--env", "hopper", "--lr", "0"], "--lr must be > 0"),
    (["--env", "hopper", "--time-budget", "-1"], "--time-budget must be > 0"),
    (["--env", "hopper", "--physics", "exact"], "--physics: unknown preset 'exact'"),
])
def test_expert_cli_bad_flags(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        expert_cli.main(argv + ["--out", str(tmp_path / "x.npz"), "--runs", str(tmp_path / "runs")])
    assert exc.value.code == 2 and message in capsys.readouterr().err
    assert os.listdir(tmp_path) == []


def test_demos_cli_writes_a_valid_file_and_checks_its_flags(tmp_path, capsys):
    from cairl_jax.demos import load_demos

    out = tmp_path / "mg.npz"
    assert demos_cli.main(["--env", "multigoal", "--n", "5", "--out", str(out)]) == 0
    d = load_demos(out, 2, 2)
    assert d.metadata["num_episodes"] == 5 and d.env_name == "multigoal"
    for argv, message in [(["--env", "multigoal", "--n", "5", "--out", str(out)], "--overwrite"),
                          (["--env", "slope_hopper"], "valid choices"),
                          (["--env", "hopper", "--expert", str(tmp_path / "none.npz")], "no expert policy"),
                          (["--env", "hopper", "--demo-actions", "greedy"], "--demo-actions: unknown mode 'greedy'"),
                          (["--env", "hopper", "--physics", "exact"], "--physics: unknown preset 'exact'"),
                          (["--env", "multigoal", "--physics", "standard"], "point mass")]:
        with pytest.raises(SystemExit) as exc:
            demos_cli.main(argv)
        assert exc.value.code == 2 and message in capsys.readouterr().err
    assert os.listdir(tmp_path) == ["mg.npz"]


def test_expert_cli_on_a_transfer_task_is_the_oracle_and_needs_out(tmp_path, capsys):
    """On a transfer task the CLI trains PPO on the target's own reward (Fig. 5's oracle): --out is
    required, so nothing lands in experts/, and the budget defaults to the task's experiments.run one."""
    with pytest.raises(SystemExit) as exc:
        expert_cli.main(["--env", "crippled_ant", "--runs", str(tmp_path / "runs")])
    assert exc.value.code == 2 and "--out: required for the transfer task crippled_ant" in capsys.readouterr().err
    assert os.listdir(tmp_path) == []
    for env in ("slope_hopper", "slope_walker2d", "crippled_ant"):
        args = expert_cli.parse(["--env", env, "--out", str(tmp_path / f"{env}.npz")])
        assert args.iterations == common.env_defaults(env)["iterations"]
    assert expert_cli.parse(["--env", "ant", "--out", str(tmp_path / "a.npz")]).iterations == 400


def test_evaluate_cli_scores_a_policy_in_gymnasium_and_refuses_bad_flags(tmp_path, capsys):
    pytest.importorskip("gymnasium")
    from experiments import evaluate

    out = tmp_path / "hc.json"
    argv = ["experts/halfcheetah.npz", "--physics", "none", "--gymnasium", "--actions", "mean", "--episodes", "1",
            "--out", str(out)]
    assert evaluate.main(argv) == 0
    record = json.loads(out.read_text())
    (row,) = record["rows"]
    assert row["where"] == "Gymnasium HalfCheetah-v4" and row["actions"] == "mean"
    assert row["summary"]["episodes"] == 1 and row["summary"]["falls"] == 0  # halfcheetah never terminates
    assert row["per_episode"]["length"] == [1000] and row["summary"]["return_mean"] > 1000
    assert "| Gymnasium HalfCheetah-v4 | mean |" in (tmp_path / "hc.md").read_text()
    assert record["command"].startswith("python -m experiments.evaluate") and record["date"]
    for bad, message in [(["--physics", "exact"], "--physics: exact not valid"),
                         (["--actions", "greedy"], "--actions: greedy not valid"),
                         (["--episodes", "0"], "--episodes must be >= 1"),
                         (["--env", "nowhere"], "--env: unknown task 'nowhere'"),
                         (["--theta", "3"], "--theta: halfcheetah has no parameter 'theta'"),
                         (["--video", str(tmp_path / "v.mp4")], "must end in .gif"),
                         (["--env", "ant"], "observation/action sizes"),
                         (["--physics", "none"], "nothing to evaluate"),
                         (["--out", str(tmp_path / "x.txt")], "must end in .json"),
                         (["--out", str(tmp_path / "no" / "x.json")], "not a writable directory")]:
        with pytest.raises(SystemExit) as exc:
            evaluate.main(["experts/halfcheetah.npz"] + bad)
        assert exc.value.code == 2 and message in capsys.readouterr().err, bad
    with pytest.raises(SystemExit):
        evaluate.main([str(tmp_path / "missing.npz")])
    assert "no such policy file" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["hc.json", "hc.md"]
