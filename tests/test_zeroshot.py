"""experiments.zeroshot: the source expert, unadapted, in a transfer task."""
import json

import pytest

from experiments import zeroshot


@pytest.mark.parametrize("argv, flag", [(["--envs", "hopper"], "--envs"), (["--episodes", "0"], "--episodes"),
                                        (["--seed", "-1"], "--seed")])
def test_bad_flags_exit_2_naming_the_flag(argv, flag, capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        zeroshot.main(argv + ["--out", str(tmp_path / "o")])
    assert e.value.code == 2 and flag in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_expert_in_slope_hopper_is_scored_by_the_target_reward(tmp_path):
    """slope_hopper pays the x velocity alone, so an episode's return is its distance / dt (up to the
    reset's +-5e-3 start offset in x); hopper adds the healthy bonus, so there the return is larger."""
    import envs_mjx

    assert zeroshot.main(["--envs", "slope_hopper", "--episodes", "2", "--out", str(tmp_path), "--tag", "_t"]) == 0
    record = json.loads((tmp_path / "zeroshot_t.json").read_text())
    row = record["rows"]["slope_hopper"]
    source, target = row["source"], row["target"]
    assert (source["env"], target["env"], target["episodes"]) == ("hopper", "slope_hopper", 2)
    dt = envs_mjx.make("slope_hopper").dt
    assert target["return_mean"] * dt == pytest.approx(target["distance_mean"], abs=0.01)
    assert source["return_mean"] * dt > source["distance_mean"] + 0.5 * source["length_mean"] * dt
    assert "| slope_hopper | slope_hopper |" in (tmp_path / "zeroshot_t.md").read_text()
