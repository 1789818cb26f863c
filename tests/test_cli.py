"""experiments.run as a user meets it: bad input fails early and clearly; a tiny run writes its outputs."""
import json
import os
import time

import numpy as np
import pytest

from cairl_jax import console, evaluation, experts, methods, tasks
from cairl_jax.config import HParams
from cairl_jax.methods import METHODS
from experiments import run


@pytest.mark.parametrize("argv, message", [
    (["--env", "nope"], "valid choices: multigoal, multigoal_asym"),
    (["--algo", "nope"], "valid choices: cairl"),
    (["--seeds", "0"], "--seeds must be >= 1"),
    (["--alpha", "-1"], "--alpha must be > 0"),
    (["--gp-coef", "-1"], "--gp-coef must be >= 0"),
    (["--demo-action-bound", "0"], "--demo-action-bound must be in (0, 1]"),
    (["--env", "multigoal_ant", "--demos", "6"], "--demos 6: multigoal_ant's demos are turned onto its 4 goals"),
    (["--env", "multigoal_ant", "--demo-actions", "sample"], "demos take the ant expert's mean actions"),
    (["--env", "multigoal_ant", "--env-param", "observation=joints"], "observation must be one of paper, full"),
    (["--demo-action-bound", "1.5"], "--demo-action-bound must be in (0, 1]"),
    (["--activation-coef", "-1"], "--activation-coef must be >= 0"),
    (["--disc-rollouts", "0"], "--disc-rollouts must be >= 1"),
    (["--name", "../x"], "plain directory name"),
    (["--env", "hopper", "--physics", "exact"], "--physics: unknown preset 'exact'; valid choices: fast, standard"),
    (["--env", "multigoal", "--physics", "fast"], "--physics: multigoal is a point-mass task"),
    (["--env", "hopper", "--demo-actions", "greedy"], "--demo-actions: unknown mode 'greedy'; valid choices: mean, sample"),
    (["--alpha", "inf"], "argument --alpha: 'inf' is not a finite number"),
    (["--policy-lr", "nan"], "argument --policy-lr: 'nan' is not a finite number"),
    (["--time-budget", "1e999"], "argument --time-budget: '1e999' is not a finite number"),
    # sizes that cannot fit: refused with the numbers before anything is built or compiled
    (["--num-envs", "1000000000"], "--num-envs 1000000000 x --unroll-length 32 x --seeds 1: training needs at least"),
    (["--demos", "10000000000"], "--demos 10000000000: 10000000000 episodes of up to"),
])
def test_bad_flags_exit_2_with_message_and_write_nothing(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        run.main(argv + ["--out", str(tmp_path)])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert os.listdir(tmp_path) == []


def test_a_users_method_runs_by_module_and_name_and_bad_ones_are_named(tmp_path, capsys, monkeypatch):
    """`--algo package.module:name` of a `methods.Method` trains like a shipped method, with the
    run's outputs, its learned reward included (a "method" reward file naming it)."""
    monkeypatch.syspath_prepend(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    argv = ["--env", "multigoal", "--algo", "examples.lsgail:LS_GAIL", "--iterations", "2", "--num-envs", "8",
            "--unroll-length", "8", "--demos", "20", "--eval-episodes", "10", "--chunk", "1", "--no-plots",
            "--out", str(tmp_path), "--name", "ls"]
    assert run.main(argv) == 0
    out = tmp_path / "ls"
    assert json.loads((out / "config.json").read_text())["config"]["algo"] == "examples.lsgail:LS_GAIL"
    import jax

    import cairl_jax

    assert (out / "policy.npz").is_file()
    assert "Figures: none (--no-plots)." in (out / "report.md").read_text()  # it names no figure not drawn
    reward = cairl_jax.load_reward(out / "reward.npz")
    assert reward.kind == "method" and reward.metadata["algo"] == "examples.lsgail:LS_GAIL"
    assert reward.metadata["reads"] == ["obs", "action"]
    r = reward.reward(jax.numpy.zeros((5, 2)), jax.numpy.zeros((5, 2)))
    assert r.shape == (5,) and bool(jax.numpy.all(jax.numpy.isfinite(r)))
    assert "est/loss" in json.loads((out / "metrics.jsonl").read_text().splitlines()[0])
    for algo, message in [("nomodule_xyz:X", "cannot import module 'nomodule_xyz'"),
                          ("examples.lsgail:NOPE", "has no 'NOPE'"),
                          ("examples.lsgail:ls_gail", "ls_gail is a function, not a cairl_jax.methods.Method")]:
        with pytest.raises(SystemExit) as exc:
            run.main(["--algo", algo, "--out", str(tmp_path / "bad")])
        assert exc.value.code == 2 and message in capsys.readouterr().err, algo
    assert not (tmp_path / "bad").exists()


def test_a_method_with_a_wrong_shape_or_a_nonfinite_loss_is_refused_at_set_up(tmp_path, capsys, monkeypatch):
    """Checked at set-up (by shapes, then one update of random data): exit 2 naming the method and
    what it gave, nothing written."""
    (tmp_path / "bad_methods.py").write_text(
        "import jax.numpy as jnp\n"
        "from cairl_jax.estimators import discriminator, disc_optimizer, gail_discriminator\n"
        "from cairl_jax.methods import METHODS, Method\n"
        "G = METHODS['gail']\n"
        "def reshaped(f):\n"
        "    def factory(c, hp):\n"
        "        e = G.estimator(c, hp)\n"
        "        return e._replace(reward=lambda s, b: f(e.reward(s, b)))\n"
        "    return factory\n"
        "WIDE = Method(reshaped(lambda r: r[:, None]), G.regulariser)\n"
        "SCALAR = Method(reshaped(lambda r: r.mean()), G.regulariser)\n"
        "NOT_AN_ESTIMATOR = Method(lambda c, hp: {}, G.regulariser)\n"
        "def nan_gail(c, hp):\n"
        "    log_of_negative = lambda le, lp, *weights: jnp.log(-1.0 - jnp.mean(le ** 2))\n"
        "    parts = gail_discriminator(gp_coef=hp.gp_coef, hidden=c.hidden)._replace(data_loss=log_of_negative)\n"
        "    return discriminator(parts, disc_optimizer(hp.disc_lr), num_steps=2, minibatch_size=8)\n"
        "NAN_LOSS = Method(nan_gail, G.regulariser)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for name, message in [("WIDE", "its reward for a batch of 8 transitions is float32[8, 1]; it must be float [8]"),
                          ("SCALAR", "its reward for a batch of 8 transitions is float32[]"),
                          ("NOT_AN_ESTIMATOR", "its estimator factory returned a dict, not a cairl_jax.estimators.RewardEstimator"),
                          ("NAN_LOSS", "one update on a batch of 8 random transitions gives non-finite metrics {'loss': nan")]:
        with pytest.raises(SystemExit) as exc:
            run.main(["--algo", f"bad_methods:{name}", "--out", str(tmp_path / "runs")])
        assert exc.value.code == 2 and f"method 'bad_methods:{name}': {message}" in capsys.readouterr().err, name
    assert not (tmp_path / "runs").exists()
    from experiments import sweep

    with pytest.raises(SystemExit) as exc:
        sweep.parse(["--env", "multigoal", "--algo", "gail,bad_methods:WIDE"])
    assert exc.value.code == 2 and "--algo: method 'bad_methods:WIDE': its reward" in capsys.readouterr().err


def test_out_that_is_a_file_or_below_one_exits_2_naming_it(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    for out, message in [(afile, f"--out: {afile} exists and is not a directory"),
                         (afile / "runs", f"--out: cannot create or write {afile / 'runs'}"),
                         # a folder that cannot be made although its parent's mode bits let root write
                         ("/proc/x", "--out: cannot create or write /proc/x (/proc is not a writable directory)")]:
        with pytest.raises(SystemExit) as exc:
            run.main(["--out", str(out)])
        assert exc.value.code == 2 and message in capsys.readouterr().err
    assert os.listdir(tmp_path) == ["afile"]


def test_first_ctrl_c_while_making_demos_or_compiling_stops_at_once(tmp_path, capsys, monkeypatch):
    """Python runs signal handlers only in the main thread, between bytecodes: a compilation of
    minutes (here: demos that never come) must not hold the first Ctrl-C until it ends."""
    import signal
    import threading

    release, finished = threading.Event(), threading.Event()

    def stuck_demos(args):  # runs once the handlers are installed: the Ctrl-C comes while it works
        time.sleep(1.3)  # long enough for the phase's status line
        os.kill(os.getpid(), signal.SIGINT)
        release.wait(120)
        finished.set()
        raise RuntimeError("released")

    monkeypatch.setattr(run, "_make_expert", stuck_demos)
    try:
        code = run.main(["--out", str(tmp_path), "--name", "x"])
    finally:
        release.set()
    assert code == 130 and not finished.is_set()  # returned while the work was still in progress
    err = capsys.readouterr().err
    assert "SIGINT: stopping now" in err and "nothing was kept" in err
    assert "making or loading the demos: 1 s" in err  # a long phase says what it is doing
    assert os.listdir(tmp_path) == []


def test_help_documents_every_flag(capsys):
    with pytest.raises(SystemExit) as exc:
        run.main(["--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    for action in run.build_parser()._actions:
        for opt in action.option_strings:
            assert opt in text
        assert action.help, action.option_strings


def test_tiny_run_writes_outputs_and_refuses_to_overwrite(tmp_path, capsys):
    argv = ["--env", "multigoal", "--algo", "cairl", "--seeds", "2", "--iterations", "2", "--num-envs", "8",
            "--unroll-length", "8", "--demos", "20", "--eval-episodes", "10", "--chunk", "1", "--value-clip",
            "--out", str(tmp_path), "--name", "tiny"]
    assert run.main(argv) == 0
    out = tmp_path / "tiny"
    for name in ["config.json", "metrics.jsonl", "metrics.csv", "eval.json", "report.md", "trajectories.png",
                 "reward.png", "learning_curves.png"]:
        assert (out / name).is_file(), name
    assert sorted(os.listdir(tmp_path)) == ["tiny"]  # no .partial left behind
    rows = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert len(rows) == 2 * 2 and {r["seed"] for r in rows} == {0, 1}
    ev = json.loads((out / "eval.json").read_text())
    assert ev["summary"]["episodes"] == 20 and len(ev["per_seed"]) == 2
    report = (out / "report.md").read_text()
    assert "Options: --value-clip." in report  # the flags that differ from the defaults, as typed
    assert "each seed's policy: policy_seed<i>.npz; each seed's learned reward: reward_seed<i>.npz" in report
    assert "Figures: learning_curves.png, trajectories.png (evaluation paths), reward.png" in report
    shares = ev["summary"]["seed_goal_shares"]
    assert "by seed: " + "; ".join(" / ".join(f"{g:.2f}" for g in seed) for seed in shares) + "." in report
    with pytest.raises(SystemExit) as exc:
        run.main(argv)
    assert exc.value.code == 2
    assert "--overwrite" in capsys.readouterr().err


def test_missing_shipped_expert_says_how_to_train_one(tmp_path, capsys, monkeypatch):

    monkeypatch.setattr(experts, "EXPERTS_DIR", str(tmp_path / "no_experts"))
    with pytest.raises(SystemExit) as exc:
        run.main(["--env", "slope_hopper", "--out", str(tmp_path / "runs")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "hopper.npz: no expert policy for 'hopper'" in err and "experts/README.md says how" in err
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("content, message", [(None, "no such demo file"), ("junk", "not a demo .npz file (a text file"),
                                              ("multigoal", "field 'obs' has width 2, but the env's observation size is 11")])
def test_bad_demos_file_exits_2_naming_it_and_writes_nothing(content, message, tmp_path, capsys):
    import jax

    from cairl_jax.demos import collect_multigoal_demos, save_demos

    path = tmp_path / "demos.npz"
    if content == "junk":
        path.write_text("junk")
    elif content == "multigoal":
        save_demos(path, collect_multigoal_demos("multigoal", jax.random.PRNGKey(0), 3))
    with pytest.raises(SystemExit) as exc:
        run.main(["--env", "hopper", "--demos-file", str(path), "--out", str(tmp_path / "runs")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--demos-file" in err and str(path) in err and message in err
    assert not (tmp_path / "runs").exists()


def test_tiny_slope_hopper_run_from_the_shipped_expert_writes_its_outputs(tmp_path):
    """The headline command with a tiny budget on CPU: demos generated from experts/hopper.npz; with
    --eval-every, the mean-action evaluations during training and the last quarter's score."""
    argv = ["--env", "slope_hopper", "--iterations", "4", "--num-envs", "8", "--unroll-length", "8", "--demos", "3",
            "--eval-episodes", "2", "--chunk", "1", "--eval-every", "2", "--out", str(tmp_path), "--name", "sh"]
    assert run.main(argv) == 0
    out = tmp_path / "sh"
    for name in ["config.json", "metrics.jsonl", "metrics.csv", "eval.json", "report.md", "learning_curves.png",
                 "policy.png"]:
        assert (out / name).is_file(), name
    assert os.listdir(out / "checkpoints")
    ev = json.loads((out / "eval.json").read_text())
    assert ev["expert"]["env"] == "hopper" and ev["expert"]["episodes"] == 3
    assert ev["summary"]["episodes"] == 2 and ev["summary"]["return_mean"] == pytest.approx(
        ev["per_seed"][0]["return_mean"])
    report = (out / "report.md").read_text()
    assert "| cairl_softplus (slope_hopper) |" in report  # the MuJoCo default
    # a transfer task is measured against the source expert acting unadapted in it, not the demos' return
    u = ev["unadapted_expert"]
    assert u["env"] == "slope_hopper" and u["episodes"] == 2 and u["actions"] == "mean"
    assert "| hopper expert, unadapted (slope_hopper) |" in report and "normalised by the expert" not in report
    for name in ("policy.npz", "reward.npz"):  # what was learned, loadable without the run's internals
        assert (out / name).is_file(), name
    # the demos: the expert's mean actions by default, falls dropped, and what they hold is reported
    demos = ev["expert"]["demos"]
    assert demos["demo_actions"] == "mean" and demos["falls_kept"] is False and demos["falls"] == 0
    assert "the expert acting with mean actions" in report and "0 of 3 ending in a fall" in report
    assert "Physics: fast." in report and ev["env_params"] == {"physics": "fast"}
    assert json.loads((out / "config.json").read_text())["config"]["env_params"] == [["physics", "fast"]]
    assert "policy.png (frames" in report and "policy.gif" not in report  # names only the figures written
    evals = [json.loads(line) for line in (out / "evals.jsonl").read_text().splitlines()]
    assert [(r["iteration"], r["seed"]) for r in evals] == [(2, 0), (4, 0)]
    q, rows = ev["last_quarter"], [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert q["from_iteration"] == 4 and q["evaluations"] == 1 and q["eval_return_min"] == evals[1]["return_mean"]
    last = [r["episode_return"] for r in rows if r["iteration"] == 4 and r["episode_return"] is not None]
    assert q["train_return_per_seed"] == ([pytest.approx(last[0])] if last else [None])
    assert q["eval_normalized_min"] == pytest.approx(evals[1]["return_mean"] / ev["expert"]["reference_return"])
    assert "last quarter (iterations 4+)" in report
    assert "the policy: policy.npz; the learned reward: reward.npz" in report and "_seed<i>" not in report  # one seed


def test_help_lists_every_registered_task_with_params(capsys):
    import envs_mjx

    with pytest.raises(SystemExit):
        run.main(["--help"])
    text = capsys.readouterr().out
    for name in envs_mjx.ENV_NAMES:
        assert name in text
    assert "theta=5.0" in text and "k=0.5" in text


def test_resume_of_missing_or_corrupt_run_dir_fails_naming_the_file(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        run.main(["--resume", str(tmp_path / "missing")])
    assert exc.value.code == 2 and "is not a run directory" in capsys.readouterr().err
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "config.json").write_text("{")
    with pytest.raises(SystemExit) as exc:
        run.main(["--resume", str(bad)])
    assert exc.value.code == 2
    assert f"cannot read {bad / 'config.json'}" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [(["--envs", "hopper"], "--envs: unknown ['hopper']"),
                                           (["--algos", "nope"], "--algos: unknown ['nope']"),
                                           (["--seeds", "0"], "--seeds must be >= 1"),
                                           (["--seed", "-1"], "--seed must be >= 0"),
                                           (["--demo-action-bound", "2"], "--demo-action-bound must be in (0, 1]"),
                                           (["--activation-coef", "-0.1"], "--activation-coef must be >= 0")])
def test_transfer_command_bad_flags(argv, message, tmp_path, capsys):
    from experiments import transfer

    with pytest.raises(SystemExit) as exc:
        transfer.main(argv + ["--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out")])
    assert exc.value.code == 2 and message in capsys.readouterr().err
    assert os.listdir(tmp_path) == []


def test_demo_action_bound_defaults_per_task_and_is_recorded(tmp_path):
    args, *_ = run.parse(["--env", "slope_hopper", "--out", str(tmp_path)])
    assert args.demo_action_bound == 0.97  # MuJoCo experts act at the tanh bounds
    args, *_ = run.parse(["--env", "multigoal", "--out", str(tmp_path)])
    assert args.demo_action_bound == 1.0
    args, *_ = run.parse(["--env", "hopper", "--demo-action-bound", "1", "--out", str(tmp_path)])
    assert args.demo_action_bound == 1.0
    assert "demo_action_bound" in run.RUN_ARGS


def test_a_run_name_in_use_is_refused_and_nothing_is_deleted(tmp_path, capsys):
    """An interrupted run's folder is not replaced by a new run of its name (unless --overwrite); a
    folder that a live run holds (its lock) is refused even then, and cannot be resumed twice; a stale
    lock (its process gone) does not stop anyone."""
    import subprocess

    from cairl_jax.rundir import LOCK, RunDirectory, RunInUse

    partial = tmp_path / ".r.partial"
    partial.mkdir()
    (partial / "metrics.jsonl").write_text("kept\n")
    base = ["--env", "multigoal", "--out", str(tmp_path), "--name", "r"]

    def refused(argv, message):
        with pytest.raises(SystemExit) as e:
            run.parse(argv)
        assert e.value.code == 2 and message in capsys.readouterr().err

    refused(base, f"an interrupted run of this name is in {partial}; resume it with `python -m experiments.run --resume {partial}`")
    live = subprocess.Popen(["sleep", "60"])
    try:
        (partial / LOCK).write_text(str(live.pid))
        refused(base + ["--overwrite"], f"{partial} is in use by process {live.pid}")
        refused(["--resume", str(partial)], f"{partial} is in use by process {live.pid}")
        with pytest.raises(RunInUse):
            RunDirectory(str(tmp_path / "r"))
    finally:
        live.kill()
        live.wait()
    assert (partial / "metrics.jsonl").read_text() == "kept\n"  # nothing deleted
    run.parse(base + ["--overwrite"])  # the lock's process is gone: a stale lock
    with RunDirectory(str(tmp_path / "r")) as rd:  # replaces the folder, as --overwrite asked
        assert (partial / LOCK).read_text() == str(os.getpid()) and not (partial / "metrics.jsonl").exists()
        rd.finish()
    assert sorted(os.listdir(tmp_path)) == ["r"] and os.listdir(tmp_path / "r") == []


def test_training_shape_defaults_per_task_are_what_help_says_and_reach_the_config(tmp_path, monkeypatch):
    """--iterations, --num-envs, --unroll-length and the update's shape (PPO epochs x minibatches, the
    discriminators' steps, minibatch and rollouts): each task's default from ENV_DEFAULTS, printed by
    --help, in the Config and in config.json's args (so a resume keeps them when a default changes);
    a flag overrides it; runs made before these flags existed resume with the shape they had."""
    import functools

    from cairl_jax import train
    from experiments import common

    # the method checks' trial update compiles per task; they are tested on their own
    monkeypatch.setattr(train, "check_method", functools.partial(train.check_method, run=False))
    fields = ("iterations", "num_envs", "unroll_length", *tasks.UPDATE_SHAPE)
    helps = {a.dest: a.help for a in run.build_parser()._actions}
    for field in fields:
        assert "per task, " + common.task_default_text(field) in helps[field], field
    for env in tasks.ENV_DEFAULTS:
        args, config, _, _ = run.parse(["--env", env, "--out", str(tmp_path)])
        d = tasks.env_defaults(env)
        assert {f: getattr(args, f) for f in fields} == {f: d[f] for f in fields}, env
        assert config.num_iterations == d["iterations"]
        assert {f: getattr(config, f) for f in fields[1:]} == {f: d[f] for f in fields[1:]}, env
    args, config, _, _ = run.parse(["--env", "hopper", "--ppo-epochs", "2", "--ppo-minibatches", "3", "--disc-steps", "4",
                                    "--disc-minibatch", "5", "--disc-rollouts", "2", "--out", str(tmp_path)])
    assert (config.ppo_epochs, config.ppo_minibatches, config.disc_steps, config.disc_minibatch,
            config.disc_rollouts) == (2, 3, 4, 5, 2)
    assert set(tasks.UPDATE_SHAPE) <= set(run.RUN_ARGS)
    assert {f: run.LEGACY_ARGS[f] for f in tasks.UPDATE_SHAPE[:4]} == dict(
        ppo_epochs=3, ppo_minibatches=5, disc_steps=15, disc_minibatch=512)


def test_activation_coef_defaults_per_task_and_reaches_hparams(tmp_path):
    """1e-4 on MuJoCo tasks (keeps the softplus r_theta alive), 0 on goal tasks (Table 2 as measured)."""
    args, _, hp, _ = run.parse(["--env", "slope_hopper", "--out", str(tmp_path)])
    assert args.activation_coef == hp.activation_coef == 1e-4
    args, _, hp, _ = run.parse(["--env", "multigoal", "--out", str(tmp_path)])
    assert args.activation_coef == hp.activation_coef == 0.0
    args, _, hp, _ = run.parse(["--env", "hopper", "--activation-coef", "0", "--out", str(tmp_path)])
    assert hp.activation_coef == 0.0
    assert "activation_coef" in run.RUN_ARGS and run.LEGACY_ARGS["activation_coef"] == 0.0


def test_a_methods_own_hparam_defaults_reach_its_run_and_a_flag_still_wins(tmp_path, capsys):
    """gail and fairl default to a gradient penalty of 1 (Method.hparams), the other methods to Table 3's
    1e-4, as --help says; --gp-coef overrides either; the value is recorded for a resume."""
    for algo, gp in (("gail", 1.0), ("fairl", 1.0), ("cairl_softplus", 1e-4), ("airl", 1e-4)):
        args, _, hp, _ = run.parse(["--env", "hopper", "--algo", algo, "--out", str(tmp_path)])
        assert args.gp_coef == hp.gp_coef == gp, algo
    _, _, hp, _ = run.parse(["--env", "hopper", "--algo", "gail", "--gp-coef", "1e-4", "--out", str(tmp_path)])
    assert hp.gp_coef == 1e-4 and "gp_coef" in run.RUN_ARGS
    assert methods.method_hparams(METHODS["gail"], HParams()).gp_coef == 1.0
    assert methods.method_hparams(METHODS["cairl"], HParams()) == HParams()
    with pytest.raises(SystemExit):
        run.main(["--help"])
    assert "gradient penalty eta (default 0.0001 (Table 3); 1: gail, fairl)" in " ".join(capsys.readouterr().out.split())


def test_mujoco_summary_closed_form():
    """The return/length/distance summary that experiments.run and experiments.sweep print for MuJoCo tasks."""
    import numpy as np


    ret = np.array([[1.0, 3.0], [5.0, 7.0]])  # [S=2, E=2]
    s = evaluation.mujoco_summary(ret, np.array([[10, 20], [30, 40]]), expert_return=8.0,
                              x_position=np.array([[0.5, 1.5], [2.5, 3.5]]))
    assert s["return_mean"] == 4.0 and s["return_std"] == pytest.approx(np.sqrt(5.0))
    assert s["return_seed_std"] == 2.0  # per-seed means 2 and 6
    assert (s["length_mean"], s["normalized_return"], s["episodes"]) == (25.0, 0.5, 4)
    assert (s["distance_mean"], s["distance_std"]) == (2.0, pytest.approx(np.sqrt(1.25)))
    assert "distance_mean" not in evaluation.mujoco_summary(ret, ret, 1.0)


def test_multigoal_summary_closed_form():
    """The goal-task summary of experiments.run / sweep / table2: goal shares always cover all four
    goals (E, W, N, S), also when no episode reached the later ones; -1 means no goal."""
    import numpy as np


    lengths = np.array([[4, 6, 8, 10], [2, 2, 2, 2]])
    goals = np.array([[0, 0, -1, 1], [-1, -1, -1, -1]])  # east index 0
    s = evaluation.multigoal_summary(lengths, goals)
    assert s["goal_shares"] == [0.25, 0.125, 0.0, 0.0]
    assert s["seed_goal_shares"] == [[0.5, 0.25, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]
    assert s["seed_episode_length_mean"] == [7.0, 2.0]
    assert (s["success"], s["right_ratio"], s["episodes"]) == (0.375, 0.25, 8)
    assert s["right_ratio_seed_std"] == 0.25  # per-seed right-side ratios 0.5 and 0
    assert s["episode_length_mean"] == 4.5 and s["episode_length_std"] == pytest.approx(np.std(lengths))
    with pytest.raises(ValueError, match="goal index 4"):
        evaluation.multigoal_summary(lengths, np.full((2, 4), 4))


def test_sweep_lanes_train_at_the_tasks_run_defaults_and_bad_sizes_exit_2(capsys):
    """A sweep lane uses experiments.run's per-task envs / unroll / iterations unless a flag overrides."""
    from experiments import sweep

    for env in ("crippled_ant", "multigoal_asym", "slope_walker2d"):
        args = sweep.parse(["--env", env])
        d = tasks.env_defaults(env)
        assert (args.num_envs, args.unroll_length, args.iterations) == (d["num_envs"], d["unroll_length"], d["iterations"])
    args = sweep.parse(["--env", "crippled_ant", "--num-envs", "64", "--unroll-length", "8", "--iterations", "3"])
    assert (args.num_envs, args.unroll_length, args.iterations) == (64, 8, 3)
    for flag in ("--num-envs", "--unroll-length", "--iterations", "--seeds"):
        with pytest.raises(SystemExit) as e:
            sweep.parse(["--env", "hopper", flag, "0"])
        assert e.value.code == 2 and flag in capsys.readouterr().err


def test_sweep_takes_a_users_method_as_run_does_and_refuses_bc_and_bad_names(capsys):
    """--algo package.module:name resolves to that Method for the sweep's lanes; bc (no reward, no PPO
    loop) and names that do not resolve exit 2 naming --algo."""
    from examples.lsgail import LS_GAIL
    from cairl_jax.methods import METHODS
    from experiments import sweep

    args = sweep.parse(["--env", "multigoal", "--algo", "gail, examples.lsgail:LS_GAIL"])
    assert args.algo == ["gail", "examples.lsgail:LS_GAIL"]
    assert args.methods["gail"] is METHODS["gail"] and args.methods["examples.lsgail:LS_GAIL"] is LS_GAIL
    for algo, says in (("bc", "learns no reward"), ("nosuch", "unknown"), ("examples.lsgail:NOPE", "has no 'NOPE'"),
                       ("no_such_module:X", "cannot import")):
        with pytest.raises(SystemExit) as e:
            sweep.parse(["--env", "multigoal", "--algo", algo])
        err = capsys.readouterr().err
        assert e.value.code == 2 and "--algo" in err and says in err, (algo, err)


def test_sweep_grid_over_theta_or_k_is_validated_and_becomes_task_param_lanes(capsys):
    """--grid theta=... (slope tasks) / k=... (crippled_ant) vary HParams.task_param per lane; a task
    without that parameter, a value the task rejects, or --theta beside the grid exit 2 naming it."""
    import numpy as np

    from experiments import sweep

    args = sweep.parse(["--env", "slope_hopper", "--grid", "theta=1,7.5,15", "--seeds", "2"])
    assert (args.field, args.label, args.values) == ("task_param", "theta", [1.0, 7.5, 15.0])
    hp, axes, keys = sweep._lanes(args)
    np.testing.assert_array_equal(hp.task_param, [1, 1, 7.5, 7.5, 15, 15])
    assert axes.task_param == 0 and axes.alpha is None
    assert sweep.parse(["--env", "crippled_ant", "--grid", "k=0.25,1"]).field == "task_param"
    for argv, message in [(["--env", "hopper", "--grid", "theta=3"], "hopper has no task parameter 'theta'"),
                          (["--env", "slope_hopper", "--grid", "theta=30"], "--grid theta=30: theta must be in [1, 15]"),
                          (["--env", "crippled_ant", "--grid", "k=0.3"], "--grid k=0.3: k must be one of"),
                          (["--env", "slope_hopper", "--grid", "theta=3", "--theta", "4"], "exclude each other"),
                          (["--env", "hopper", "--grid", "task_param=3"], "--grid: unknown field 'task_param'")]:
        with pytest.raises(SystemExit) as e:
            sweep.parse(argv)
        assert e.value.code == 2 and message in capsys.readouterr().err, argv


def test_env_param_and_ppo_flags_reach_the_config_or_exit_2_naming_the_item(capsys):
    """--env-param NAME=VALUE is typed like the task parameter's default and lands in the env params;
    the PPO / target flags land in the Config fields; bad items exit 2 naming what is wrong."""
    from experiments import run, sweep, table2

    args = sweep.parse(["--env", "multigoal_asym", "--env-param", "walls=false", "--env-param", "goal_radius=2",
                        "--env-param", "episode_length=100", "--advantage-norm", "minibatch", "--value-clip",
                        "--target-potential", "step"])
    assert args.task_params == {"walls": False, "goal_radius": 2.0, "episode_length": 100}
    assert (args.advantage_norm, args.value_clip, args.target_potential) == ("minibatch", True, "step")
    _, config, _, _ = run.parse(["--env", "multigoal", "--env-param", "goal_radius=1.5", "--value-clip"])
    assert dict(config.env_params) == {"goal_radius": 1.5} and config.value_clip and config.advantage_norm == "batch"
    assert config.obs_norm == "policy"
    assert run.parse(["--env", "multigoal", "--obs-norm", "pooled"])[1].obs_norm == "pooled"
    assert (config.reward_norm, config.policy_std) == ("none", "state")
    parsed = run.parse(["--env", "hopper", "--reward-norm", "return", "--policy-std", "param"])[1]
    assert (parsed.reward_norm, parsed.policy_std) == ("return", "param")
    assert config.ppo_target_kl == 0.0 and run.parse(["--env", "hopper", "--ppo-target-kl", "0.02"])[1].ppo_target_kl == 0.02
    with pytest.raises(SystemExit) as e:
        run.parse(["--env", "hopper", "--ppo-target-kl", "-0.01"])
    assert e.value.code == 2 and "--ppo-target-kl: must be >= 0" in capsys.readouterr().err
    assert config.bc_warm_start == 0 and run.parse(["--env", "multigoal", "--bc-warm-start", "50"])[1].bc_warm_start == 50
    from experiments import common
    changed = run.parse(["--env", "multigoal", "--obs-norm", "pooled", "--value-clip", "--advantage-norm", "batch"])[0]
    assert common.changed_training_flags(changed) == ["--value-clip", "--obs-norm pooled"]  # in --help's order
    assert table2.parse(["--env-param", "walls=0"]).task_params == {"walls": False}
    for item, needle in [("walls=maybe", "walls"), ("radius=2", "goal_radius"), ("episode_length=0", "> 0"),
                         ("goal_radius=inf", "goal_radius"), ("goal_radius", "NAME=VALUE")]:
        with pytest.raises(SystemExit) as e:
            sweep.parse(["--env", "multigoal", "--env-param", item])
        assert e.value.code == 2 and needle in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        run.parse(["--env", "hopper", "--env-param", "physics=standard"])
    assert e.value.code == 2 and "--physics" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        table2.parse(["--advantage-norm", "epoch"])
    assert e.value.code == 2 and "--advantage-norm" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        sweep.parse(["--env", "multigoal", "--bc-warm-start", "-5"])
    assert e.value.code == 2 and "--bc-warm-start: must be >= 0" in capsys.readouterr().err
    # the transfer tasks' parameters have flags of their own, checked against the task's ranges
    assert run.parse(["--env", "slope_hopper", "--theta", "10"])[1].env_params == (("physics", "fast"), ("theta", 10.0))
    for argv, needle in [(["--env", "slope_hopper", "--theta", "20"], "--theta: theta must be in [1, 15]"),
                         (["--env", "crippled_ant", "--k", "0.3"], "--k: k must be one of"),
                         (["--env", "hopper", "--theta", "5"], "--theta: hopper has no parameter 'theta'")]:
        with pytest.raises(SystemExit) as e:
            run.parse(argv)
        assert e.value.code == 2 and needle in capsys.readouterr().err, argv


def test_table2_counts_committed_seeds_with_wilson_intervals():
    np.testing.assert_allclose(evaluation.wilson_interval(0, 64), (0.0, 0.0566), atol=1e-4)
    np.testing.assert_allclose(evaluation.wilson_interval(32, 64), (0.381, 0.619), atol=1e-3)
    lo, hi = evaluation.wilson_interval(64, 64)
    assert hi == 1.0 and 0.94 < lo < 0.95
    shares = [[1.0, 0, 0, 0], [0, 0.97, 0, 0.03], [0.5, 0.5, 0, 0], [0, 0, 0, 1.0], [0.99, 0, 0, 0]]
    assert evaluation.commitment_counts(shares) == {"E": 2, "W": 1, "N": 0, "S": 1, "split": 1}


def test_table2_trains_ppo_on_the_closed_form_optimum_from_a_given_seed(tmp_path):
    """The PPO+r* row trains (PPO on r* in the env) and reports its seeds' commitments; --seed is recorded."""
    from experiments import table2

    argv = ["--methods", "PPO+r*", "--seeds", "2", "--seed", "7", "--iterations", "2", "--num-envs", "4",
            "--unroll-length", "8", "--ppo-epochs", "1", "--ppo-minibatches", "2", "--eval-episodes", "2",
            "--env-param", "episode_length=20", "--out", str(tmp_path), "--tag", "t"]
    assert table2.main(argv) == 0
    got = json.loads((tmp_path / "table2_t.json").read_text())
    assert got["meta"]["seed"] == 7 and len(got["rows"]["PPO+r*"]["seed_goal_shares"]) == 2
    md = (tmp_path / "table2_t.md").read_text()
    assert "| PPO+r* | 2 |" in md and "Wilson" in md


def test_table2_names_the_goal_each_seed_commits_to():
    assert evaluation.committed([0.0, 0.97, 0.0, 0.01]) == "W" and evaluation.committed([0.5, 0.5, 0, 0]) is None
    assert evaluation.seed_label([0, 0, 0, 1.0]) == "S" and evaluation.seed_label([0.5, 0.25, 0, 0]) == "0.50/0.25/0.00/0.00"


def test_sweep_in_chunks_equals_one_chunk_and_shows_progress(tmp_path, capsys):
    """The sweep trains in jitted chunks for its progress line; the trainer's state carries its keys,
    so the chunking does not change the result."""
    import json

    from experiments import sweep

    flags = ["--env", "multigoal", "--seeds", "1", "--grid", "alpha=0.5,1", "--iterations", "2", "--num-envs", "4",
             "--unroll-length", "4", "--eval-episodes", "2"]
    results = []
    for chunk in ("1", "2"):
        assert sweep.main(flags + ["--chunk", chunk, "--json", str(tmp_path / f"c{chunk}.json"), "--out", str(tmp_path),
                                   "--name", f"c{chunk}"]) == 0
        r = json.loads((tmp_path / f"c{chunk}.json").read_text())["results"]["cairl"]
        r.pop("wall_s_incl_compile")
        results.append(r)
        captured = capsys.readouterr()
        assert "2/2 it" in captured.err and "multigoal/cairl 2 lanes" in captured.err
        assert len(r["rows"][0]["seed_goal_shares"]) == 1 and "by seed" in captured.out
    assert results[0] == results[1]


def test_imitation_runs_are_normalised_by_the_experts_own_return_not_the_demos():
    """eval.json's normalised return: over the shipped expert's mean-action return in our env (its
    evaluation file), with the demos' return beside it; a transfer task keeps the demos' (its own table)."""
    import argparse

    import jax
    import numpy as np

    from cairl_jax import report
    from cairl_jax.demos import collect_multigoal_demos
    from experiments import common, run

    demos = collect_multigoal_demos("multigoal", jax.random.PRNGKey(0), 4)  # any demos: their return is not the scale
    ev = {"return": np.full((2, 3), 1000.0), "length": np.full((2, 3), 100.0)}
    ref, where = common.expert_reference_return("hopper", "fast")
    reference = run._reference(argparse.Namespace(env="hopper", physics="fast"))
    result = report.mujoco_results(ev, demos, 1.0, reference)
    assert result["expert"]["reference_return"] == ref and "mean actions" in result["expert"]["reference"]
    assert result["summary"]["normalized_return"] == pytest.approx(1000.0 / ref)
    transfer = report.mujoco_results(ev, demos, 1.0, run._reference(argparse.Namespace(env="slope_hopper",
                                                                                     physics="fast")))
    assert transfer["expert"]["reference"] == "the demos' mean return"


def test_multigoal_ant_results_and_plot_say_which_goals_were_reached(tmp_path):
    """eval.json's goal shares (pooled and by seed) and trajectories.png for the robot's goals, from
    evaluation arrays of known outcome (no training: the Ant's train step is a GPU-sized compile)."""
    import argparse

    import numpy as np

    import envs_mjx
    from cairl_jax.config import Config
    from cairl_jax import plots, report
    from tests.test_experts import _goal_demos

    goal_index = np.array([[0, 0, 1, -1], [2, 3, 3, 3]], np.float32)  # [S, E]: seed 1 mostly south
    ev = {"return": np.full((2, 4), 500.0), "length": np.full((2, 4), 150.0), "goal_index": goal_index,
          "x_position": np.zeros((2, 4))}
    demos = _goal_demos([0, 1, 2, 3], "experts")
    args = argparse.Namespace(env="multigoal_ant", physics="fast")
    # straight paths from the start to these ends, [S, E] x (x, y): within 5 m of E, E, W, none; N, S, S, none
    ends = np.array([[[30, 0], [27, 0], [-30, 0], [0, 0]], [[0, 30], [0, -30], [0, -30], [0, -20]]], np.float32)
    ev["positions"] = np.linspace(0.0, 1.0, 31)[None, :, None, None] * ends[:, None]  # [S, L+1, E, 2]
    near = report.near_goals(ev, Config(env="multigoal_ant"))
    assert near == {"near_radius": 5.0, "near_shares": [0.25, 0.125, 0.125, 0.25],
                    "seed_near_shares": [[0.5, 0.25, 0.0, 0.0], [0.0, 0.0, 0.25, 0.5]]}
    assert report.near_goals({"return": ev["return"]}, Config(env="multigoal_ant")) == {}
    result = report.mujoco_results(ev, demos, 1.0, run._reference(args), near)
    goals = result["summary"]["goals"]
    assert goals["goal_shares"] == [0.25, 0.125, 0.125, 0.375] and goals["success"] == 0.875
    assert goals["seed_goal_shares"] == [[0.5, 0.25, 0.0, 0.0], [0.0, 0.0, 0.25, 0.75]]
    assert result["expert"]["goals"]["goal_shares"] == [0.25] * 4
    table = "\n".join(report.goal_lines(result["summary"], result["expert"]))
    assert "| learner | 0.25 / 0.12 / 0.12 / 0.38 | 0.50 / 0.25 / 0.00 / 0.00; 0.00 / 0.00 / 0.25 / 0.75 |" in table
    assert ("| learner, paths within 5 of a goal | 0.25 / 0.12 / 0.12 / 0.25 | 0.50 / 0.25 / 0.00 / 0.00; "
            "0.00 / 0.00 / 0.25 / 0.50 |") in table
    assert report.goal_lines({}, {}) == []
    env = envs_mjx.make("multigoal_ant")
    t = np.linspace(0.0, 1.0, 31)[:, None]
    paths = np.stack([t * np.array([30.0, 0.0]), t * np.array([0.0, -30.0])], axis=1)  # [L+1, E, 2]
    out = tmp_path / "trajectories.png"
    plots.trajectories(env, paths, np.array([30, 20]), str(out), "two paths")
    assert out.stat().st_size > 10_000


def test_every_output_path_that_cannot_be_written_is_refused_before_any_work(tmp_path, capsys):
    """expert --out/--runs, demos --out, zeroshot --out, traces --json, sweep --json, evaluate --out: a
    path below a file, or in /proc, cannot be made: exit 2 naming the flag, before any demos, training
    or evaluation."""
    from experiments import demos, evaluate, expert, sweep, traces, zeroshot

    afile = tmp_path / "afile"
    afile.write_text("x")
    below = afile / "x"
    cases = [(expert.parse, ["--env", "hopper", "--out", str(below / "e.npz")], "--out: cannot write"),
             (expert.parse, ["--env", "hopper", "--out", str(tmp_path / "e.npz"), "--runs", str(below)],
              "--runs: cannot create or write"),
             (demos.main, ["--env", "multigoal", "--n", "2", "--out", str(below / "d.npz")], "--out: cannot write"),
             (zeroshot.parse, ["--out", str(below)], "--out: cannot create or write"),
             (traces.main, [str(tmp_path), "--json", str(below / "s.json")], "--json: cannot write"),
             (sweep.parse, ["--env", "multigoal", "--json", str(below / "s.json")], "--json: cannot write"),
             (evaluate.parse, [experts.expert_path("hopper"), "--out", str(below / "e.json")], "--out: cannot write"),
             (evaluate.parse, [experts.expert_path("hopper"), "--out", "/proc/e.json"], "--out: cannot write")]
    for command, argv, message in cases:
        with pytest.raises(SystemExit) as exc:
            command(argv)
        assert exc.value.code == 2 and message in capsys.readouterr().err, (command, argv)
    assert os.listdir(tmp_path) == ["afile"]


def test_a_command_stopped_by_a_signal_exits_130_or_143_without_a_traceback(capsys, monkeypatch):
    """`console.command_status`: SIGINT or SIGTERM while a command works in `interruptibly` (compiling,
    say), once or twice, ends it at once with 128 + the signal's number and one line naming it."""
    import signal
    import threading

    monkeypatch.setattr(console, "exit_status", lambda code: code)  # the worker below outlives the command
    release = threading.Event()
    found = signal.getsignal(signal.SIGINT)  # the default handler, or SIG_IGN in a shell's background job
    for signum, times, code in [(signal.SIGINT, 1, 130), (signal.SIGTERM, 1, 143), (signal.SIGINT, 2, 130)]:
        def main(argv, signum=signum, times=times):
            def work():
                for _ in range(times):
                    os.kill(os.getpid(), signum)
                release.wait(30)
            console.interruptibly(work, status="compiling")
            return 0

        assert console.command_status(main) == code
        err = capsys.readouterr().err
        assert f"{signal.Signals(signum).name}: stopped" in err and "Traceback" not in err
    release.set()
    assert signal.getsignal(signal.SIGINT) is found  # put back as it was


@pytest.mark.parametrize("command", ["run", "sweep", "table2", "table4", "transfer", "zeroshot", "evaluate",
                                     "reoptimize", "demos", "expert"])
def test_every_commands_help_documents_each_flag_and_its_default(command):
    """--help of each command: every flag has a help text, and every flag that takes a value with a
    default says what the default is (flags without one say what giving them adds)."""
    import importlib

    parser = importlib.import_module(f"experiments.{command}").build_parser()
    text = parser.format_help()
    for action in parser._actions:
        assert action.help, action.option_strings
        assert all(opt in text for opt in action.option_strings)
        takes_value = action.option_strings and action.nargs != 0 and not action.required
        if takes_value and action.default is not None and action.dest != "help":
            assert "default" in action.help, (command, action.option_strings, action.help)


def test_a_real_ctrl_c_while_a_sweep_compiles_or_trains_exits_130_not_an_abort(tmp_path):
    """`python -m experiments.sweep` sent SIGINT once its train step compiles or trains: exit 130 and
    one line, not XLA's abort (134) as the interpreter finalises under the work still running."""
    import signal
    import subprocess
    import sys
    import threading
    import time

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    argv = [sys.executable, "-m", "experiments.sweep", "--env", "multigoal", "--iterations", "100000",
            "--num-envs", "8", "--unroll-length", "8", "--seeds", "1", "--out", str(tmp_path)]
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(argv, cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err = []
    reader = threading.Thread(target=lambda: err.extend(iter(lambda: proc.stderr.read(1), "")), daemon=True)
    reader.start()
    try:
        deadline = time.time() + 180
        while not any(s in "".join(err) for s in ("compiling the train step", "/100000 it")):
            assert proc.poll() is None and time.time() < deadline, "".join(err)
            time.sleep(0.2)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(5)
    text = "".join(err)
    assert proc.returncode == 130, text
    assert "SIGINT: stopped" in text and "Traceback" not in text and "terminate called" not in text


def test_a_resumed_run_keeps_the_evaluation_mode_it_was_made_with(tmp_path):
    """config.json's eval_actions, else eval.json's, else "sample": runs made before the mode was recorded
    sampled their actions, and a resume must not mix mean-action evaluations into their evals.jsonl."""
    assert run._saved_eval_actions(str(tmp_path), {"eval_actions": "mean"}) == "mean"
    assert run._saved_eval_actions(str(tmp_path), {}) == "sample"
    (tmp_path / "eval.json").write_text(json.dumps({"eval_actions": "mean"}))
    assert run._saved_eval_actions(str(tmp_path), {}) == "mean"
    args = run.parse(["--env", "hopper"])[0]
    assert args.eval_actions == "mean" and run.parse(["--env", "multigoal"])[0].eval_actions == "sample"


def test_a_demos_grid_takes_whole_distinct_counts_and_excludes_demos_flags(tmp_path, capsys):
    """--grid demos=... is validated before anything is built: whole distinct numbers >= 1, not beside
    --demos or --demos-file, and not in a sweep (whose methods share one demo set); exit 2 naming it."""
    from experiments import sweep

    args, _, _, _ = run.parse(["--env", "hopper", "--grid", "demos=4,100", "--seeds", "2", "--out", str(tmp_path)])
    assert (args.grid_spec.values, args.lanes, args.demos) == ((4, 100), 4, 100)
    for argv, message in [(["--grid", "demos=4,4.5"], "distinct whole numbers >= 1"),
                          (["--grid", "demos=4,4"], "distinct whole numbers >= 1"),
                          (["--grid", "demos=0"], "distinct whole numbers >= 1"),
                          (["--grid", "demos=4,100", "--demos", "4"], "excludes --demos and --demos-file")]:
        with pytest.raises(SystemExit) as e:
            run.parse(["--env", "hopper", "--out", str(tmp_path)] + argv)
        assert e.value.code == 2 and message in capsys.readouterr().err, argv
    with pytest.raises(SystemExit) as e:
        sweep.parse(["--env", "hopper", "--grid", "demos=4,100"])
    assert e.value.code == 2 and "a sweep's methods share one demo set" in capsys.readouterr().err
