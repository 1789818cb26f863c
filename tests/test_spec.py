"""Runs from Python: a RunSpec is the command line's settings as a typed value, run(spec) its RunResult."""
import dataclasses
import json

import jax.numpy as jnp
import numpy as np
import pytest

from experiments import run
from experiments.spec import RunResult, RunSpec


def test_a_spec_has_one_field_per_flag_of_the_command():
    dests = [a.dest for a in run.build_parser()._actions if a.dest != "help"]
    assert sorted(f.name for f in dataclasses.fields(RunSpec)) == sorted(dests)


def test_a_spec_is_the_command_line_it_stands_for():
    spec = RunSpec(env="hopper", demos=4, policy_lr=3e-4, env_param=("observation=full",), value_clip=True)
    assert spec.argv() == ["--env", "hopper", "--policy-lr", "0.0003", "--demos", "4", "--value-clip",
                           "--env-param", "observation=full"]
    assert run.explicit_flags(spec.argv()) == {"env": "hopper", "policy_lr": 3e-4, "demos": 4, "value_clip": True,
                                               "env_param": ["observation=full"]}
    assert RunSpec().argv() == []  # every field at the command's default


def test_a_run_from_python_leaves_the_files_of_the_command_and_reads_them_back(tmp_path):
    """The settings of test_checkpoint's tiny run (one compiled program for both)."""
    spec = RunSpec(env="multigoal", algo="cairl", seeds=1, num_envs=8, unroll_length=8, demos=20, eval_episodes=4,
                   chunk=1, no_plots=True, iterations=2, out=str(tmp_path), name="py")
    result = run.run(spec)
    assert result.run_dir == str(tmp_path / "py")
    assert result.evaluation == json.loads((tmp_path / "py" / "eval.json").read_text())
    assert result.evaluation["iterations_done"] == 2 and result.config["args"]["num_envs"] == 8
    assert result.config["argv"] == spec.argv()
    assert result == RunResult.read(str(tmp_path / "py"))
    obs = jnp.zeros((3, result.policy().metadata["observation_size"]))
    action = result.policy(0).act(obs)
    assert action.shape == (3, result.policy().metadata["action_size"]) and bool(jnp.all(jnp.isfinite(action)))
    reward = result.reward(0).reward(obs, action)
    assert reward.shape == (3,) and bool(jnp.all(jnp.isfinite(reward)))
    # the same name again: refused as the command refuses it (exit 2), the finished run untouched
    with pytest.raises(run.RunFailed) as failed:
        run.run(spec)
    assert failed.value.code == 2 and str(tmp_path / "py") in str(failed.value)
    assert RunResult.read(str(tmp_path / "py")) == result


def test_config_backed_flags_take_configs_defaults_and_reach_its_fields():
    from cairl_jax.config import Config
    from experiments import common, flags, run

    fields = {f.name: f.default for f in dataclasses.fields(Config)}
    args = run.build_parser().parse_args([])
    for name in flags.CONFIG_FLAGS:
        assert getattr(args, name) == fields[name], name
    assert common.changed_training_flags(args) == []
    given = run.build_parser().parse_args(["--reward-norm", "return", "--bc-warm-start", "3", "--value-clip"])
    config = common.ppo_config_fields(given, "hopper")
    assert (config["reward_norm"], config["bc_warm_start"], config["value_clip"]) == ("return", 3, True)
    assert Config(**config).reward_norm == "return"


