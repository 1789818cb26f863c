"""experiments.bench: `train` as a smoke run on CPU (one tiny row, and the JSON/markdown it writes);
`brax-ppo`'s flag checks and its JAX shim."""
import json

import pytest

from cairl_jax import tasks
from experiments import bench
from experiments.bench.train import _train_config


def test_bench_train_times_the_tasks_own_update_shape():
    """A task trains at its own PPO and discriminator shape (hopper: 10 x 8 PPO steps, three discriminator
    rollouts), not Config's 3 x 5 and one; bench train times that shape at its N and unroll length."""
    args = type("Args", (), {"unroll_length": 16, "iterations": 2, "value_gp_coef": None})()
    config = _train_config("hopper@standard", "cairl", 8, args)
    assert (config.ppo_epochs, config.ppo_minibatches, config.disc_rollouts) == (10, 8, 3)
    assert (config.env, config.num_envs, config.unroll_length, config.num_iterations) == ("hopper", 8, 16, 2)
    assert dict(config.env_params) == {"physics": "standard"}


def test_bench_train_quick_writes_json_and_markdown(tmp_path, capsys):
    """--quick's shape (N=8, cairl, unroll 4, 1 iteration) on the point task: the same machinery as on
    hopper (its default) for a fraction of the compile time (seven programs are compiled)."""
    out = tmp_path / "bench"
    assert bench.main(["train", "--quick", "--envs", "multigoal", "--stages", "--value-gp-coef", "0", "--trace", str(tmp_path / "trace"),
                       "--out", str(out) + ".json"]) == 0
    data = json.loads((tmp_path / "bench.json").read_text())
    (row,) = data["rows"]
    assert (row["env"], row["num_envs"], row["algo"], row["unroll_length"], row["iterations"]) == ("multigoal", 8, "cairl", 4, 1)
    for key in ["train_env_steps_per_s", "raw_env_steps_per_s", "ratio_to_raw", "compile_s", "wall_s", "first_call_s",
                "peak_bytes_in_use", "program_memory", "shard", "throughput_ratio_to_first_seeds"]:
        assert key in row, key
    assert row["train_env_steps_per_s"] > 0 and row["raw_env_steps_per_s"] > 0
    assert abs(row["ratio_to_raw"] - row["train_env_steps_per_s"] / row["raw_env_steps_per_s"]) < 1e-9
    assert row["env_steps_per_call"] == 8 * 4 * 1 and row["seeds"] == 1 and row["throughput_ratio_to_first_seeds"] == 1.0
    assert row["program_memory"]["total_bytes"] > 0  # XLA's account; the allocator's peak is None on CPU
    assert data["raw"][0]["env_steps_per_s"] == row["raw_env_steps_per_s"]
    # --trace: one more call under the profiler, in a directory per row.
    assert row["trace_dir"] == str(tmp_path / "trace" / "multigoal_8_cairl_s1")
    assert list((tmp_path / "trace" / "multigoal_8_cairl_s1").rglob("*.xplane.pb"))
    from experiments import traces

    (proc,) = traces.summarise(row["trace_dir"])["processes"].values()  # the CPU host
    assert set(traces.STAGES) <= set(proc["stages_ms"]) and min(proc["stages_ms"][s] for s in traces.STAGES) > 0
    assert proc["total_ms"] == pytest.approx(sum(proc["stages_ms"].values()))
    assert proc["stages_ms"].get("other", 0) < 0.5 * proc["total_ms"]  # most op time is traced to a stage
    # --stages: the acting stage alone, same env, N and number of steps as the raw figure.
    (acting,) = data["rollout"]
    assert (acting["env"], acting["num_envs"], acting["steps"]) == ("multigoal", 8, data["raw_steps"])
    assert acting["env_steps_per_s"] > 0
    # ... and each stage of the train step as its own program, for the one seed.
    (stages,) = data["stages"]
    assert (stages["env"], stages["num_envs"], stages["algo"]) == ("multigoal", 8, "cairl")
    assert min(stages["act_ms"], stages["update_reward_ms"], stages["update_policy_ms"]) > 0
    assert stages["sum_ms"] == pytest.approx(stages["act_ms"] + stages["update_reward_ms"] + stages["update_policy_ms"])
    meta = data["meta"]
    assert meta["value_gp_coef"] == 0.0 and "value_gp_coef: 0.0" in (tmp_path / "bench.md").read_text()
    for key in ["device", "jax", "mujoco", "date", "command", "devices_used"]:
        assert meta[key], key
    assert "--quick" in meta["command"]
    md = (tmp_path / "bench.md").read_text()
    assert row["update_shape"] == {k: tasks.env_defaults("multigoal")[k] for k in tasks.UPDATE_SHAPE}
    assert "| multigoal | 8 | cairl | 3 x 5, 1 | 1 |" in md and meta["device"] in md
    assert "Acting stage alone" in md and f"| multigoal | 8 | {acting['env_steps_per_s']:,.0f} |" in md
    assert f"| multigoal | 8 | cairl | {stages['act_ms']:.1f} | {stages['update_reward_ms']:.1f} |" in md
    assert "| multigoal | 8 | cairl |" in capsys.readouterr().out

    # Records of separate commands (e.g. one per env) join into one table.
    assert bench.main(["merge", str(tmp_path / "bench.json"), str(tmp_path / "bench.json"), "--out", str(tmp_path / "all")]) == 0
    merged = json.loads((tmp_path / "all.json").read_text())
    assert len(merged["rows"]) == 2 and len(merged["meta"]["commands"]) == 2 and len(merged["rollout"]) == 2
    assert len(merged["stages"]) == 2
    assert (tmp_path / "all.md").read_text().count("| multigoal | 8 | cairl | 3 x 5, 1 | 1 |") == 2  # the main table


