"""GPU calls run several cells at once as separate processes (experiments/gpu/learner.sh): run side by
side, sharing the demo cache (made on first use by both at once) and the compile cache, two runs give
exactly what they give one after the other."""
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = ["--env", "multigoal", "--algo", "cairl", "--num-envs", "8", "--unroll-length", "8", "--demos", "20",
        "--eval-episodes", "4", "--chunk", "1", "--iterations", "2", "--no-plots"]


def _start(out, name, seed, env):
    argv = [sys.executable, "-m", "experiments.run", *TINY, "--seed", str(seed), "--out", str(out), "--name", name]
    return subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _finish(proc):
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-2000:]


def _evaluation(out, name):
    return json.loads((out / name / "eval.json").read_text())["per_seed"]


def test_cells_run_concurrently_equal_the_same_cells_run_one_after_another(tmp_path):
    env = {**os.environ, "CAIRL_JAX_CACHE": str(tmp_path / "demo_cache")}  # empty: both make the demos
    together = [_start(tmp_path, f"together{s}", s, env) for s in (0, 1)]
    for proc in together:
        _finish(proc)
    for s in (0, 1):
        _finish(_start(tmp_path, f"alone{s}", s, env))
    for s in (0, 1):
        assert _evaluation(tmp_path, f"together{s}") == _evaluation(tmp_path, f"alone{s}")
    assert _evaluation(tmp_path, "together0") != _evaluation(tmp_path, "together1")  # the seeds differ
