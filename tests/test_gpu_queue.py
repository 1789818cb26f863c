"""The queue of owed GPU work: what is done is not run again, what stopped runs again, and the state
is a tracked file, so a fresh clone goes on where the last session left off."""
import json
import os
import shutil
import subprocess

import pytest

from experiments import gpu_queue


@pytest.fixture()
def queue_file(tmp_path):
    path = tmp_path / "queue.json"
    shutil.copy(gpu_queue.QUEUE_FILE, path)
    return str(path)


def test_the_shipped_queue_is_valid_and_tracked_by_git():
    items = gpu_queue.read()
    assert gpu_queue.next_item(items) is not None and all(i["command"] for i in items)
    root = os.path.dirname(os.path.dirname(os.path.abspath(gpu_queue.__file__)))
    tracked = subprocess.run(["git", "ls-files", "--error-unmatch", os.path.relpath(gpu_queue.QUEUE_FILE, root)],
                             cwd=root, capture_output=True)
    assert tracked.returncode == 0, "experiments/gpu/queue.json must be committed: its state is the queue's"


def test_done_is_not_run_again_and_stopped_or_no_machine_runs_again(queue_file, capsys):
    first = gpu_queue.next_item(gpu_queue.read(queue_file))
    for result in ("stopped", "no-machine"):
        assert gpu_queue.main(["--file", queue_file, "record", first["id"], result, "--card", "NVIDIA H100"]) == 0
        assert gpu_queue.next_item(gpu_queue.read(queue_file))["id"] == first["id"]
    assert gpu_queue.main(["--file", queue_file, "record", first["id"], "done", "--card", "NVIDIA H200",
                           "--date", "2026-12-24"]) == 0
    items = gpu_queue.read(queue_file)
    item = next(i for i in items if i["id"] == first["id"])
    assert item["state"] == "done" and [c["result"] for c in item["calls"]][-3:] == ["stopped", "no-machine", "done"]
    assert item["calls"][-1] == {"date": "2026-12-24", "result": "done", "card": "NVIDIA H200"}
    after = gpu_queue.next_item(items)
    assert after["id"] != first["id"] and after["state"] == "left"
    capsys.readouterr()
    assert gpu_queue.main(["--file", queue_file, "next"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(after["id"] + ":") and gpu_queue.device_command(after) in out
    assert gpu_queue.main(["--file", queue_file, "record", first["id"], "done"]) == 2  # done once
    assert "already done" in capsys.readouterr().err


def test_bad_records_and_files_exit_2_and_change_nothing(queue_file, tmp_path, capsys):
    before = open(queue_file).read()
    item = gpu_queue.next_item(gpu_queue.read(queue_file))["id"]
    assert gpu_queue.main(["--file", queue_file, "record", "no-such-item", "done"]) == 2
    assert "no-such-item" in capsys.readouterr().err
    assert gpu_queue.main(["--file", queue_file, "record", item, "blocked"]) == 2  # a reason is required
    assert "--note" in capsys.readouterr().err
    assert open(queue_file).read() == before
    assert gpu_queue.main(["--file", queue_file, "record", item, "blocked", "--note", "needs a flag"]) == 0
    assert gpu_queue.next_item(gpu_queue.read(queue_file))["id"] != item  # the queue goes on past it
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"items": [{"id": "a", "what": "", "command": "x", "state": "maybe", "calls": []}]}))
    assert gpu_queue.main(["--file", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.json" in err and "state 'maybe'" in err
    done = tmp_path / "done.json"
    done.write_text(json.dumps({"items": [{"id": "a", "what": "", "command": "x", "state": "done", "calls": []}]}))
    assert gpu_queue.main(["--file", str(done), "next"]) == 1


def test_the_gpu_scripts_name_only_modules_and_names_that_exist():
    """No test runs the GPU scripts here, and a renamed module breaks them only on the device: every
    `from M import N` and `python -m M` in experiments/gpu/*.sh must resolve."""
    import glob
    import importlib
    import re

    root = os.path.dirname(os.path.dirname(os.path.abspath(gpu_queue.__file__)))
    found = 0
    for path in glob.glob(os.path.join(root, "experiments", "gpu", "*.sh")):
        text = open(path).read()
        for module, names in re.findall(r"from ((?:cairl_jax|envs_mjx|experiments)[\w.]*) import ([\w, ]+)", text):
            mod = importlib.import_module(module)
            for name in (n.strip() for n in names.split(",")):
                # a submodule is an attribute of its package only once imported
                assert hasattr(mod, name) or importlib.util.find_spec(f"{module}.{name}") is not None, \
                    f"{path}: {module} has no {name}"
                found += 1
        for module in re.findall(r"python3? -m ((?:cairl_jax|envs_mjx|experiments)[\w.]*)", text):
            assert importlib.util.find_spec(module) is not None, f"{path}: no module {module}"
            found += 1
    assert found > 10  # the scripts were read


def test_a_calls_device_seconds_are_kept_and_summed_per_item_and_in_all(queue_file, capsys):
    item = gpu_queue.next_item(gpu_queue.read(queue_file))["id"]
    total = sum(c["wall_s"] for i in gpu_queue.read(queue_file) for c in i["calls"] if "wall_s" in c)
    for result, wall in (("stopped", 100.4), ("done", 250.2)):
        assert gpu_queue.main(["--file", queue_file, "record", item, result, "--wall-s", str(wall)]) == 0
    calls = next(i for i in gpu_queue.read(queue_file) if i["id"] == item)["calls"]
    assert [c["wall_s"] for c in calls[-2:]] == [100.4, 250.2]
    capsys.readouterr()
    assert gpu_queue.main(["--file", queue_file]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if f"`{item}`" in line)
    earlier = sum(c.get("wall_s", 0.0) for c in calls[:-2])
    assert row.split(" | ")[4] == f"{earlier + 350.6:.0f}"
    # the exact sum, not the table's rounded figure, which may round the other way once 350.6 is added
    printed = float(out.rsplit("Device seconds recorded: ", 1)[1].split()[0])
    assert abs(printed - (total + 350.6)) <= 0.5 + 1e-6
    assert gpu_queue.main(["--file", queue_file, "record", item, "done", "--wall-s", "-1"]) == 2
    assert "--wall-s" in capsys.readouterr().err
