"""Checkpoints: bitwise resume (library and CLI level), atomic steps (a SIGKILL mid-save included), config
checks on --resume, the non-finite stop, and Ctrl-C keeping a resumable run directory (docs/reliability.md
lists which test backs which claim)."""
import dataclasses
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import time

import jax
import numpy as np
import pytest

from cairl_jax.checkpoint import CheckpointStore, find_nonfinite
from cairl_jax.config import HParams
from cairl_jax import experts, multiseed, outputs, rundir
from experiments import run

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY_FLAGS = ["--env", "multigoal", "--algo", "cairl", "--seeds", "1", "--num-envs", "8", "--unroll-length", "8",
              "--demos", "20", "--eval-episodes", "4", "--chunk", "1", "--no-plots"]


def _assert_trees_equal(a, b):
    la, lb = jax.tree_util.tree_leaves_with_path(a), jax.tree_util.tree_leaves_with_path(b)
    assert [p for p, _ in la] == [p for p, _ in lb]
    for (path, x), (_, y) in zip(la, lb):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=jax.tree_util.keystr(path))


def test_resume_is_bitwise_identical_to_a_straight_run(tiny_config, expert, tmp_path):
    """4 iterations straight == 2, checkpoint, restore into a fresh trainer's template, 2 more (CPU).

    The three runs share one compiled `run` (compiling is the slow part on CPU); the restore target
    comes from a separately built trainer's eval_shape'd init."""
    config = dataclasses.replace(tiny_config, num_iterations=4)
    hp = HParams()
    fns = multiseed.make_seed_functions(config, 2, 0)
    straight_metrics = []
    _, straight, _ = multiseed.train_seeds(config, hp, expert, 2, 0, 2, lambda f, m: straight_metrics.append(m),
                                        functions=fns)

    split_metrics = []
    with CheckpointStore(tmp_path / "ck") as store:
        def stop_at_2(done, states, metrics):
            store.save(done, states, {"note": "half"})
            return done == 2
        multiseed.train_seeds(config, hp, expert, 2, 0, 2, lambda f, m: split_metrics.append(m), after_chunk=stop_at_2,
                           functions=fns)
        assert store.steps() == [2]
    with CheckpointStore(tmp_path / "ck", create=False) as store:  # a fresh store, trainer and template
        template = multiseed.state_template(config, hp, expert, 2, 0)
        restored, meta = store.restore(template)
    assert meta["step"] == 2 and meta["note"] == "half"
    assert int(restored.iteration[0]) == 2
    _, resumed, _ = multiseed.train_seeds(config, hp, expert, 2, 0, 2, lambda f, m: split_metrics.append(m),
                                       states=restored, start=2, functions=fns)
    _assert_trees_equal(straight, resumed)  # every leaf: params, optimiser/estimator/env states, keys
    _assert_trees_equal(straight_metrics, split_metrics)


def test_checkpoint_manager_keeps_three_and_ignores_half_written_steps(tmp_path):
    state = {"w": np.arange(4.0, dtype=np.float32), "key": np.array([1, 2], np.uint32)}
    with CheckpointStore(tmp_path) as store:
        for step in range(5):
            store.save(step, {"w": state["w"] + step, "key": state["key"]})
        assert store.steps() == [2, 3, 4]
    # A step orbax was still writing: it lives in a temporary directory until its final rename.
    os.makedirs(tmp_path / "9.orbax-checkpoint-tmp-1234" / "state")
    with CheckpointStore(tmp_path, create=False) as store:
        assert store.latest_step() == 4
        restored, _ = store.restore(jax.tree_util.tree_map(np.zeros_like, state))
    np.testing.assert_array_equal(restored["w"], state["w"] + 4)
    assert restored["key"].dtype == np.uint32
    with CheckpointStore(tmp_path, create=False) as store, pytest.raises(ValueError, match="structure"):
        store.restore({"other": state["w"]})


def _saved_leaves(store, step):
    """The leaves of checkpoint `step` as saved (numpy, no template), and its meta."""
    import orbax.checkpoint as ocp

    flat = store.manager.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore())).state
    return flat, store.read_meta(step)


