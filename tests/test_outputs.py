"""What the commands write and print: the paper's scoring (experiments.scoring), strict JSON, quiet imports."""
import json

import numpy as np
import pytest

from experiments import scoring


def test_last_quarter_closed_form():
    """8 iterations done: the quarter is iterations 7-8; NaN (no episode ended) is skipped; a seed
    without any finished episode there has None; evaluations before the quarter do not count."""
    returns = np.array([[0, 0, 0, 0, 0, 0, 10.0, 30.0], [0, 0, 0, 0, 0, 0, np.nan, np.nan]])
    evals = [{"iteration": 4, "seed": 0, "return_mean": -99.0},
             {"iteration": 8, "seed": 0, "return_mean": 40.0}, {"iteration": 8, "seed": 1, "return_mean": 20.0}]
    q = scoring.last_quarter({"episode_return": returns}, 8, 100.0, evals)
    assert q["from_iteration"] == 7 and q["train_return_per_seed"] == [20.0, None] and q["train_return_mean"] == 20.0
    assert q["evaluations"] == 1 and q["eval_return_min_per_seed"] == [40.0, 20.0] and q["eval_return_min"] == 20.0
    assert q["train_normalized_mean"] == pytest.approx(0.2) and q["eval_normalized_min"] == pytest.approx(0.2)
    assert "lowest seed-evaluation 20.0 (0.200)" in scoring.describe(q)


def test_a_run_folder_is_scored_from_its_files(tmp_path, capsys):
    run = tmp_path / "r"
    run.mkdir()
    (run / "eval.json").write_text(json.dumps({
        "summary": {"return_mean": 90.0, "return_std": 5.0, "normalized_return": 0.9},
        "per_seed": [{"return_mean": 90.0}], "iterations_done": 4, "train_seconds": 12.0,
        "expert": {"reference_return": 100.0}}))
    (run / "metrics.csv").write_text("iteration,seed,episode_return\n" + "".join(
        f"{i},0,{r}\n" for i, r in zip(range(1, 5), ["nan", 10, 20, 80])))
    assert scoring.main([str(run)]) == 0
    assert "| r | 4 | 12 | 90.0 ± 5.0 (0.900) | 90 | 80.0 (0.800) | - |" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        scoring.main([str(tmp_path)])
    assert e.value.code == 2 and "no eval.json" in capsys.readouterr().err


def test_json_the_project_writes_is_strict(tmp_path):
    """NaN and Infinity, Python or numpy, become null (strict parsers reject them)."""
    from experiments import common

    path = tmp_path / "x.json"
    common.write_json(str(path), {"a": float("nan"), "b": [float("inf"), 1.5], "c": np.float32("nan"),
                                  "d": np.array([1.0, np.nan]), "e": (np.int64(3), np.bool_(True)), "f": "nan"})
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [None, 1.5], "c": None, "d": [1.0, None], "e": [3, True], "f": "nan"}


def test_importing_the_mujoco_tasks_prints_nothing():
    """mjx's note that its optional warp backend is absent is kept out of every command's output."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", "import envs_mjx.locomotion"], capture_output=True, text=True,
                         check=True)
    assert out.stdout == "" and "warp" not in out.stderr, (out.stdout, out.stderr)
