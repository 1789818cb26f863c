"""experiments.table4 (and the grid it shares with experiments.transfer): bad flags fail before any
run; the table's cells are the per-seed statistics of each run's eval.json, with the paper's beside."""
import json
import os
import shutil

import numpy as np
import pytest

from cairl_jax import evaluation, experts, outputs, tasks
from experiments import common, run, table4, transfer
from experiments.spec import RunResult


@pytest.mark.parametrize("argv, message", [(["--envs", "multigoal"], "--envs: unknown ['multigoal']"),
                                           (["--algos", "nope"], "--algos: unknown ['nope']"),
                                           (["--demos", "0"], "--demos must be integers >= 1"),
                                           (["--demos", "four"], "--demos must be comma-separated integers"),
                                           (["--seeds", "0"], "--seeds must be >= 1"),
                                           (["--iterations", "0"], "--iterations must be >= 1"),
                                           (["--runs", "/proc/x"], "--runs: cannot create or write /proc/x"),
                                           (["--out", "/proc/y"], "--out: cannot create or write /proc/y")])
def test_bad_flags_exit_2_before_any_run(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        table4.main(["--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out")] + argv)  # argv's own win
    assert exc.value.code == 2 and message in capsys.readouterr().err
    assert os.listdir(tmp_path) == []


# Per-seed mean returns the fake run reports, by (env, algo, demos).
RETURNS = {("hopper", "gail", 4): [10.0, 30.0], ("hopper", "cairl_softplus", 4): [50.0, 70.0],
           ("hopper", "gail", 100): [1.0, 3.0], ("hopper", "cairl_softplus", 100): [5.0, 5.0]}


@pytest.fixture
def fake_run(monkeypatch):
    """run.run replaced by one that writes what a finished run writes, and records its spec's argv."""
    calls = []

    def fake_run_(spec):
        argv = spec.argv()
        calls.append(argv)
        get = lambda flag, default=None: argv[argv.index(flag) + 1] if flag in argv else default
        env, algo = get("--env"), get("--algo")
        returns = RETURNS.get((env, algo, int(get("--demos", "100"))), [1.0, 2.0])
        run_dir = os.path.join(get("--out"), get("--name"))
        os.makedirs(run_dir)
        ev = {"summary": {"return_mean": sum(returns) / 2, "return_std": 1.0, "return_seed_std": 1.0,
                          "length_mean": 10.0, "distance_mean": 0.5},
              "per_seed": [{"return_mean": r} for r in returns],
              "expert": {"env": env, "return_mean": 100.0, "return_std": 5.0},
              "iterations_done": 2, "env_steps": 128, "train_seconds": 1.0, "eval_actions": "mean"}
        with open(os.path.join(run_dir, "eval.json"), "w") as f:
            json.dump(ev, f)
        with open(os.path.join(run_dir, "metrics.jsonl"), "w") as f:
            for it in (1, 2):
                for seed, r in enumerate(returns):
                    f.write(json.dumps({"iteration": it, "seed": seed, "wall_s": 1.5 * it, "episode_return": r}) + "\n")
        with open(os.path.join(run_dir, "config.json"), "w") as f:
            json.dump({"seeds": len(returns), "algo": algo, "demos": int(get("--demos", "100")), "argv": argv,
                       "args": {"env": env, "algo": algo}}, f)
        for seed in range(len(returns)):  # each seed "learnt" the expert itself
            shutil.copy(experts.expert_path(tasks.env_defaults(env)["source"]),
                        os.path.join(run_dir, outputs.artifact_name("policy", seed, len(returns))))
        return RunResult.read(run_dir)

    monkeypatch.setattr(run, "run", fake_run_)
    return calls