def test_device_put_replicated_shim_stacks_one_copy_per_device():
    """brax.training's jax.device_put_replicated, where newer JAX removed it: what pmap expects."""
    import types

    import jax
    import numpy as np

    fake_jax = types.SimpleNamespace(tree_util=jax.tree_util, sharding=jax.sharding, device_put=jax.device_put)
    from experiments.bench.brax_ppo import _shim_device_put_replicated

    assert _shim_device_put_replicated(fake_jax) is True
    x = {"w": np.arange(3.0), "b": np.float32(2.0)}
    y = fake_jax.device_put_replicated(x, jax.devices())
    n = len(jax.devices())
    assert y["w"].shape == (n, 3) and y["b"].shape == (n,)
    np.testing.assert_array_equal(jax.pmap(lambda t: t["w"] * t["b"])(y), np.tile(np.arange(3.0) * 2, (n, 1)))
    assert _shim_device_put_replicated(fake_jax) is False  # present now: left alone


@pytest.mark.parametrize("argv, message", [
    (["--env", "nope"], "--env: unknown brax env 'nope'"),
    (["--num-envs", "0"], "must be >= 1"),
    (["--num-envs", "100", "--batch-size", "16", "--num-minibatches", "4"], "must be a multiple of --num-envs (100)"),
])
def test_brax_ppo_bad_flags_exit_2_before_training(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        bench.main(["brax-ppo", *argv])
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_trace_stages_come_from_op_metadata_called_computations_and_operands():
    from experiments import traces

    hlo = "\n".join([
        "%fused_computation.1 (p: f32[4]) -> f32[4] {",
        '  ROOT %mul.1 = f32[4]{0} multiply(%p, %p), metadata={op_name="jit(run)/while/body/update_policy/mul"}',
        "}",
        "ENTRY %main (a: f32[4]) -> f32[4] {",
        '  %add.1 = f32[4]{0} add(%a, %a), metadata={op_name="jit(run)/while/body/act/add"}',
        "  %fusion.1 = f32[4]{0} fusion(%add.1), kind=kLoop, calls=%fused_computation.1",
        "  %bitcast.1 = f32[4]{0} bitcast(%add.1)",
        '  ROOT %sub.1 = f32[4]{0} subtract(%bitcast.1, %a), metadata={op_name="jit(run)/reduce_sum"}',
        "}"])
    stage = traces.stage_of_ops(hlo)
    assert stage["add.1"] == "act" and stage["mul.1"] == "update_policy" and stage["sub.1"] == "other"
    assert stage["fusion.1"] == "update_policy"  # from the computation it calls
    assert stage["bitcast.1"] == "act"  # from its operand

    # self time: a parent's duration less its nested children on the same thread
    ev = lambda name, ts, dur, tid=1: {"ph": "X", "pid": 1, "tid": tid, "ts": ts, "dur": dur, "name": name,
                                       "args": {"hlo_op": name}}
    got = {e["name"]: us for e, us in traces.self_times([ev("while.1", 0, 100), ev("a", 10, 30), ev("b", 50, 20),
                                                          ev("c", 55, 5), ev("d", 0, 40, tid=2)])}
    assert got == {"while.1": 50, "a": 30, "b": 15, "c": 5, "d": 40}


def test_traces_cli_names_a_directory_without_a_trace(tmp_path, capsys):
    from experiments import traces

    with pytest.raises(SystemExit) as e:
        traces.main([str(tmp_path)])
    assert e.value.code == 2 and str(tmp_path) in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        traces.main([str(tmp_path), "--top", "0"])
    assert e.value.code == 2 and "--top" in capsys.readouterr().err


def test_trace_charges_command_buffer_kernels_to_the_instruction_they_name():
    """A kernel inside a CUDA graph carries the command buffer as hlo_op: a fusion's kernel is charged
    to the HLO instruction its name spells ('.' as '_'), a library kernel to its buffer under the
    stage holding most of that buffer's named kernel time."""
    from experiments import traces

    stage = {"gemm_fusion_dot.238": "act", "loop_pad_fusion.17": "update_policy", "cholesky.88": "act"}
    ev = lambda name, op, us: ({"name": name, "args": {"hlo_op": op}}, us)
    got = traces.charge([ev("gemm_fusion_dot_238", "command_buffer_1", 30.0),
                         ev("loop_pad_fusion_17", "command_buffer_1", 10.0),
                         ev("void potrf_cta_lower_batch<float>", "command_buffer_1", 5.0),
                         ev("void trsm_kernel", "command_buffer_2", 7.0),  # a buffer with no named kernel
                         ev("potrf", "cholesky.88", 4.0),  # outside any buffer: its own hlo_op
                         ev("x", "while.3", 1.0)], stage)
    assert got == [("gemm_fusion_dot.238", "act", 30.0), ("loop_pad_fusion.17", "update_policy", 10.0),
                   ("command_buffer_1", "act", 5.0), ("command_buffer_2", "other", 7.0),
                   ("cholesky.88", "act", 4.0), ("while.3", "other", 1.0)]
    assert traces.kernel_names({"a.1": "act", "a_1": "act", "b.2": "act"}) == {"b_2": "b.2"}  # ambiguous dropped
