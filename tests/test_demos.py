"""Demo files (format 2): round trip, and every bad input named by file and field before anything runs."""
import json
import re

import jax
import numpy as np
import pytest

from cairl_jax.demos import FIELDS, bound_actions, FORMAT_VERSION, collect_multigoal_demos, load_demos, save_demos
from cairl_jax import experts


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "good.npz"
    save_demos(path, collect_multigoal_demos("multigoal", jax.random.PRNGKey(4), 12))
    return path


def _fields(path):
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _write(tmp_path, fields, name="bad.npz"):
    path = tmp_path / name
    np.savez(path, **fields)
    return path


def test_round_trip_is_identical(demo_file, tmp_path):
    a = load_demos(demo_file, 2, 2)
    save_demos(tmp_path / "again.npz", a)
    b = load_demos(tmp_path / "again.npz")
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(x, y)
        assert np.asarray(x).dtype == np.asarray(y).dtype
    assert a.metadata == b.metadata and a.metadata["num_episodes"] == 12
    assert set(_fields(demo_file)) == set(FIELDS)
    assert a.metadata["expert_return"] == pytest.approx(float(a.episode_return.mean()))
    # Episode bookkeeping agrees with the transitions.
    ends = np.cumsum(a.episode_length) - 1
    assert np.all(a.transitions.terminated[ends] + a.transitions.truncated[ends] == 1)
    np.testing.assert_allclose(np.add.reduceat(a.transitions.reward, np.r_[0, ends[:-1] + 1]), a.episode_return,
                               rtol=1e-5)


def _bad_cases(good):
    n = good["obs"].shape[0]
    nan_obs = good["obs"].copy()
    nan_obs[3, 1] = np.nan
    meta = json.loads(str(good["metadata"]))
    return {
        "missing key": ({k: v for k, v in good.items() if k != "rewards"}, "'rewards'"),
        "extra key": (dict(good, bonus=np.zeros(n)), "'bonus'"),
        "obs width": (dict(good, obs=np.zeros((n, 5), np.float32)), "'obs'"),
        "nan": (dict(good, obs=nan_obs), "'obs'.*non-finite"),
        "empty": (dict(good, **{k: good[k][:0] for k in ("obs", "actions", "next_obs", "rewards", "terminations",
                                                         "truncations", "episode_ids")}), "'obs'.*empty"),
        "version": (dict(good, format_version=np.int64(FORMAT_VERSION + 7)), "'format_version'"),
        "lengths": (dict(good, episode_lengths=good["episode_lengths"] + 1), "'episode_lengths'"),
        "metadata": (dict(good, metadata=np.str_(json.dumps({k: v for k, v in meta.items() if k != "env"}))),
                     "'metadata'"),
    }


@pytest.mark.parametrize("case", ["missing key", "extra key", "obs width", "nan", "empty", "version", "lengths",
                                  "metadata"])
def test_bad_file_names_file_and_field(demo_file, tmp_path, case):
    fields, pattern = _bad_cases(_fields(demo_file))[case]
    path = _write(tmp_path, fields)
    with pytest.raises(ValueError, match=pattern) as err:
        load_demos(path, 2, 2)
    assert str(path) in str(err.value)


def test_missing_and_non_npz_file(tmp_path):
    with pytest.raises(ValueError, match="no such demo file"):
        load_demos(tmp_path / "nope.npz")
    junk = tmp_path / "junk.npz"
    junk.write_text("not a zip")
    with pytest.raises(ValueError, match="junk.npz: not a demo"):
        load_demos(junk)


def test_bound_actions_clips_only_the_actions():
    from cairl_jax.types import Transition

    a = np.array([[-1.0, -0.5, 0.0, 0.99, 1.0]], np.float32)
    t = Transition(obs=np.ones((1, 2), np.float32), action=a, reward=np.zeros(1), terminated=np.zeros(1),
                   next_obs=np.full((1, 2), 2.0, np.float32), truncated=np.zeros(1), log_prob=np.zeros(1), extras={})
    out = bound_actions(t, 0.97)
    np.testing.assert_array_equal(np.asarray(out.action), np.float32([[-0.97, -0.5, 0.0, 0.97, 0.97]]))
    np.testing.assert_array_equal(out.obs, t.obs)
    np.testing.assert_array_equal(out.next_obs, t.next_obs)
    assert bound_actions(t, 1.0) is t
    for bad in (0.0, -0.5, 1.01):
        with pytest.raises(ValueError, match="action bound must be in"):
            bound_actions(t, bad)


