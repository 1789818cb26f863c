"""Expert policies: the shipped files load and act; policy files round-trip and reject bad input;
`experiments.expert` and `experiments.demos` write what they promise and refuse bad flags."""
import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cairl_jax import evaluation, experts, multiseed, normalization
from cairl_jax.policy_io import read_policy, save_policy
from cairl_jax.train import make_policy
from cairl_jax.config import Config
from experiments import demos as demos_cli, expert as expert_cli

SOURCES = ("hopper", "walker2d", "halfcheetah", "ant", "humanoid")


@pytest.mark.parametrize("source", SOURCES)
def test_shipped_expert_loads_and_gives_finite_actions_of_the_right_shape(source):
    env, policy, params, stats, meta = experts.load_expert_policy(source)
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
    _, _, _, _, meta = experts.load_expert_policy("hopper", str(out))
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
    (["--env", "multigoal_ant"], "--goal: required for multigoal_ant"),
    (["--env", "hopper", "--goal", "1"], "--goal: only multigoal_ant take a goal"),
    (["--env", "multigoal_ant", "--goal", "-1"], "--goal: a uni-modal expert's goal index is >= 0, got -1"),
    (["--env", "multigoal_ant", "--goal", "4"], "--goal: goal must be -1 (the nearest goal) or a goal index in 0..3"),
])
def test_expert_cli_bad_flags(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        expert_cli.main(argv + ["--out", str(tmp_path / "x.npz"), "--runs", str(tmp_path / "runs")])
    assert exc.value.code == 2 and message in capsys.readouterr().err
    assert os.listdir(tmp_path) == []


def test_a_goal_expert_trains_for_its_goal_and_is_named_after_it():
    args = expert_cli.parse(["--env", "multigoal_ant", "--goal", "2", "--seed", "1"])
    assert args.out == os.path.join("experts", "multigoal_ant-goal2-seed1.npz")
    config, _ = expert_cli.expert_config(args)
    env = multiseed.make_env(config)
    assert dict(config.env_params) == {"physics": "fast", "goal": 2} and env.unwrapped.rewarded_goal == 2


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


def _goal_demos(goals, source, episode_length=3):
    """Demos of multigoal_ant's sizes, one episode per entry of `goals` (-1: cut by the time limit)."""
    from cairl_jax.demos import Demos
    from cairl_jax.types import Transition

    goals = np.asarray(goals, np.int32)
    e, n = goals.size, goals.size * episode_length
    ends = np.arange(1, e + 1) * episode_length - 1
    terminated, truncated = np.zeros(n, np.float32), np.zeros(n, np.float32)
    terminated[ends], truncated[ends] = goals >= 0, goals < 0
    rng = np.random.default_rng(len(source))
    tr = Transition(obs=rng.normal(size=(n, 10)).astype(np.float32), action=np.zeros((n, 8), np.float32),
                    reward=np.ones(n, np.float32), next_obs=rng.normal(size=(n, 10)).astype(np.float32),
                    terminated=terminated, truncated=truncated, log_prob=np.zeros(n, np.float32), extras={})
    meta = {"env": "multigoal_ant", "env_params": {"goal": -1, "physics": "fast"}, "observation_size": 10,
            "action_size": 8, "num_transitions": n, "num_episodes": e, "expert_return": 3.0, "source": source,
            "demo_actions": "mean", "falls_kept": False}
    return Demos(tr, np.repeat(np.arange(e, dtype=np.int32), episode_length), np.full(e, episode_length, np.int32),
                 np.full(e, 3.0, np.float32), goals, "multigoal_ant", meta)


def test_demos_cli_merges_goal_experts_evenly_and_refuses_a_missing_goal(tmp_path, capsys, monkeypatch):
    from cairl_jax.demos import goal_counts, load_demos

    calls = []

    def fake_expert_demos(source, key, n, path, **kwargs):  # an expert of goal G reaches G, once in a while none
        calls.append((source, path, n, tuple(np.asarray(key).tolist()), kwargs["physics"]))
        goal = int(os.path.basename(path)[len("goal")])
        return _goal_demos([goal] * (n - 1) + [-1], path)

    monkeypatch.setattr(experts, "load_expert_policy", lambda *a, **k: None)
    monkeypatch.setattr(experts, "expert_demos", fake_expert_demos)
    expert_files = [str(tmp_path / f"goal{g}-seed{s}.npz") for g in range(4) for s in range(2)]
    out = tmp_path / "ant.npz"
    argv = ["--env", "multigoal_ant", "--n", "24", "--out", str(out)]
    assert demos_cli.main(argv + sum([["--expert", e] for e in expert_files], [])) == 0
    d = load_demos(out, 10, 8)
    assert [c[1:3] for c in calls] == [(e, 3) for e in expert_files] and len({c[3] for c in calls}) == 8
    assert {c[0] for c in calls} == {"multigoal_ant"} and {c[4] for c in calls} == {"fast"}
    assert d.metadata["num_episodes"] == 24 and d.metadata["env_params"]["goal"] == -1
    assert [p["source"] for p in d.metadata["parts"]] == expert_files
    np.testing.assert_array_equal(goal_counts(d, 4), [4, 4, 4, 4])
    assert "merged: episodes per goal [4, 4, 4, 4], 8 at no goal" in capsys.readouterr().err
    # No expert of goal 3: refused with the counts, nothing written.
    out2 = tmp_path / "missing.npz"
    argv2 = ["--env", "multigoal_ant", "--n", "12", "--out", str(out2)]
    assert demos_cli.main(argv2 + sum([["--expert", e] for e in expert_files[:6]], [])) == 1
    assert "goals [3] end too few of the 12 episodes (per goal: [2, 2, 2, 0]" in capsys.readouterr().err
    assert not out2.exists()
    for bad, message in [(["--expert", expert_files[0], "--expert", expert_files[2], "--n", "3"], "--n 3: must split evenly"),
                         (["--n", "6"], "--n 6: the turned ant expert's demos need a multiple of 4"),
                         (["--demo-actions", "sample"], "turned demos take the ant expert's mean actions"),
                         (["--expert", expert_files[0], "--min-goal-share", "2"], "--min-goal-share must be in [0, 1]")]:
        with pytest.raises(SystemExit) as exc:
            demos_cli.main(["--env", "multigoal_ant", "--out", str(out2)] + bad)
        assert exc.value.code == 2 and message in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        demos_cli.main(["--env", "hopper", "--expert", expert_files[0], "--expert", expert_files[1], "--out", str(out2)])
    assert exc.value.code == 2 and "hopper takes one expert file, got 2" in capsys.readouterr().err
    # Without --expert: the ant expert steered east and turned (experts.turned_ant_demos), checked the same way.
    asked = []
    monkeypatch.setattr(experts, "turned_ant_demos", lambda key, n, physics, observation: asked.append(observation)
                        or _goal_demos([0, 1, 2, 3] * (n // 4), "turned"))
    assert demos_cli.main(["--env", "multigoal_ant", "--n", "8", "--out", str(out2)]) == 0
    np.testing.assert_array_equal(goal_counts(load_demos(out2, 10, 8), 4), [2, 2, 2, 2])
    assert demos_cli.main(["--env", "multigoal_ant", "--n", "8", "--observation", "full", "--out", str(out2),
                           "--overwrite"]) == 0 and asked == ["paper", "full"]
    for bad in (["--env", "multigoal_ant", "--expert", expert_files[0]], ["--env", "hopper"]):
        with pytest.raises(SystemExit) as exc:
            demos_cli.main(bad + ["--observation", "full", "--out", str(tmp_path / "o.npz")])
        assert exc.value.code == 2 and "--observation: only multigoal_ant's turned demos" in capsys.readouterr().err


def test_expert_cli_on_a_transfer_task_is_the_oracle_and_needs_out(tmp_path, capsys):
    """On a transfer task the CLI trains PPO on the target's own reward (Fig. 5's oracle): --out is
    required, so nothing lands in experts/, and the budget defaults to its own iterations (those of
    experiments.run's budget at 512 envs x 32 steps, whatever the run's default is now)."""
    with pytest.raises(SystemExit) as exc:
        expert_cli.main(["--env", "crippled_ant", "--runs", str(tmp_path / "runs")])
    assert exc.value.code == 2 and "--out: required for the transfer task crippled_ant" in capsys.readouterr().err
    assert os.listdir(tmp_path) == []
    for env in ("slope_hopper", "slope_walker2d", "crippled_ant"):
        args = expert_cli.parse(["--env", env, "--out", str(tmp_path / f"{env}.npz")])
        assert args.iterations == expert_cli.EXPERT_DEFAULTS[env]["iterations"] == {
            "slope_hopper": 300, "slope_walker2d": 900, "crippled_ant": 300}[env]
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
                         (["--near", "0"], "--near must be > 0"),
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
    with pytest.raises(SystemExit) as exc:  # a task parameter the task refuses is named by its own flag
        evaluate.main(["experts/hopper.npz", "--env", "slope_hopper", "--theta", "99"])
    assert exc.value.code == 2 and "--theta: theta must be in [1, 15]" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        evaluate.main([str(tmp_path / "missing.npz")])
    assert "no such policy file" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["hc.json", "hc.md"]


def test_closest_goal_distance_and_near_goal_in_closed_form():
    """Two paths of 3 steps against goals (1, 0) and (0, 2): the closest approach to each goal, and
    the goal each path came nearest to where within the radius."""
    xy = np.array([[[0.0, 0.0], [0.0, 0.0]], [[0.5, 0.0], [0.0, 1.5]], [[0.9, 0.0], [0.0, 1.5]]])  # [L+1, E, 2]
    goals = np.array([[1.0, 0.0], [0.0, 2.0]])
    distance = evaluation.closest_goal_distance(xy, goals)
    np.testing.assert_allclose(distance, [[0.1, 2.0], [1.0, 0.5]], atol=1e-12)
    np.testing.assert_array_equal(evaluation.near_goal(distance, 0.6), [0, 1])
    np.testing.assert_array_equal(evaluation.near_goal(distance, 0.2), [0, -1])
    # two seeds of these paths, the second's episodes swapped; a third column (not x, y) is ignored
    positions = np.stack([xy, xy[:, ::-1]])
    positions = np.concatenate([positions, np.full(positions.shape[:-1] + (1,), 9.0)], axis=-1)
    assert evaluation.near_summary(positions, goals, 0.2) == {
        "near_radius": 0.2, "near_shares": [0.5, 0.0], "seed_near_shares": [[0.5, 0.0], [0.5, 0.0]]}


def test_evaluate_builds_multigoal_ant_in_the_observation_its_policy_was_trained_on(tmp_path, capsys):
    """A policy trained with --env-param observation=full (29 inputs) is scored in that observation,
    and the row names it; the paper's observation (the default) is not named."""
    from experiments import evaluate

    def policy_file(name, obs_size, env_params):
        policy = make_policy(Config(policy="gaussian", hidden=(8,)), 8)
        path = tmp_path / name
        save_policy(path, policy.init(jax.random.PRNGKey(0), obs_size), normalization.init(obs_size),
                    {"env": "multigoal_ant", "env_params": env_params, "policy": "gaussian", "hidden": [8],
                     "observation_size": obs_size, "action_size": 8})
        return str(path)

    full = policy_file("full.npz", 29, {"goal": -1, "observation": "full", "physics": "fast"})
    args, _ = evaluate.parse([full, "--episodes", "1"])
    assert args.task_params == {"goal": -1, "observation": "full"}
    assert evaluate._where(args, "fast") == "mjx, fast physics, goal=-1, observation=full"
    args, _ = evaluate.parse([policy_file("paper.npz", 10, {"goal": 2, "physics": "fast"}), "--episodes", "1"])
    assert args.task_params == {"goal": 2}
    with pytest.raises(SystemExit) as exc:  # the full policy in the paper's observation is refused by its sizes
        evaluate.parse([policy_file("odd.npz", 29, {"goal": -1}), "--episodes", "1"])
    assert exc.value.code == 2 and "observation/action sizes 10/8, the policy 29/8" in capsys.readouterr().err


def test_turned_ant_demos_hold_either_observation_and_each_quarter_reaches_its_goal():
    """The ant expert steered east and turned (`experts.turned_ant_demos`), recorded in the full
    observation (29: what the expert acts on) or the paper's (10): the same episodes, the paper's being
    the full one's first 10 columns; each turned quarter ends at its own goal, its height and unit
    orientation as the east episodes' (a quarter turn about z keeps both)."""
    import envs_mjx
    from cairl_jax.demos import goal_counts

    key = jax.random.PRNGKey(3)
    full, paper = (experts.turned_ant_demos(key, 8, observation=o) for o in ("full", "paper"))
    assert (full.transitions.obs.shape[1], paper.transitions.obs.shape[1]) == (29, 10)
    assert full.metadata["env_params"]["observation"] == "full"
    for field in ("obs", "next_obs"):
        np.testing.assert_array_equal(getattr(full.transitions, field)[:, :10], getattr(paper.transitions, field))
    np.testing.assert_array_equal(full.episode_goal, paper.episode_goal)
    np.testing.assert_array_equal(goal_counts(full, 4), [2, 2, 2, 2])
    goals = np.asarray(envs_mjx.make("multigoal_ant").unwrapped.goals)
    obs, next_obs = np.asarray(full.transitions.obs), np.asarray(full.transitions.next_obs)
    last = np.cumsum(full.episode_length) - 1
    np.testing.assert_array_less(np.linalg.norm(next_obs[last, :2] - goals[full.episode_goal], axis=1), 1.0 + 1e-4)
    # unit after a step (the reset's noise leaves the first one a little off, as in Gym's Ant)
    np.testing.assert_allclose(np.linalg.norm(next_obs[:, 11:15], axis=1), 1.0, atol=1e-4)
    east = full.episode_id < 2  # the first quarter, rolled out; the others are its turns
    heights = obs[:, 10].reshape(4, -1)
    np.testing.assert_allclose(heights, np.broadcast_to(heights[0], heights.shape), atol=1e-6)
    assert east.sum() * 4 == len(obs)
    with pytest.raises(ValueError, match="observation must be 'paper' or 'full', got 'joints'"):
        experts.turned_ant_demos(key, 8, observation="joints")
