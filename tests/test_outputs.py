"""What the commands write and print: the paper's scoring (experiments.scoring), strict JSON, quiet imports."""
import json

import numpy as np
import pytest

from cairl_jax import console, evaluation, outputs
from experiments import scoring


def test_last_quarter_closed_form():
    """8 iterations done: the quarter is iterations 7-8; NaN (no episode ended) is skipped; a seed
    without any finished episode there has None; evaluations before the quarter do not count."""
    returns = np.array([[0, 0, 0, 0, 0, 0, 10.0, 30.0], [0, 0, 0, 0, 0, 0, np.nan, np.nan]])
    evals = [{"iteration": 4, "seed": 0, "return_mean": -99.0},
             {"iteration": 8, "seed": 0, "return_mean": 40.0}, {"iteration": 8, "seed": 1, "return_mean": 20.0}]
    q = evaluation.last_quarter({"episode_return": returns}, 8, 100.0, evals)
    assert q["from_iteration"] == 7 and q["train_return_per_seed"] == [20.0, None] and q["train_return_mean"] == 20.0
    assert q["evaluations"] == 1 and q["eval_return_min_per_seed"] == [40.0, 20.0] and q["eval_return_min"] == 20.0
    assert q["train_normalized_mean"] == pytest.approx(0.2) and q["eval_normalized_min"] == pytest.approx(0.2)
    assert "lowest seed-evaluation 20.0 (0.200)" in evaluation.describe(q)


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
    assert "| r | 4 | 12 | sample | 90.0 ± 5.0 (0.900) | 90 | 80.0 (0.800) | - |" in capsys.readouterr().out
    ev = json.loads((run / "eval.json").read_text())
    (run / "eval.json").write_text(json.dumps({**ev, "eval_actions": "mean"}))
    assert scoring.main([str(run)]) == 0
    assert "| r | 4 | 12 | mean | 90.0" in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        scoring.main([str(tmp_path)])
    assert e.value.code == 2 and "no eval.json" in capsys.readouterr().err


def test_json_the_project_writes_is_strict(tmp_path):
    """NaN and Infinity, Python or numpy, become null (strict parsers reject them)."""

    path = tmp_path / "x.json"
    outputs.write_json(str(path), {"a": float("nan"), "b": [float("inf"), 1.5], "c": np.float32("nan"),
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


def test_a_long_phase_shows_its_elapsed_seconds_and_the_first_chunk_gives_an_eta():
    """interruptibly(status=...) shows the work's seconds from its second second on and when it ends
    (nothing for work under a second); the progress line bounds the ETA from the first chunk on."""
    import io
    import time


    stream = io.StringIO()
    assert console.interruptibly(lambda: time.sleep(1.3) or 7, status="compiling", stream=stream) == 7
    text = stream.getvalue()
    assert "\rcompiling: 1 s" in text and "compiling: done in 1." in text and text.endswith("\n")
    quiet = io.StringIO()
    console.interruptibly(lambda: None, status="fast", stream=quiet)
    assert quiet.getvalue() == ""
    bar = io.StringIO()
    progress = console.Progress(100, "x", stream=bar, start=20)
    progress.start -= 8.0  # the first chunk (iterations 21-30) took 8 s, compiling included
    progress.update(30)
    eta = float(bar.getvalue().split("ETA <= ")[1].split("s")[0])
    assert abs(eta - 8.0 / 10 * 70) < 0.5, bar.getvalue()  # at most the first chunk's rate
    progress.update(40)
    assert "ETA <=" not in bar.getvalue().split("\r")[-1] and "ETA " in bar.getvalue().split("\r")[-1]


def test_learning_curves_are_titled_and_labelled_and_the_reward_legend_covers_no_goal(tmp_path, monkeypatch):
    import envs_mjx
    from cairl_jax.estimators import disc_optimizer, gail
    from cairl_jax import plots

    figures = []
    real_save = plots._save
    monkeypatch.setattr(plots, "_save", lambda fig, path: (figures.append(fig), fig.canvas.draw(), real_save(fig, path)))
    metrics = {k: np.random.default_rng(0).normal(size=(2, 50)) for k in plots.CURVE_LABELS}
    plots.learning_curves(metrics, str(tmp_path / "c.png"), env_steps_per_iteration=2048)
    axes = figures[0].axes
    assert [a.get_title() for a in axes] == [t for t, _ in plots.CURVE_LABELS.values()]
    assert all(a.get_ylabel() for a in axes) and axes[0].get_xlabel() == "env steps (one seed)"
    ticks = [t.get_text() for t in axes[0].get_xticklabels() if t.get_text()]
    assert ticks and all(len(t) <= 5 for t in ticks), ticks  # 50k, 100k: no colliding 6-digit labels
    assert axes[0].lines[0].get_marker() in ("None", None, "")  # a full curve: lines only
    # a curve of isolated points (episodes ended at few iterations) is drawn with markers, so it shows
    sparse = {"episode_return": np.array([[np.nan, 3.0, np.nan, np.nan]])}
    plots.learning_curves(sparse, str(tmp_path / "s.png"), keys=("episode_return",))
    assert figures[1].axes[0].lines[0].get_marker() == "."

    # reward.png: the legend sits where no goal is
    import jax
    import jax.numpy as jnp

    from cairl_jax import normalization
    from cairl_jax.networks import tanh_gaussian_policy
    from cairl_jax.types import Transition

    env = envs_mjx.make("multigoal")
    z = jnp.zeros(4)
    sample = Transition(jnp.zeros((4, 2)), jnp.zeros((4, 2)), z, jnp.zeros((4, 2)), z, z, z, {})
    est = gail(disc_optimizer(1e-3), num_steps=1, minibatch_size=4, gp_coef=0.0, hidden=(8,))
    policy = tanh_gaussian_policy(2, (8,))
    plots.reward_field(env, est, est.init(jax.random.PRNGKey(0), sample), policy, policy.init(jax.random.PRNGKey(1), 2),
                       normalization.init(2), str(tmp_path / "r.png"), "learned reward", grid=5, actions_per_axis=3)
    ax = figures[-1].axes[0]
    box = ax.get_legend().get_window_extent()
    goals = ax.transData.transform(np.asarray(env.unwrapped.goals))
    assert not any(box.contains(x, y) for x, y in goals), (box, goals)
    assert (tmp_path / "r.png").is_file() and (tmp_path / "c.png").is_file()