def test_demos_do_not_depend_on_the_batch_they_ran_in():
    from cairl_jax.demos import _cached_env, _multigoal_actor, collect_demos

    env = _cached_env("multigoal", 100)
    act = _multigoal_actor(env, env.unwrapped.num_goals)
    key = jax.random.PRNGKey(7)
    whole = collect_demos(env, act, (), key, 10, "multigoal", max_batch=10)
    chunked = collect_demos(env, act, (), key, 10, "multigoal", max_batch=4)  # 4 + 4 + 2
    for a, b in zip(whole.transitions, chunked.transitions):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    np.testing.assert_array_equal(whole.episode_length, chunked.episode_length)
    assert whole.episode_length.sum() > 10  # several steps per episode, not a trivial set


class _Cliff:
    """A toy task with falls: x' = x + a; |x'| > 1 is a fall (a true terminal, no goal); 6-step limit."""

    observation_size, action_size, episode_length = 1, 1, 6

    def reset(self, rng):
        from envs_mjx.base import State

        zero = jax.numpy.zeros(())
        return State(pipeline_state=None, obs=jax.numpy.zeros(1), reward=zero, done=zero, metrics={},
                     info={"steps": jax.numpy.zeros((), jax.numpy.int32), "truncation": zero})

    def step(self, state, action):
        x = state.obs + action
        steps = state.info["steps"] + 1
        fell = (jax.numpy.abs(x[0]) > 1.0).astype(jax.numpy.float32)
        truncation = jax.numpy.where(fell > 0, 0.0, (steps >= self.episode_length).astype(jax.numpy.float32))
        return state.replace(obs=x, reward=1.0 - fell, done=jax.numpy.maximum(fell, truncation),
                             info={"steps": steps, "truncation": truncation})


def _wobbly(params, ep_key, step_key, obs):
    """Steps of +-0.45: about a third of the 6-step episodes leave [-1, 1]."""
    return jax.numpy.where(jax.random.bernoulli(step_key), 0.45, -0.45)[None]


def _jumper(params, ep_key, step_key, obs):
    return jax.numpy.ones(1)  # falls at the second step, every time


def test_fall_filter_and_demo_mode_round_trip_through_the_file(tmp_path):
    from cairl_jax.demos import collect_demos, demo_summary, describe_demos, episode_end_reasons

    env, key = _Cliff(), jax.random.PRNGKey(3)
    kept_all = collect_demos(env, _wobbly, (), key, 30, "cliff", {}, keep_falls=True, demo_actions="sample", max_batch=7)
    reasons = episode_end_reasons(kept_all)
    assert 0 < reasons.count("fall") < 30 and set(reasons) <= {"fall", "time_limit"}
    filtered = collect_demos(env, _wobbly, (), key, 30, "cliff", {}, keep_falls=False, demo_actions="mean", max_batch=7)
    assert filtered.metadata["num_episodes"] == 30 and episode_end_reasons(filtered) == ["time_limit"] * 30
    assert np.all(filtered.episode_length == 6) and np.all(filtered.episode_return == 6)
    collected = filtered.metadata["collected"]
    # every episode rolled out is recorded, and exactly the falls were dropped
    assert len(collected["end"]) == len(collected["return"]) == len(collected["length"]) > 30
    ends, kept = collected["end"], collected["kept"]
    assert sum(kept) == 30 and not any(k for e, k in zip(ends, kept) if e == "fall")
    last_kept = max(i for i, k in enumerate(kept) if k)  # survivors past the 30th were rolled out, not needed
    assert all(kept[i] for i in range(last_kept + 1) if ends[i] != "fall")
    dropped_falls = sum(1 for e, k in zip(ends, kept) if e == "fall" and not k)
    # the same key gives the same episodes: the unfiltered set's survivors open the filtered one
    survivors = [i for i, r in enumerate(reasons) if r != "fall"]
    first = kept_all.transitions.obs[np.isin(kept_all.episode_id, survivors[:3])]
    np.testing.assert_array_equal(filtered.transitions.obs[:len(first)], first)

    save_demos(tmp_path / "cliff.npz", filtered)
    back = load_demos(tmp_path / "cliff.npz", 1, 1)
    assert back.metadata["demo_actions"] == "mean" and back.metadata["falls_kept"] is False
    assert back.metadata["collected"] == collected
    s = demo_summary(back)
    assert (s["falls"], s["falls_dropped"], s["episodes_rolled_out"]) == (0, dropped_falls, len(ends))
    assert s["return_mean"] == 6.0 and s["length_std"] == 0.0
    assert "30 episodes of cliff (mean actions)" in describe_demos(s) and "0 falls" in describe_demos(s)
    assert demo_summary(kept_all)["falls"] == reasons.count("fall")


