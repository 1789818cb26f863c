"""experiments.bench train as a smoke run on CPU: one tiny row, and the JSON/markdown it writes."""
import json

from experiments import bench


def test_bench_train_quick_writes_json_and_markdown(tmp_path, capsys):
    out = tmp_path / "bench"
    assert bench.main(["train", "--quick", "--stages", "--out", str(out) + ".json"]) == 0
    data = json.loads((tmp_path / "bench.json").read_text())
    (row,) = data["rows"]
    assert (row["env"], row["num_envs"], row["algo"], row["unroll_length"], row["iterations"]) == ("hopper", 8, "cairl", 4, 1)
    for key in ["train_env_steps_per_s", "raw_env_steps_per_s", "ratio_to_raw", "compile_s", "wall_s", "first_call_s",
                "peak_bytes_in_use", "program_memory", "shard", "throughput_ratio_to_first_seeds"]:
        assert key in row, key
    assert row["train_env_steps_per_s"] > 0 and row["raw_env_steps_per_s"] > 0
    assert abs(row["ratio_to_raw"] - row["train_env_steps_per_s"] / row["raw_env_steps_per_s"]) < 1e-9
    assert row["env_steps_per_call"] == 8 * 4 * 1 and row["seeds"] == 1 and row["throughput_ratio_to_first_seeds"] == 1.0
    assert row["program_memory"]["total_bytes"] > 0  # XLA's account; the allocator's peak is None on CPU
    assert data["raw"][0]["env_steps_per_s"] == row["raw_env_steps_per_s"]
    # --stages: the acting stage alone, same env, N and number of steps as the raw figure.
    (acting,) = data["rollout"]
    assert (acting["env"], acting["num_envs"], acting["steps"]) == ("hopper", 8, data["raw_steps"])
    assert acting["env_steps_per_s"] > 0
    meta = data["meta"]
    for key in ["device", "jax", "mujoco", "date", "command", "devices_used"]:
        assert meta[key], key
    assert "--quick" in meta["command"]
    md = (tmp_path / "bench.md").read_text()
    assert "| hopper | 8 | cairl |" in md and meta["device"] in md
    assert "Acting stage alone" in md and f"| hopper | 8 | {acting['env_steps_per_s']:,.0f} |" in md
    assert "| hopper | 8 | cairl |" in capsys.readouterr().out

    # Records of separate commands (e.g. one per env) join into one table.
    assert bench.main(["merge", str(tmp_path / "bench.json"), str(tmp_path / "bench.json"), "--out", str(tmp_path / "all")]) == 0
    merged = json.loads((tmp_path / "all.json").read_text())
    assert len(merged["rows"]) == 2 and len(merged["meta"]["commands"]) == 2 and len(merged["rollout"]) == 2
    assert (tmp_path / "all.md").read_text().count("| hopper | 8 | cairl |") == 2
