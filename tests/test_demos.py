"""Demo files (format 2): round trip, and every bad input named by file and field before anything runs."""
import json

import jax
import numpy as np
import pytest

from cairl_jax.demos import FIELDS, bound_actions, FORMAT_VERSION, collect_multigoal_demos, load_demos, save_demos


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