def test_a_demo_set_made_only_of_falls_is_refused(tmp_path):
    from cairl_jax.demos import collect_demos

    env, key = _Cliff(), jax.random.PRNGKey(0)
    with pytest.raises(ValueError, match="every one of the 40 episodes of cliff ended in a fall"):
        collect_demos(env, _jumper, (), key, 2, "cliff", {}, keep_falls=False)
    falls = collect_demos(env, _jumper, (), key, 2, "cliff", {}, keep_falls=True)  # asked for: collected
    save_demos(tmp_path / "falls.npz", falls)
    with pytest.raises(ValueError, match=r"falls.npz: field 'terminations' ends every one of its 2 episodes in a fall"):
        load_demos(tmp_path / "falls.npz")


def test_too_few_episodes_without_a_fall_is_refused_with_the_rate():
    from cairl_jax.demos import MAX_ATTEMPTS_PER_EPISODE, collect_demos

    def rarely_safe(params, ep_key, step_key, obs):  # ~1/64 of episodes survive 6 steps of +-0.45... mostly falls
        return jax.numpy.where(jax.random.bernoulli(ep_key, 0.02), 0.0, 0.9)[None]

    with pytest.raises(ValueError, match=r"only \d+ of \d+ episodes of cliff ended without a fall \(\d+% fell"):
        collect_demos(_Cliff(), rarely_safe, (), jax.random.PRNGKey(1), 10, "cliff", {}, keep_falls=False)
    assert MAX_ATTEMPTS_PER_EPISODE == 20


def test_a_demo_file_of_another_preset_warns_naming_both(capsys):

    recorded_fast = {"env_params": {"physics": "fast"}}
    assert experts.warn_physics_mismatch("d.npz", recorded_fast, "standard", "hopper")
    err = capsys.readouterr().err
    assert "d.npz was recorded under physics 'fast'" in err and "this run uses 'standard'" in err
    assert not experts.warn_physics_mismatch("d.npz", recorded_fast, None, "hopper")  # default: fast
    assert not experts.warn_physics_mismatch("d.npz", {"env_params": {}}, "fast", "hopper")  # files before presets
    assert not experts.warn_physics_mismatch("d.npz", {"env_params": {}}, None, "multigoal")  # no presets there
    assert capsys.readouterr().err == ""