def test_table_cells_are_seed_mean_and_std_over_the_expert(fake_run, tmp_path):
    out = tmp_path / "out"
    code = table4.main(["--envs", "hopper", "--algos", "gail,cairl_softplus", "--demos", "4,100", "--seeds", "2",
                        "--iterations", "2", "--runs", str(tmp_path / "runs"), "--out", str(out), "--tag", "_t"])
    assert code == 0
    # One run per (demos, env, algo), each with its demos count and the shared budget.
    assert [(c[c.index("--algo") + 1], c[c.index("--demos") + 1]) for c in fake_run] == [
        ("gail", "4"), ("cairl_softplus", "4"), ("gail", "100"), ("cairl_softplus", "100")]
    assert all(c[c.index("--iterations") + 1] == "2" and c[c.index("--seeds") + 1] == "2" for c in fake_run)
    md = (out / "table4_t.md").read_text()
    # mean, population std over seeds, / the expert's own mean-action return (not the demos' 100)
    ref, _ = common.expert_reference_return("hopper")
    assert ref > 3000 and common.expert_reference_return("no_such_task") is None
    assert f"| gail | 20.0 ± 10.0 ({20 / ref:.2f}) |" in md
    assert f"| cairl_softplus | 60.0 ± 10.0 ({60 / ref:.2f}) |" in md
    assert f"| cairl_softplus | 5.0 ± 0.0 ({5 / ref:.2f}) |" in md
    assert "| demos (ours) | 100.0 ± 5.0 |" in md and f"| expert (ours, mean action) | {ref:.1f} |" in md
    assert "| cairl_softplus (paper) | 3565.4 ± 233 |" in md       # the paper's 4-demo CAIRL on Hopper
    assert "| cairl_softplus (paper) | 3571.6 ± 309 |" in md       # and its 100-demo one
    # the aggregate: IQM over tasks x seeds of the same normalised scores (2 values: their mean), its profile
    assert f"| gail | {20 / ref:.3f} | [" in md and f"| cairl_softplus | {5 / ref:.3f} | [{5 / ref:.3f}, {5 / ref:.3f}] |" in md
    assert (out / "table4_t_profile_d4.png").is_file() and (out / "table4_t_profile_d100.png").is_file()
    raw = json.loads((out / "table4_t.json").read_text())
    assert len(raw["runs"]) == 4 and raw["paper"]["4"]["gail"]["hopper"] == [3227.6, 403]
    assert (out / "table4_t_curves.png").stat().st_size > 0


def test_transfer_runs_through_the_same_grid(fake_run, tmp_path):
    out = tmp_path / "out"
    code = transfer.main(["--envs", "slope_hopper", "--algos", "gail", "--seeds", "2", "--iterations", "2",
                          "--runs", str(tmp_path / "runs"), "--out", str(out)])
    assert code == 0 and len(fake_run) == 1 and "--demos" not in fake_run[0]
    assert "| slope_hopper | gail | 1.5 ± 1.0 |" in (out / "transfer.md").read_text()


def failing_run(spec):
    raise run.RunFailed(3, "a NaN in training")


def test_a_failed_run_stops_the_grid_and_writes_no_table(monkeypatch, tmp_path):
    monkeypatch.setattr(run, "run", failing_run)
    code = table4.main(["--envs", "hopper", "--algos", "gail", "--demos", "4", "--runs", str(tmp_path / "runs"),
                        "--out", str(tmp_path / "out")])
    assert code == 3 and not (tmp_path / "out").exists()