def test_cli_resume_is_bitwise_identical_to_a_straight_run(tmp_path, capfd, caplog):
    """`python -m experiments.run` on multigoal (CPU): --iterations 4 straight, vs --iterations 2 and
    then `--resume <that finished dir> --force --iterations 4`, write the same metrics.jsonl and
    metrics.csv (byte for byte but for the wall_s clock, which goes on across the resume), the same eval.json (but for its wall time) and a final checkpoint
    with bitwise-equal leaves. In-process, with TINY_FLAGS like the other CLI-level tests here, so
    its programs (init, the 1-iteration chunk, evaluate) come from the persistent compile cache."""
    def argv(name, iterations):
        return TINY_FLAGS + ["--iterations", str(iterations), "--out", str(tmp_path), "--name", name]

    assert run.main(argv("straight", 4)) == 0
    assert run.main(argv("split", 2)) == 0
    assert run.main(["--resume", str(tmp_path / "split"), "--force", "--iterations", "4"]) == 0
    straight, split = tmp_path / "straight", tmp_path / "split"
    assert sorted(os.listdir(tmp_path)) == ["split", "straight"]  # no .partial left
    def without_wall(text, csv=False):  # wall_s, the training clock, is the one column that may differ
        if csv:
            lines = [line.split(",") for line in text.splitlines()]
            col = lines[0].index("wall_s")
            return [line[:col] + line[col + 1:] for line in lines]
        return [{k: v for k, v in json.loads(line).items() if k != "wall_s"} for line in text.splitlines()]

    for name in ("metrics.jsonl", "metrics.csv"):
        assert without_wall((straight / name).read_text(), name.endswith("csv")) == without_wall(
            (split / name).read_text(), name.endswith("csv")), name
    rows = [json.loads(line) for line in (split / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [1, 2, 3, 4]
    walls = [r["wall_s"] for r in rows]  # the resumed run's clock goes on from where the first stopped
    assert all(w > 0 for w in walls) and walls == sorted(walls)
    ev_straight, ev_split = (json.loads((d / "eval.json").read_text()) for d in (straight, split))
    assert ev_straight.pop("train_seconds") >= 0
    assert ev_split.pop("train_seconds") >= walls[1]  # the resumed run's seconds include its first part's
    assert ev_straight == ev_split
    with CheckpointStore(straight / "checkpoints", create=False) as a, \
            CheckpointStore(split / "checkpoints", create=False) as b:
        assert a.latest_step() == b.latest_step() == 4
        (la, ma), (lb, mb) = _saved_leaves(a, 4), _saved_leaves(b, 4)
    assert ma["leaf_paths"] == mb["leaf_paths"] and sorted(la) == sorted(lb)
    # the whole TrainState, but for the replay's leaves, empty with disc_rollouts = 1 (not stored)
    assert len(la) == len(ma["leaf_paths"]) - sum(".replay" in p for p in ma["leaf_paths"]) > 10
    for k in sorted(la):
        x, y, path = la[k], lb[k], ma["leaf_paths"][int(k)]
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), path

    # Bad checkpoint directories, reusing these runs (no new compilation). A checkpoint that belongs
    # to another run (here: config.json says another env) is refused before anything is touched.
    foreign = tmp_path / "foreign"
    shutil.copytree(straight, foreign)
    cfg = json.loads((foreign / "config.json").read_text())
    cfg["args"]["env"] = "multigoal_asym"
    (foreign / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(SystemExit) as exc:
        run.main(["--resume", str(foreign), "--force", "--iterations", "5"])
    assert exc.value.code == 2
    assert os.path.isdir(foreign / "checkpoints" / "4") and not (tmp_path / ".foreign.partial").exists()
    # A checkpoint past the --iterations asked for: exit 2 naming both, the run left as it was.
    capfd.readouterr()
    with pytest.raises(SystemExit) as exc:
        run.main(["--resume", str(straight), "--force", "--iterations", "2"])
    assert exc.value.code == 2
    assert "error: --resume: the checkpoint is at iteration 4, past --iterations 2" in capfd.readouterr().err
    assert os.path.isfile(straight / "eval.json") and not (tmp_path / ".straight.partial").exists()
    # A corrupt step: the resume falls back to the last step that can be read, says so in one line
    # (no tensorstore specs), drops the bad step and trains on from there.
    corrupt = tmp_path / "corrupt"
    shutil.copytree(straight, corrupt)
    with CheckpointStore(corrupt / "checkpoints", create=False) as store:
        steps = store.steps()
    assert steps[-1] == 4 and len(steps) >= 2
    for root, _, files in os.walk(corrupt / "checkpoints" / "4"):  # every file, its metadata too
        for f in files:
            with open(os.path.join(root, f), "wb") as fh:
                fh.write(b"\xa7garbage")
    capfd.readouterr()
    assert run.main(["--resume", str(corrupt), "--force", "--iterations", "5"]) == 0
    time.sleep(1.0)  # callbacks of abandoned reads, were there any, have printed by now
    err = capfd.readouterr().err  # the process's stderr: tensorstore's threads print there
    warning = next(line for line in err.splitlines() if line.startswith("warning: checkpoint"))
    assert f"{corrupt / 'checkpoints'}/4 cannot be read" in warning and f"resuming from iteration {steps[-2]}" in warning
    assert len(warning) < 400  # one line, not the specs and tracebacks orbax raises with
    assert "Event loop is closed" not in err and "Traceback" not in err, err[:2000]
    # orbax logs an error for the step's metadata each time it lists the steps: the warning says it once
    assert not [r.getMessage() for r in caplog.records if r.name == "absl" and r.levelno >= logging.ERROR]
    rows = [json.loads(line) for line in (corrupt / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == list(range(1, 6))
    with CheckpointStore(corrupt / "checkpoints", create=False) as store:
        assert store.latest_step() == 5
    # Every step unreadable: refused in one message naming them; the run directory stays as it was.
    broken = tmp_path / "broken"
    shutil.copytree(straight, broken)
    for step in steps:
        _garble(broken / "checkpoints" / str(step))
    capfd.readouterr()
    with pytest.raises(SystemExit) as exc:
        run.main(["--resume", str(broken), "--force", "--iterations", "5"])
    assert exc.value.code == 2
    message = next(line for line in capfd.readouterr().err.splitlines() if "error: --resume" in line)
    assert "can be read" in message and all(f"step {s}:" in message for s in steps) and "\n" not in message
    assert os.path.isdir(broken / "checkpoints" / "4") and not (tmp_path / ".broken.partial").exists()


def _garble(step_dir, data_only=False):
    """Overwrites the files of a step's state: all, or (data_only) the values, not the manifests."""
    for root, _, files in os.walk(step_dir / "state"):
        if data_only and os.path.basename(root) != "d":
            continue
        for f in files:
            with open(os.path.join(root, f), "wb") as fh:
                fh.write(b"garbage")


# The state saved at step s (a function of s, so parent and child agree bit for bit); 4M float32
# (16 MB) makes each save take ~0.1 s, long enough to be caught in the middle.
KILL_STATE = """
import numpy as np
def kill_state(step):
    return {"w": np.arange(4_000_000, dtype=np.float32) * np.float32(step + 0.5),
            "b": np.full((3, 5), step / 3, np.float32), "key": np.array([step, 7 * step], np.uint32)}
"""
# Saves kill_state(s) for s = latest + 1, latest + 2, ... until killed (numpy only: no compilation).
KILL_CHILD = KILL_STATE + """
import sys
from cairl_jax.checkpoint import CheckpointStore
with CheckpointStore(sys.argv[1]) as store:
    step = (store.latest_step() or 0) + 1
    while True:
        store.save(step, kill_state(step), {"note": step})
        step += 1
"""


def _assert_equal_strict(restored, saved):
    """Two flat dicts of arrays: the same keys, values, shapes and dtypes."""
    assert sorted(restored) == sorted(saved)
    for k, x in saved.items():
        np.testing.assert_array_equal(np.asarray(restored[k]), x, strict=True, err_msg=k)


def _ckpt_entries(directory):
    names = os.listdir(directory) if os.path.isdir(directory) else []
    return {n for n in names if n.isdigit()}, {n for n in names if ".orbax-checkpoint-tmp" in n}


def test_sigkill_while_saving_leaves_only_complete_steps(tmp_path):
    """A process SIGKILLed while CheckpointStore writes a step: a fresh store lists only complete
    steps, no completed save is lost, each listed step restores bit for bit, and saving goes on.

    The parent kills the child as soon as a new `<step>.orbax-checkpoint-tmp*` directory appears
    (after the child's 3rd save, so the save in flight also removes the oldest step). Whatever
    moment the kill hits -- writing, renaming, removing the oldest step -- the checks below must
    hold. A kill that hits after the rename (no tmp dir left) is retried, up to 3 children, so that
    at least one kill is known to have hit mid-write."""
    ns = {}
    exec(KILL_STATE, ns)
    kill_state = ns["kill_state"]
    ck = tmp_path / "ck"
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONPATH": ROOT}
    template = jax.tree_util.tree_map(np.zeros_like, kill_state(0))
    mid_write = False
    for attempt in range(3):
        done_before, stale = _ckpt_entries(ck)
        first = max(map(int, done_before), default=0) + 1
        with open(tmp_path / f"child{attempt}.log", "w") as log:
            proc = subprocess.Popen([sys.executable, "-c", KILL_CHILD, str(ck)], cwd=ROOT, env=env,
                                    stdout=log, stderr=subprocess.STDOUT)
        try:
            deadline = time.time() + 60
            in_flight = None
            while in_flight is None:
                assert proc.poll() is None, (tmp_path / f"child{attempt}.log").read_text()
                assert time.time() < deadline, "the child made no progress in 60 s"
                done, tmp = _ckpt_entries(ck)
                if max(map(int, done), default=0) >= first + 2 and tmp - stale:
                    in_flight = min(int(n.split(".")[0]) for n in tmp - stale)
                else:
                    time.sleep(0.002)
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == -signal.SIGKILL
        done, tmp = _ckpt_entries(ck)
        with CheckpointStore(ck, create=False) as store:
            steps = store.steps()
            assert sorted(map(int, done)) == steps  # no other step directory, e.g. half-removed
            assert steps[-1] >= in_flight - 1  # no completed save is lost
            # The save after the latest was cut off while writing (rather than after its rename).
            mid_write = any(int(n.split(".")[0]) > steps[-1] for n in tmp - stale)
            for step in steps:
                restored, meta = store.restore(template, step)
                assert meta["step"] == step and meta["note"] == step
                _assert_equal_strict(restored, kill_state(step))
            # A resumed run saves on (maybe the very step that was in flight, next to its tmp dir).
            store.save(steps[-1] + 1, kill_state(steps[-1] + 1), {"note": steps[-1] + 1})
            assert store.latest_step() == steps[-1] + 1
            _assert_equal_strict(store.restore(template)[0], kill_state(steps[-1] + 1))
        if mid_write:
            break
    assert mid_write, "no kill hit a save in the middle of writing in 3 tries"


def test_old_steps_are_removed_by_an_atomic_rename(tmp_path, monkeypatch):
    """orbax removes a step past max_to_keep with an in-place rmtree; a kill in the middle of it would
    leave a listed step with files missing. CheckpointStore has it renamed into .deleted/ first and
    empties that afterwards: this is the state a kill between the two leaves (nothing listed there)."""
    from cairl_jax import checkpoint

    monkeypatch.setattr(checkpoint.CheckpointStore, "_empty_trash", lambda self: None)
    with CheckpointStore(tmp_path) as store:
        for step in range(5):
            store.save(step, {"w": np.full(3, step, np.float32)})
    assert sorted(os.listdir(tmp_path / checkpoint.TRASH_DIR)) == ["0", "1"]
    monkeypatch.undo()
    with CheckpointStore(tmp_path, create=False) as store:
        assert store.steps() == [2, 3, 4]
        store.save(5, {"w": np.full(3, 5, np.float32)})
        assert store.steps() == [3, 4, 5]
    assert sorted(os.listdir(tmp_path)) == ["3", "4", "5"]


def test_typed_prng_keys_round_trip(tmp_path):
    state = {"key": jax.random.split(jax.random.key(3), 2), "x": np.ones(2, np.float32)}
    with CheckpointStore(tmp_path) as store:
        store.save(1, state)
        restored, _ = store.restore(jax.eval_shape(lambda: state))
    assert jax.dtypes.issubdtype(restored["key"].dtype, jax.dtypes.prng_key)
    np.testing.assert_array_equal(jax.random.key_data(restored["key"]), jax.random.key_data(state["key"]))


def test_zero_size_leaves_round_trip(tmp_path):
    """mjx.Data has empty arrays (e.g. no mocap bodies); orbax refuses them, so they are rebuilt."""
    state = {"empty": np.zeros((4, 0, 3), np.float32), "x": np.arange(3, dtype=np.float32),
             "none": np.zeros((0,), np.int32)}
    with CheckpointStore(tmp_path) as store:
        store.save(1, state)
        restored, _ = store.restore(jax.eval_shape(lambda: state))
    for k, v in state.items():
        assert restored[k].shape == v.shape and restored[k].dtype == v.dtype
    np.testing.assert_array_equal(restored["x"], state["x"])


def test_find_nonfinite_names_metric_iteration_and_state_leaf():
    ok = {"loss": np.zeros((2, 3)), "episodes": np.array([[0, 1, 1], [1, 1, 1]]),
          "episode_length": np.array([[np.nan, 5.0, 5.0], [5.0, 5.0, 5.0]])}
    assert find_nonfinite(ok, {"w": np.ones(2)}, 10) is None  # NaN episode_length with no episode is by design
    bad = {**ok, "learned_reward": np.array([[0.0, 0.0, np.inf], [0.0, np.nan, 0.0]])}
    assert find_nonfinite(bad, None, 10) == "non-finite value in metric 'learned_reward' at iteration 12 (seed 1)"
    msg = find_nonfinite(ok, {"params": {"w": np.array([1.0, np.nan])}}, 10)
    assert msg == "non-finite value in state leaf ['params']['w'] after iteration 13"


def _write_saved_run(tmp_path, argv):
    """A run directory whose config.json is what the CLI records (no training)."""
    args, config, hparams, final_dir = run.parse(argv + ["--out", str(tmp_path), "--name", "r"])
    saved_args = {k: getattr(args, k) for k in run.RUN_ARGS}
    with CheckpointStore(os.path.join(final_dir, "checkpoints")) as store:  # a stand-in state, real metadata
        store.save(0, {"x": np.zeros(1, np.float32)}, {"run_config": {"args": saved_args}})
    outputs.write_json(os.path.join(final_dir, "config.json"), {"args": saved_args})
    return final_dir


def test_resume_with_differing_flags_names_the_fields(tmp_path, capsys):
    path = _write_saved_run(tmp_path, TINY_FLAGS + ["--iterations", "4"])
    with pytest.raises(SystemExit) as exc:
        run.main(["--resume", path, "--num-envs", "16", "--alpha", "0.5"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "num_envs (saved 8, given 16)" in err and "alpha (saved 1.0, given 0.5)" in err and "--force" in err
    with pytest.raises(SystemExit):  # --force overrides only the safe fields
        run.main(["--resume", path, "--force", "--iterations", "8", "--num-envs", "16"])
    err = capsys.readouterr().err
    assert "field(s) num_envs" in err and "iterations" not in err.split("field(s)")[1].split(":")[0]
    with pytest.raises(SystemExit):
        run.main(["--resume", path, "--iterations", "8"])
    assert "field(s) iterations" in capsys.readouterr().err
    # Equal values and --force on a safe field parse fine.
    args, config, _, _ = run.parse(["--resume", path, "--num-envs", "8", "--force", "--iterations", "8"])
    assert config.num_iterations == 8 and config.num_envs == 8 and args.demos == 20


def test_nonfinite_state_stops_naming_the_leaf_and_keeps_the_last_finite_checkpoint(tmp_path, monkeypatch, capsys):
    """The params turn NaN in iteration 3: exit 3 naming the param path; checkpoint 2 stays and restores finite."""
    real = multiseed.make_seed_functions

    def poisoned(config, seeds, base_seed=0, **layout):
        trainer, keys, init, run_fn = real(config, seeds, base_seed, **layout)

        def run_poisoned(states, hp, expert, n):
            states, metrics = run_fn(states, hp, expert, n)
            if int(states.iteration[0]) >= 3:
                bias = states.params["policy"]["mean"]["params"]["Dense_0"]["bias"]
                params = jax.tree_util.tree_map(lambda x: x, states.params)
                params["policy"]["mean"]["params"]["Dense_0"]["bias"] = bias.at[0, 0].set(np.nan)
                states = states._replace(params=params)
            return states, metrics
        return trainer, keys, init, run_poisoned

    monkeypatch.setattr(multiseed, "make_seed_functions", poisoned)
    argv = TINY_FLAGS + ["--iterations", "5", "--checkpoint-every", "1", "--out", str(tmp_path), "--name", "nan"]
    assert run.main(argv) == rundir.NONFINITE_EXIT
    err = capsys.readouterr().err
    assert "non-finite value in state leaf .params['policy']['mean']['params']['Dense_0']['bias'] after iteration 3" in err
    partial = tmp_path / ".nan.partial"
    assert partial.is_dir() and not (tmp_path / "nan").exists()
    monkeypatch.setattr(multiseed, "make_seed_functions", real)
    with CheckpointStore(partial / "checkpoints", create=False) as store:
        assert store.latest_step() == 2
        args, config, hparams, _ = run.parse(["--resume", str(partial)])
        expert, _ = experts.task_demos("multigoal", jax.random.PRNGKey(10_000), 20)
        state, meta = store.restore(multiseed.state_template(config, hparams, expert, 1, 0))
    assert int(state.iteration[0]) == 2 and find_nonfinite({}, state) is None


def _signal_once_there(flags, env, ready, signum, wait):
    """`python -m experiments.run TINY_FLAGS flags` in a subprocess, sent `signum` as soon as the path
    `ready` exists (at most `wait` s); -> (the finished process, its stderr)."""
    argv = [sys.executable, "-m", "experiments.run", *TINY_FLAGS, *flags]
    proc = subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + wait
        while not ready.is_dir():
            assert proc.poll() is None, proc.communicate()
            assert time.time() < deadline, f"no {ready} after {wait} s"
            time.sleep(0.05)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc, err


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_keeps_a_resumable_partial_dir_and_resume_completes(tmp_path, signum, code):
    """A real Ctrl-C (SIGINT) or SIGTERM to `python -m experiments.run` after its first chunk checkpoint:
    exit 130 / 143, the .partial dir and a checkpoint remain; --resume (after SIGINT only, to keep the
    suite short) finishes with every iteration exactly once."""
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONUNBUFFERED": "1"}
    partial = tmp_path / ".sig.partial"
    proc, err = _signal_once_there(["--iterations", "400", "--checkpoint-every", "1", "--out", str(tmp_path),
                                    "--name", "sig"], env, partial / "checkpoints" / "1", signum, wait=120)
    assert proc.returncode == code, err
    assert "resume with: python -m experiments.run --resume" in err
    with CheckpointStore(partial / "checkpoints", create=False) as store:
        stopped_at = store.latest_step()
    assert 1 <= stopped_at < 400
    if signum != signal.SIGINT:
        return
    # Finish it (in-process, to skip a second interpreter start), shortening the run to just past the
    # interrupt: a safe --force override.
    target = stopped_at + 1
    assert run.main(["--resume", str(partial), "--force", "--iterations", str(target)]) == 0
    final = tmp_path / "sig"
    assert final.is_dir() and not partial.exists()
    rows = [json.loads(line) for line in (final / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == list(range(1, target + 1))
    assert (final / "eval.json").is_file()
    assert json.loads((final / "config.json").read_text())["args"]["iterations"] == target


def test_ctrl_c_while_the_train_step_compiles_exits_130_not_an_abort(tmp_path):
    """A real SIGINT while the first chunk compiles (step 0 is saved, then the train step compiles; no
    compile cache, so it compiles for real): exit 130 with the resume command, not XLA's abort (134)
    as the interpreter finalises under the abandoned compilation."""
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env.update(JAX_PLATFORMS="cpu", PYTHONUNBUFFERED="1")
    partial = tmp_path / ".c.partial"
    proc, err = _signal_once_there(["--iterations", "50", "--out", str(tmp_path), "--name", "c"], env,
                                   partial / "checkpoints" / "0", signal.SIGINT, wait=180)
    assert proc.returncode == 130, err
    assert "SIGINT: stopping now" in err and "resume with: python -m experiments.run --resume" in err
    assert (partial / "checkpoints" / "0").is_dir() and not (partial / rundir.LOCK).exists()


def test_ctrl_c_during_the_final_evaluation_keeps_the_run_and_resume_finishes_it(tmp_path, capsys, monkeypatch):
    """A signal after training (here: while the final evaluation runs) stops at once with exit 130, the
    folder and its last checkpoint kept and the resume command printed; the resume trains no further
    and evaluates and writes everything."""
    import threading

    real, release = multiseed.seed_evaluator, threading.Event()

    def interrupted_evaluator(trainer, actions="sample"):
        evaluate = real(trainer, actions)

        def stuck(states, key, episodes):
            os.kill(os.getpid(), signal.SIGINT)
            release.wait(60)
            return evaluate(states, key, episodes)
        return stuck

    monkeypatch.setattr(multiseed, "seed_evaluator", interrupted_evaluator)
    try:
        code = run.main([*TINY_FLAGS, "--iterations", "2", "--out", str(tmp_path), "--name", "e"])
    finally:
        release.set()
    assert code == 130
    err = capsys.readouterr().err
    partial = tmp_path / ".e.partial"
    assert "SIGINT: stopping now" in err and f"resume with: python -m experiments.run --resume {partial}" in err
    assert not (tmp_path / "e").exists() and not (partial / "eval.json").exists()
    with CheckpointStore(partial / "checkpoints", create=False) as store:
        assert store.latest_step() == 2
    monkeypatch.setattr(multiseed, "seed_evaluator", real)
    assert run.main(["--resume", str(partial)]) == 0
    final = tmp_path / "e"
    assert (final / "eval.json").is_file() and not partial.exists()
    rows = [json.loads(line) for line in (final / "metrics.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [1, 2]