def test_merged_demos_keep_every_part_in_order_and_check_goal_coverage(demo_file, tmp_path):
    from cairl_jax.demos import check_goal_coverage, goal_counts, merge_demos, select_episodes

    a = load_demos(demo_file)
    b = collect_multigoal_demos("multigoal", jax.random.PRNGKey(5), 12)
    merged = merge_demos([a, b], "multigoal", {"goal_radius": 1.0})
    save_demos(tmp_path / "merged.npz", merged)
    m = load_demos(tmp_path / "merged.npz", 2, 2)
    for field in ("obs", "action", "next_obs", "reward", "terminated", "truncated"):
        np.testing.assert_array_equal(getattr(m.transitions, field),
                                      np.concatenate([getattr(a.transitions, field), getattr(b.transitions, field)]))
    np.testing.assert_array_equal(m.episode_length, np.r_[a.episode_length, b.episode_length])
    np.testing.assert_array_equal(m.episode_goal, np.r_[a.episode_goal, b.episode_goal])
    assert m.metadata["num_episodes"] == 24 and m.metadata["env_params"] == {"goal_radius": 1.0}
    assert [p["episodes"] for p in m.metadata["parts"]] == [12, 12] and m.metadata["demo_actions"] == "scripted"
    assert len(m.metadata["collected"]["end"]) == 24
    counts = goal_counts(m, 4)
    np.testing.assert_array_equal(counts, goal_counts(a, 4) + goal_counts(b, 4))
    assert counts.sum() == np.sum(m.episode_goal >= 0)
    np.testing.assert_array_equal(check_goal_coverage(m, 4, 0.0), counts)
    # A share above the rarest goal's names it; a fifth goal nobody reached is named too.
    rarest = [g for g in range(4) if counts[g] == counts.min()]
    with pytest.raises(ValueError, match=re.escape(f"goals {rarest} end too few of the 24 episodes (per goal: "
                                                   f"{counts.tolist()}")):
        check_goal_coverage(m, 4, (counts.min() + 0.5) / 24)
    with pytest.raises(ValueError, match=r"goals \[4\]"):
        check_goal_coverage(m, 5, 1 / 24)
    with pytest.raises(ValueError, match="different"):
        merge_demos([a, a._replace(metadata={**a.metadata, "observation_size": 3})], "multigoal", {})
    # One goal's episodes out of the merged set: the same rows, episode by episode, and a file that loads.
    g = int(m.episode_goal[0])
    one = select_episodes(m, m.episode_goal == g)
    rows = [np.flatnonzero(m.episode_id == e) for e in np.flatnonzero(m.episode_goal == g)]
    np.testing.assert_array_equal(one.transitions.obs, m.transitions.obs[np.concatenate(rows)])
    np.testing.assert_array_equal(one.episode_length, [len(r) for r in rows])
    assert set(one.episode_goal.tolist()) == {g} and one.metadata["num_episodes"] == len(rows)
    save_demos(tmp_path / "one.npz", one)
    np.testing.assert_array_equal(load_demos(tmp_path / "one.npz", 2, 2).episode_id, one.episode_id)
    with pytest.raises(ValueError, match=r"keep must be a \[24\] bool mask"):
        select_episodes(m, np.ones(3, bool))
    with pytest.raises(ValueError, match="selects no episode"):
        select_episodes(m, np.zeros(24, bool))


def test_goal_filter_keeps_only_episodes_that_end_at_that_goal_and_map_demos_maps_them():
    from cairl_jax.demos import _cached_env, _multigoal_actor, collect_demos, map_demos

    env = _cached_env("multigoal", 100)
    d = collect_demos(env, _multigoal_actor(env, 4), (), jax.random.PRNGKey(3), 6, "multigoal", goal=2)
    assert d.episode_goal.tolist() == [2] * 6 and d.metadata["num_episodes"] == 6
    c = d.metadata["collected"]
    assert sum(c["kept"]) == 6 and len(c["end"]) > 6  # the scripted expert picks goals at random: others dropped
    m = map_demos(d, obs_fn=lambda o: -o, action_fn=lambda a: 2 * a, goal_fn=lambda g: g + 1, source="mapped")
    np.testing.assert_array_equal(m.transitions.obs, -d.transitions.obs)
    np.testing.assert_array_equal(m.transitions.next_obs, -d.transitions.next_obs)
    np.testing.assert_array_equal(m.transitions.action, 2 * d.transitions.action)
    np.testing.assert_array_equal(m.transitions.reward, d.transitions.reward)
    assert m.episode_goal.tolist() == [3] * 6 and m.metadata["source"] == "mapped"
    with pytest.raises(ValueError, match="ended at goal 7"):
        collect_demos(env, _multigoal_actor(env, 4), (), jax.random.PRNGKey(3), 1, "multigoal", goal=7, max_batch=5)


def test_lane_transitions_tile_each_set_to_the_largest_and_repeat_it_per_seed():
    """Lane l holds set l // seeds, row i its row i mod n: only its own rows, the largest set unchanged."""
    from cairl_jax.demos import lane_transitions
    from cairl_jax.types import Transition

    def rows(n, start):
        x = np.arange(start, start + n, dtype=np.float32)
        return Transition(obs=x[:, None], action=x[:, None], reward=x, next_obs=x[:, None] + 0.5, terminated=0 * x,
                          truncated=0 * x, log_prob=0 * x, extras={"ignored": x})
    small, large = rows(2, 100), rows(6, 0)
    out = lane_transitions([small, large], seeds=2)
    assert out.obs.shape == (4, 6, 1) and out.extras == {}
    np.testing.assert_array_equal(out.reward, [[100, 101] * 3] * 2 + [list(range(6))] * 2)
    np.testing.assert_array_equal(out.next_obs[..., 0], out.obs[..., 0] + 0.5)  # rows stay whole