def test_gymnasium_table_scores_each_seeds_policy_against_the_expert(fake_run, tmp_path, capsys):
    """--gymnasium: every seed's policy file and the expert act in Gymnasium's Hopper-v4 with mean actions;
    policies that are the expert itself score exactly its return there (same seeds, deterministic)."""
    pytest.importorskip("gymnasium")
    out = tmp_path / "out"
    code = table4.main(["--envs", "hopper", "--algos", "gail", "--demos", "4", "--seeds", "2", "--gymnasium",
                        "--gym-episodes", "1", "--runs", str(tmp_path / "runs"), "--out", str(out), "--tag", "_g"])
    assert code == 0
    raw = json.loads((out / "table4_g.json").read_text())
    expert = raw["gymnasium_expert"]["hopper"]["return_mean"]
    assert expert > 3000  # the shipped hopper expert runs in Gymnasium with its mean action
    (cell,) = raw["runs"]
    assert cell["gymnasium"]["per_seed"] == [expert, expert] and cell["gymnasium"]["falls"] == 0
    md = (out / "table4_g.md").read_text()
    assert "### In Gymnasium v4 (MuJoCo C), 4 expert episodes" in md and f"| gail | {expert:.1f} ± 0.0 (1.00) |" in md

    # The scores are kept beside the cell: without its policy files (not committed) the table is made again
    # from gymnasium.json; asked for other episodes, it names the missing policy file and writes nothing.
    (run_dir,) = (tmp_path / "runs").iterdir()
    for p in run_dir.glob("policy*.npz"):
        p.unlink()
    argv = ["--from-runs", str(run_dir), "--gymnasium", "--gym-episodes", "1", "--tag", "_g"]
    assert table4.main(argv + ["--out", str(tmp_path / "again")]) == 0
    again = json.loads((tmp_path / "again" / "table4_g.json").read_text())
    assert again["runs"][0]["gymnasium"]["per_seed"] == [expert, expert]
    argv[argv.index("1")] = "2"
    assert table4.main(argv + ["--out", str(tmp_path / "other")]) == 2
    assert "no policy file to score in Gymnasium" in capsys.readouterr().err and not (tmp_path / "other").exists()


def test_a_stopped_grid_continues_without_redoing_its_finished_cells(fake_run, monkeypatch, tmp_path):
    """The table is rewritten after every cell (cells not run yet shown as such); run again, a cell
    already in the JSON with the same flags is skipped, and one with another budget runs again."""
    out, runs = tmp_path / "out", tmp_path / "runs"
    argv = ["--envs", "hopper", "--algos", "gail,cairl_softplus", "--demos", "4", "--seeds", "2", "--iterations", "2",
            "--runs", str(runs), "--out", str(out)]
    stamps = iter(range(10))
    monkeypatch.setattr(table4.grid, "stamp", lambda: f"t{next(stamps)}")  # a new run name per grid, as in life
    working = run.run
    monkeypatch.setattr(run, "run", lambda spec: working(spec) if spec.algo == "gail" else failing_run(spec))
    assert table4.main(argv) == 3  # the second cell failed
    md = (out / "table4.md").read_text()
    ref, _ = common.expert_reference_return("hopper")
    assert f"| gail | 20.0 ± 10.0 ({20 / ref:.2f}) |" in md and "| cairl_softplus | not run |" in md
    monkeypatch.setattr(run, "run", working)
    fake_run.clear()
    assert table4.main(argv) == 0
    assert [c[c.index("--algo") + 1] for c in fake_run] == ["cairl_softplus"]  # gail was not run again
    md = (out / "table4.md").read_text()
    assert f"| gail | 20.0 ± 10.0 ({20 / ref:.2f}) |" in md and f"| cairl_softplus | 60.0 ± 10.0 ({60 / ref:.2f}) |" in md
    fake_run.clear()
    assert table4.main(argv[:-4] + ["--iterations", "3"] + argv[-4:]) == 0  # another budget: every cell again
    assert [c[c.index("--algo") + 1] for c in fake_run] == ["gail", "cairl_softplus"]
    # a cell scored with sampled actions (a run made before the mode was recorded) is not reused: run again
    saved = json.loads((out / "table4.json").read_text())
    for cell in saved["runs"]:
        cell.pop("eval_actions", None)
    (out / "table4.json").write_text(json.dumps(saved))
    fake_run.clear()
    assert table4.main(argv[:-4] + ["--iterations", "3"] + argv[-4:]) == 0
    assert [c[c.index("--algo") + 1] for c in fake_run] == ["gail", "cairl_softplus"]


