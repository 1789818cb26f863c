"""GPU calls run several cells at once as separate processes (experiments/gpu/learner.sh): run side by
side, sharing the demo cache (made on first use by both at once) and the compile cache, two runs give
exactly what they give one after the other; and what a call sends back is its own cells'."""
import json
import os
import subprocess
import sys
import tarfile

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


def test_a_gpu_call_returns_the_policies_of_its_own_cells_and_skips_a_complete_one(tmp_path):
    """learner.sh's policy archive holds the cells of the call that made it, not those an earlier call on a
    warm machine left beside them (which took it past the size a file may come back at); a cell an earlier
    call finished is skipped and still returned; a run of --grid demos=... comes back as a cell per count."""
    ours = {"ENV", "DEMOS", "DRAW", "BUDGET", "RUN_TIMEOUT", "T4_SEED", "SEEDS", "ALGOS", "RUNS"}  # learner.sh reads them
    env = {**{k: v for k, v in os.environ.items() if k not in ours},
           "PATH": os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""),
           "CAIRL_JAX_CACHE": str(tmp_path / "demo_cache"), "OUT_DIR": str(tmp_path / "o"), "OUT": str(tmp_path),
           "PART": "custom", "KEEP_POLICIES": "1", "ITERS": "2"}
    flags = " ".join([f for f in TINY if f not in ("--demos", "20")] + ["--ppo-minibatches", "4"])

    def call(*names, extra=""):
        runs = ";".join(f"{name}|{flags}{extra} --seed {i}" for i, name in enumerate(names))
        done = subprocess.run(["bash", "experiments/gpu/learner.sh"], cwd=ROOT, env={**env, "RUNS": runs},
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-2000:]
        names = []
        for path in sorted(tmp_path.glob("p_*.tgz")):  # an archive a run
            with tarfile.open(path) as archive:
                names += [m.name for m in archive.getmembers() if m.isfile()]
        return sorted(names), done.stdout

    first, _ = call("first")
    assert first == ["runs/first/policy.npz"] and (tmp_path / "o" / "runs" / "first" / "eval.json").exists()
    second, _ = call("second", extra=" --grid demos=5,20")
    assert second == ["runs/second_demos20/policy.npz", "runs/second_demos5/policy.npz"]
    assert (tmp_path / "o" / "runs" / "first" / "policy.npz").exists()
    assert json.loads((tmp_path / "o" / "runs" / "second_demos5" / "config.json").read_text())["demos"] == 5
    again, log = call("first")
    assert again == ["runs/first/policy.npz"] and "first: complete, skipped" in log