def test_a_grid_run_trains_each_value_as_its_own_run_would_in_one_program(tmp_path):
    """RunSpec(grid="alpha=...") trains seeds x values lanes (value-major) of one program: lane i's
    training is that of a plain run at its value with the same seed, eval.json holds a row per value,
    and each lane's files carry its own value."""
    from cairl_jax import outputs

    tiny = dict(env="multigoal", algo="cairl", num_envs=4, unroll_length=4, demos=20, eval_episodes=2, chunk=1,
                no_plots=True, iterations=2, out=str(tmp_path))
    grid = run.run(RunSpec(seeds=1, grid="alpha=0.5,2", name="grid", **tiny))
    run.run(RunSpec(seeds=1, alpha=2.0, name="alpha2", **tiny))
    assert [row["value"] for row in grid.evaluation["grid"]] == [0.5, 2.0]
    assert len(grid.policy_files) == len(grid.reward_files) == 2 and grid.config["lanes"] == 2
    assert [grid.reward(i).metadata["alpha"] for i in range(2)] == [0.5, 2.0]
    assert grid.policy(1).metadata["grid"] == {"alpha": 2.0}
    lanes = outputs.read_metrics(str(tmp_path / "grid" / "metrics.jsonl"))
    alone = outputs.read_metrics(str(tmp_path / "alpha2" / "metrics.jsonl"))
    for key in ("ppo/value_loss", "state/loss", "reward/loss"):
        name = next(k for k in alone if k.endswith(key))
        assert lanes[name].shape == (2, 2) and alone[name].shape == (1, 2)
        np.testing.assert_allclose(lanes[name][1], alone[name][0], rtol=1e-4, err_msg=name)
        assert not np.allclose(lanes[name][0], lanes[name][1]), name  # the other value trains otherwise
    assert "| 0.5 |" in (tmp_path / "grid" / "report.md").read_text()


def test_a_demos_grid_gives_each_lane_its_demo_set_and_splits_into_runs_of_their_own(tmp_path, capsys):
    """--grid demos=5,20: the lanes learn from 5 and from 20 episodes in one program (the 20-episode
    lane as a plain --demos 20 run, whose set is the whole batch); split_grid makes each value a run
    folder that reads back as a plain run of that many demos, with its own lanes as seeds 0..S-1."""
    from cairl_jax import outputs
    from experiments import split_grid

    tiny = dict(env="multigoal", algo="cairl", num_envs=4, unroll_length=4, eval_episodes=2, chunk=1,
                no_plots=True, iterations=2, out=str(tmp_path))
    grid = run.run(RunSpec(seeds=1, grid="demos=5,20", name="dgrid", **tiny))
    run.run(RunSpec(seeds=1, demos=20, name="d20", **tiny))
    assert [(r["value"], r["demos"]["episodes"]) for r in grid.evaluation["grid"]] == [(5.0, 5), (20.0, 20)]
    assert grid.config["demos"] == 20 and grid.policy(0).metadata["grid"] == {"demos": 5.0}
    lanes = outputs.read_metrics(str(tmp_path / "dgrid" / "metrics.jsonl"))
    alone = outputs.read_metrics(str(tmp_path / "d20" / "metrics.jsonl"))
    for key in ("reward/loss", "expert_log_prob"):
        name = next(k for k in alone if k.endswith(key))
        np.testing.assert_allclose(lanes[name][1], alone[name][0], rtol=1e-4, err_msg=name)
        assert not np.allclose(lanes[name][0], lanes[name][1]), name  # 5 episodes train otherwise
    paths = split_grid.split(str(tmp_path / "dgrid"))
    assert [p.rsplit("_", 1)[1] for p in paths] == ["demos5", "demos20"]
    five = RunResult.read(paths[0])
    assert (five.config["demos"], five.config["seeds"], len(five.evaluation["per_seed"])) == (5, 1, 1)
    assert five.evaluation["expert"]["demos"]["episodes"] == 5 and "grid" not in five.evaluation
    assert five.policy(0).metadata["grid"] == {"demos": 5.0} and len(five.reward_files) == 1
    twenty = outputs.read_metrics(str(tmp_path / "dgrid_demos20" / "metrics.jsonl"))
    np.testing.assert_array_equal(twenty["expert_log_prob"], lanes["expert_log_prob"][1:])
    assert RunResult.read(paths[1]).evaluation["summary"]["success"] == grid.evaluation["grid"][1]["success"]
    with pytest.raises(SystemExit) as e:
        split_grid.main([str(tmp_path / "dgrid")])  # its folders exist now
    assert e.value.code == 2 and "dgrid_demos5 exists" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        split_grid.main([str(tmp_path / "d20")])
    assert e.value.code == 2 and "not a --grid run" in capsys.readouterr().err
    theta = tmp_path / "theta"  # a grid over the task's parameter: its lanes' envs differ
    theta.mkdir()
    (theta / "config.json").write_text(json.dumps(grid.config))
    (theta / "eval.json").write_text(json.dumps({**grid.evaluation, "grid_field": "theta"}))
    with pytest.raises(ValueError, match="--grid theta=... run is not split"):
        split_grid.split(str(theta))