def test_the_oracle_row_is_ppo_on_the_true_reward_at_the_same_budget(fake_run, tmp_path):
    out = tmp_path / "out"
    assert table4.main(["--envs", "hopper", "--algos", "gail,oracle", "--demos", "4", "--seeds", "2", "--iterations",
                        "2", "--runs", str(tmp_path / "runs"), "--out", str(out)]) == 0
    gail, oracle = fake_run
    assert oracle[oracle.index("--algo") + 1] == "cairl_jax.methods:ENV_REWARD" and "0.1" == oracle[oracle.index("--alpha") + 1]
    strip = lambda c: [f for i, f in enumerate(c) if not (c[i - 1] in ("--algo", "--alpha", "--name") or f in ("--algo", "--alpha", "--name"))]
    assert strip(gail) == strip(oracle)  # the same budget, seeds and flags otherwise
    ref, _ = common.expert_reference_return("hopper")
    assert f"| oracle | 1.5 ± 0.5 ({1.5 / ref:.2f}) |" in (out / "table4.md").read_text()


def test_a_cells_curve_is_against_env_steps_of_one_seed_and_wall_time(fake_run, tmp_path):
    table4.main(["--envs", "hopper", "--algos", "gail", "--demos", "4", "--seeds", "2", "--iterations", "2",
                 "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out")])
    (run_dir,) = [d for d in (tmp_path / "runs").iterdir()]
    ev = json.loads((run_dir / "eval.json").read_text())  # 128 env steps over 2 iterations x 2 seeds
    curve = evaluation.training_curve(str(run_dir / "metrics.jsonl"), ev)
    assert curve["return"].tolist() == [[10.0, 10.0], [30.0, 30.0]]
    assert curve["env_steps"].tolist() == [32.0, 64.0] and curve["wall_s"].tolist() == [1.5, 3.0]
    assert (tmp_path / "out" / "table4_curves.png").stat().st_size > 1000


def test_the_update_shape_flags_reach_every_cells_config(fake_run, tmp_path):
    """--ppo-epochs and the other shape flags are passed to each cell's run, whose Config takes them;
    left out, each cell trains at its task's default."""
    argv = ["--envs", "hopper", "--algos", "gail", "--demos", "4", "--seeds", "1", "--iterations", "2",
            "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out")]
    assert table4.main(argv + ["--ppo-epochs", "2", "--ppo-minibatches", "4", "--disc-rollouts", "2"]) == 0
    cell = fake_run[-1]
    cell[cell.index("--name") + 1] = "parsed"  # the fake run made the cell's folder
    config = run.parse(cell)[1]
    assert (config.ppo_epochs, config.ppo_minibatches, config.disc_rollouts) == (2, 4, 2)
    shutil.rmtree(tmp_path / "out")
    assert table4.main(argv) == 0 and len(fake_run) == 2
    cell = fake_run[-1]
    cell[cell.index("--name") + 1] = "parsed"
    d = tasks.env_defaults("hopper")
    assert "--ppo-epochs" not in cell and run.parse(cell)[1].ppo_epochs == d["ppo_epochs"]


def test_the_table_is_made_again_from_the_run_folders_alone(fake_run, tmp_path, capsys):
    """--from-runs: the same table from the cells' run directories, without training (e.g. those GPU calls
    trained concurrently); a folder that is not a finished run is refused by name (exit 2)."""
    runs, out = tmp_path / "runs", tmp_path / "out"
    assert table4.main(["--envs", "hopper", "--algos", "gail,cairl_softplus,oracle", "--demos", "4", "--seeds", "2",
                        "--runs", str(runs), "--out", str(out)]) == 0
    trained = len(fake_run)
    again = tmp_path / "again"
    assert table4.main(["--from-runs", *sorted(str(p) for p in runs.iterdir()), "--out", str(again)]) == 0
    assert len(fake_run) == trained  # nothing trained
    ref, _ = common.expert_reference_return("hopper")
    md = (again / "table4.md").read_text()
    for row in (f"| gail | 20.0 ± 10.0 ({20 / ref:.2f}) |", f"| cairl_softplus | 60.0 ± 10.0 ({60 / ref:.2f}) |",
                f"| oracle | 1.5 ± 0.5 ({1.5 / ref:.2f}) |"):
        assert row in md and row in (out / "table4.md").read_text()
    assert "## 100 expert episodes" not in md  # the layout is what the runs hold
    with pytest.raises(SystemExit) as exc:
        table4.main(["--from-runs", str(runs), "--out", str(tmp_path / "bad")])
    assert exc.value.code == 2 and f"--from-runs: {runs / 'config.json'}: no such file" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
    lanes = next(p for p in runs.iterdir() if "gail" in p.name)  # a --grid run holds several cells: refused
    ev = json.loads((lanes / "eval.json").read_text())
    (lanes / "eval.json").write_text(json.dumps({**ev, "grid_field": "demos", "grid": [{"value": 4.0}]}))
    with pytest.raises(SystemExit) as exc:
        table4.main(["--from-runs", str(lanes), "--out", str(tmp_path / "bad")])
    assert exc.value.code == 2 and "split it first (python -m experiments.split_grid" in capsys.readouterr().err


def test_a_method_with_no_cell_at_a_demo_count_stays_out_of_that_counts_aggregate(fake_run, tmp_path):
    """The oracle learns no reward from demos, so its cell is run at one demo count: the other count's IQM
    is over the methods that have cells there, not dropped for the oracle's missing one."""
    runs = tmp_path / "runs"
    for algos, demos in (("gail,oracle", "4"), ("gail", "100")):
        assert table4.main(["--envs", "hopper", "--algos", algos, "--demos", demos, "--seeds", "2", "--runs", str(runs),
                            "--out", str(tmp_path / f"out{demos}")]) == 0
    assert table4.main(["--from-runs", *sorted(str(p) for p in runs.iterdir()), "--out", str(tmp_path / "all")]) == 0
    ref, _ = common.expert_reference_return("hopper")
    hundred = (tmp_path / "all" / "table4.md").read_text().split("## 100 expert episodes")[1]
    assert "| oracle | not run |" in hundred and "No aggregate" not in hundred
    assert f"| gail | {2 / ref:.3f} | [" in hundred and "| oracle | 0." not in hundred


def test_run_folders_with_their_evaluations_give_curves_of_the_score_against_steps_and_time(fake_run, tmp_path):
    """--from-runs where every cell kept evals.jsonl (its mean-action evaluations during training, what the
    table scores): the curves are those, one seed's env steps and the training seconds spread evenly over
    the iterations on the x axes."""
    runs = tmp_path / "runs"
    assert table4.main(["--envs", "hopper", "--algos", "gail", "--demos", "4", "--seeds", "2", "--runs", str(runs),
                        "--out", str(tmp_path / "out")]) == 0
    (run_dir,) = runs.iterdir()
    (run_dir / "metrics.jsonl").unlink()  # as the cells kept in the repository: no training metrics
    rows = [{"iteration": 1, "seed": 0, "return_mean": 5.0}, {"iteration": 1, "seed": 1, "return_mean": None},
            {"iteration": 2, "seed": 0, "return_mean": 7.0}, {"iteration": 2, "seed": 1, "return_mean": 9.0}]
    (run_dir / "evals.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    result = {**json.loads((run_dir / "eval.json").read_text()), "run_dir": str(run_dir)}
    curves, ylabel = evaluation.run_curves({(4, "hopper", "gail"): result})
    curve = curves[(4, "hopper", "gail")]  # 128 env steps over 2 iterations x 2 seeds, 1 s of training
    np.testing.assert_array_equal(curve["return"], [[5.0, 7.0], [np.nan, 9.0]])
    assert curve["env_steps"].tolist() == [32.0, 64.0] and curve["wall_s"].tolist() == [0.5, 1.0]
    assert ylabel == evaluation.EVALS_YLABEL
    assert table4.main(["--from-runs", str(run_dir), "--out", str(tmp_path / "again")]) == 0
    assert (tmp_path / "again" / "table4_curves.png").stat().st_size > 1000
    assert "Curves: table4_curves.png (the mean-action evaluations during training" in (
        tmp_path / "again" / "table4.md").read_text()
