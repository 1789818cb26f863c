"""Multi-goal point-mass tasks, the registry, and expert demonstrations."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_mjx
from envs_mjx import multigoal as mg
from envs_mjx.base import TimeLimit
from cairl_jax.demos import Demos, collect_multigoal_demos, episode_stats, load_demos, save_demos

NUM_EPISODES = 400


def _gmm(x, goals, sigma):
    x = np.asarray(x, np.float64)
    return sum(np.exp(-np.sum((x - np.asarray(g)) ** 2) / (2 * sigma**2)) for g in goals)


def _state_at(env, pos):
    state = env.reset(jax.random.PRNGKey(0))
    pos = jnp.asarray(pos, jnp.float32)
    return state.replace(pipeline_state=pos, obs=pos)


@pytest.fixture(scope="module")
def demos():
    return collect_multigoal_demos("multigoal", jax.random.PRNGKey(1), NUM_EPISODES)


def test_reset_step_jit_vmap_shapes():
    env = envs_mjx.make("multigoal")
    assert env.observation_size == 2 and env.action_size == 2
    assert env.goals.shape == (4, 2)
    keys = jax.random.split(jax.random.PRNGKey(0), 8)
    states = jax.jit(jax.vmap(env.reset))(keys)
    assert states.obs.shape == (8, 2) and states.obs.dtype == jnp.float32
    assert states.pipeline_state.shape == (8, 2)
    assert states.info["rng"].shape[0] == 8
    assert float(jnp.max(jnp.abs(states.obs))) < 1.0  # init_std = 0.1
    assert not np.allclose(states.obs[0], states.obs[1])
    nxt = jax.jit(jax.vmap(env.step))(states, jnp.full((8, 2), 0.5))
    assert nxt.obs.shape == (8, 2) and nxt.reward.shape == (8,) and nxt.done.shape == (8,)
    assert nxt.done.dtype == jnp.float32 and nxt.metrics["goal_index"].shape == (8,)
    assert nxt.info["steps"].shape == (8,) and nxt.info["truncation"].shape == (8,)
    np.testing.assert_allclose(nxt.obs, states.obs + 0.5, atol=1e-6)


def test_step_clips_actions():
    env = mg.multigoal()
    state = _state_at(env, [0.3, -0.2])
    nxt = jax.jit(env.step)(state, jnp.array([5.0, -7.0]))
    np.testing.assert_allclose(nxt.obs, [1.3, -1.2], atol=1e-6)
    actions = jax.random.uniform(jax.random.PRNGKey(3), (64, 2), minval=-10, maxval=10)
    moved = jax.vmap(lambda a: env.step(state, a).obs)(actions) - state.obs
    assert float(jnp.max(jnp.abs(moved))) <= 1.0 + 1e-6


def test_reward_is_gmm_difference():
    env = mg.multigoal()
    x0, a = np.array([4.2, 0.7]), np.array([0.8, -0.3])
    nxt = env.step(_state_at(env, x0), jnp.asarray(a))
    expected = _gmm(x0 + a, env._goals, 1.0) - _gmm(x0, env._goals, 1.0)
    assert abs(expected) > 0.1  # the check is not vacuous
    np.testing.assert_allclose(float(nxt.reward), expected, rtol=1e-5, atol=1e-6)
    # energy() on a grid [..., 2] agrees with the closed form
    grid = np.array([[[0.0, 0.0], [6.0, 0.0]], [[0.0, -5.5], [3.0, 3.0]]])
    want = np.array([[_gmm(p, env._goals, 1.0) for p in row] for row in grid])
    np.testing.assert_allclose(mg.energy(envs_mjx.make("multigoal"), grid), want, rtol=1e-5)
    asym = mg.multigoal_asym()
    assert asym.reward_sigma == 5.0 and tuple(map(tuple, asym._goals))[mg.EAST_GOAL_INDEX] == (60.0, 0.0)


def test_goal_constants_match_both_factories():
    """NUM_GOALS and EAST_GOAL_INDEX (read by the summaries) describe both tasks' goal lists."""
    for env in (mg.multigoal(), mg.multigoal_asym()):
        goals = np.asarray(env.goals)
        assert goals.shape == (mg.NUM_GOALS, 2)
        assert goals[mg.EAST_GOAL_INDEX][0] == goals[:, 0].max() > 0 and goals[mg.EAST_GOAL_INDEX][1] == 0


def test_termination_near_goal_only():
    env = mg.multigoal()
    step = jax.jit(env.step)
    cases = [  # (start, action, done, goal index)
        ([5.0, 0.0], [0.6, 0.0], 1.0, 0.0),  # 0.4 from east
        ([0.0, -5.0], [0.3, -0.65], 1.0, 3.0),  # |(0.3, 0.35)| = 0.46 from south
        ([-5.0, 0.0], [-0.4, 0.0], 0.0, -1.0),  # 0.6 from west
        ([3.0, 3.0], [1.0, 1.0], 0.0, -1.0),
    ]
    for start, action, done, goal in cases:
        nxt = step(_state_at(env, start), jnp.asarray(action))
        assert float(nxt.done) == done, (start, action)
        assert float(nxt.metrics["goal_index"]) == goal, (start, action)


def test_time_limit_truncation_vs_termination():
    env = TimeLimit(mg.multigoal(), 3)
    state = env.reset(jax.random.PRNGKey(0))
    for t in range(3):
        assert float(state.done) == 0.0
        state = env.step(state, jnp.zeros(2))
    assert float(state.info["truncation"]) == 1.0 and float(state.done) == 1.0
    assert float(state.metrics["goal_index"]) == -1.0  # done only through truncation
    # a goal reached on the very last step is a termination, not a truncation
    env1 = TimeLimit(mg.MultiGoal(goals=((1.0, 0.0),), init_std=0.0), 1)
    last = env1.step(env1.reset(jax.random.PRNGKey(0)), jnp.array([1.0, 0.0]))
    assert float(last.done) == 1.0 and float(last.info["truncation"]) == 0.0
    assert float(last.metrics["goal_index"]) == 0.0


def test_expert_reaches_each_goal_equally(demos):
    stats = episode_stats(demos.episode_length, demos.episode_goal)
    assert stats["success"] == 1.0
    shares = np.bincount(demos.episode_goal, minlength=4) / NUM_EPISODES
    assert np.all(np.abs(shares - 0.25) <= 0.07), shares
    assert abs(stats["right_ratio"] - shares[mg.EAST_GOAL_INDEX]) < 1e-12
    assert 6 <= stats["episode_length_mean"] <= 12


def test_expert_asym_right_ratio():
    d = collect_multigoal_demos("multigoal_asym", jax.random.PRNGKey(2), NUM_EPISODES)
    stats = episode_stats(d.episode_length, d.episode_goal)
    print(f"multigoal_asym expert: length {stats['episode_length_mean']:.1f} +- "
          f"{stats['episode_length_std']:.1f}, right_ratio {stats['right_ratio']:.3f}")
    assert abs(stats["right_ratio"] - 0.25) <= 0.07
    assert stats["success"] == 1.0
    east = d.episode_length[d.episode_goal == mg.EAST_GOAL_INDEX]
    other = d.episode_length[d.episode_goal != mg.EAST_GOAL_INDEX]
    assert east.mean() > 1.5 * other.mean()  # the east goal is twice as far


def test_demos_deterministic_and_consistent(demos):
    again = collect_multigoal_demos("multigoal", jax.random.PRNGKey(1), NUM_EPISODES)
    for a, b in zip(jax.tree_util.tree_leaves(demos), jax.tree_util.tree_leaves(again)):
        np.testing.assert_array_equal(a, b)
    tr = demos.transitions
    n = tr.obs.shape[0]
    assert int(demos.episode_length.sum()) == n
    assert demos.episode_length.shape == demos.episode_goal.shape == (NUM_EPISODES,)
    assert demos.episode_id.shape == (n,) and demos.episode_id.dtype == np.int32
    np.testing.assert_array_equal(np.bincount(demos.episode_id), demos.episode_length)
    assert tr.action.shape == (n, 2) and tr.next_obs.shape == (n, 2) and tr.reward.shape == (n,)
    np.testing.assert_array_equal(tr.log_prob, 0.0)
    assert tr.extras == {} and demos.env_name == "multigoal"
    assert np.all(np.abs(tr.action) < 1.0)
    # last step of each episode terminates at a goal, earlier steps neither end nor truncate
    ends = np.cumsum(demos.episode_length) - 1
    np.testing.assert_array_equal(tr.terminated[ends], 1.0)
    assert tr.terminated.sum() == NUM_EPISODES and tr.truncated.sum() == 0
    same_episode = demos.episode_id[1:] == demos.episode_id[:-1]
    np.testing.assert_array_equal(tr.next_obs[:-1][same_episode], tr.obs[1:][same_episode])
    goals = np.asarray(mg.multigoal().goals)
    dist = np.linalg.norm(tr.next_obs[ends] - goals[demos.episode_goal], axis=-1)
    assert np.all(dist <= 0.5)


def test_demos_truncated_flags():
    # limit 7: about half of the expert's episodes (mean 7.6 steps) are cut by the time limit
    d = collect_multigoal_demos("multigoal", jax.random.PRNGKey(3), 64, episode_length=7)
    tr = d.transitions
    ends = np.cumsum(d.episode_length) - 1
    cut = d.episode_goal == -1
    assert 0 < cut.sum() < 64
    np.testing.assert_array_equal(d.episode_length[cut], 7)
    np.testing.assert_array_equal(tr.truncated[ends], cut.astype(np.float32))
    np.testing.assert_array_equal(tr.terminated[ends], (~cut).astype(np.float32))
    assert tr.truncated.sum() == cut.sum() and tr.terminated.sum() == (~cut).sum()
    stats = episode_stats(d.episode_length, d.episode_goal)
    assert stats["success"] == pytest.approx(1.0 - cut.mean())


def test_save_load_round_trip(demos, tmp_path):
    path = tmp_path / "demos.npz"
    save_demos(path, demos)
    loaded = load_demos(path)
    assert isinstance(loaded, Demos) and loaded.env_name == "multigoal"
    for a, b in zip(jax.tree_util.tree_leaves(demos), jax.tree_util.tree_leaves(loaded)):
        np.testing.assert_array_equal(a, b)
        assert np.asarray(a).dtype == np.asarray(b).dtype


def test_load_missing_key_and_bad_version(demos, tmp_path):
    path = tmp_path / "demos.npz"
    save_demos(path, demos)
    with np.load(path) as data:
        fields = {k: data[k] for k in data.files}
    broken = tmp_path / "broken.npz"
    np.savez(broken, **{k: v for k, v in fields.items() if k != "episode_goals"})
    with pytest.raises(ValueError, match="episode_goals") as err:
        load_demos(broken)
    assert "broken.npz" in str(err.value)
    old = tmp_path / "old.npz"
    np.savez(old, **dict(fields, format_version=np.int64(0)))
    with pytest.raises(ValueError, match="format_version"):
        load_demos(old)


def test_registry():
    assert {"multigoal", "multigoal_asym"} <= set(envs_mjx.ENV_NAMES)
    assert envs_mjx.episode_length("multigoal") == 100 == mg.EPISODE_LENGTH["multigoal"]
    assert envs_mjx.episode_length("multigoal_asym") == 400
    env = envs_mjx.make("multigoal_asym", episode_length=17)
    assert isinstance(env, TimeLimit) and env.episode_length == 17
    assert isinstance(env.unwrapped, mg.MultiGoal)
    with pytest.raises(ValueError, match="multigoal_asym") as err:
        envs_mjx.make("nope")
    assert "multigoal" in str(err.value) and "nope" in str(err.value)
    with pytest.raises(ValueError, match="episode_length"):
        envs_mjx.make("multigoal", horizon=5)


def test_walls_and_goal_radius_are_task_parameters():
    """walls=False lets the point leave the box the default clips it to; goal_radius sets where an
    episode ends; the scripted expert's demos honour both (a wider radius ends episodes sooner)."""
    import envs_mjx

    for walls, y in ((True, 7.0), (False, 8.9)):  # from (0, 6.9), two steps north; the box ends at 7
        env = envs_mjx.make("multigoal", walls=walls)
        s = env.reset(jax.random.PRNGKey(0))
        s = s.replace(pipeline_state=jnp.asarray([0.0, 6.9]), obs=jnp.asarray([0.0, 6.9]))
        for _ in range(2):
            s = env.step(s, jnp.asarray([0.0, 1.0]))
        assert float(s.obs[1]) == pytest.approx(y) and float(s.done) == 0.0
    wide = envs_mjx.make("multigoal", goal_radius=2.0).unwrapped
    assert wide.goal_radius == 2.0
    narrow = collect_multigoal_demos("multigoal", jax.random.PRNGKey(5), 64)
    broad = collect_multigoal_demos("multigoal", jax.random.PRNGKey(5), 64, goal_radius=2.0)
    assert broad.metadata["env_params"]["goal_radius"] == 2.0
    assert float(np.mean(broad.episode_length)) < float(np.mean(narrow.episode_length)) - 1.0


def test_expert_log_density_is_the_tanh_gaussian_mixture_of_the_scripted_expert():
    """For a known goal the scripted expert's density is the squashed normal N(1.5 u_g, 0.5^2) of
    `cairl_jax.distributions`; for a posterior over goals, the mixture of those."""
    from cairl_jax import distributions as dist

    env = envs_mjx.make("multigoal_asym")
    obs = jnp.array([[3.0, -2.0], [-10.0, 5.0], [40.0, 1.0]])
    action = jnp.array([[0.6, -0.2], [-0.9, 0.1], [0.95, 0.0]])
    goals = np.asarray(env.unwrapped.goals)
    u = (goals[None] - np.asarray(obs)[:, None]) / np.linalg.norm(goals[None] - np.asarray(obs)[:, None], axis=-1,
                                                                     keepdims=True)
    per_goal = np.stack([dist.tanh_gaussian_log_prob(jnp.asarray(1.5 * u[:, g]), jnp.full((3, 2), np.log(0.5)), action)
                         for g in range(len(goals))], axis=1)  # [B, G]
    for g in range(len(goals)):
        one_hot = jnp.log(jnp.eye(len(goals))[g])[None].repeat(3, axis=0)
        np.testing.assert_allclose(mg.expert_log_density(env, obs, action, one_hot), per_goal[:, g], rtol=1e-4)
    w = np.array([0.1, 0.2, 0.3, 0.4])
    mixed = mg.expert_log_density(env, obs, action, jnp.log(jnp.asarray(w))[None].repeat(3, axis=0))
    np.testing.assert_allclose(mixed, np.log(np.exp(per_goal) @ w), rtol=1e-4)


def test_optimal_reward_knows_the_goal_from_the_demo_states_around_it():
    """r* = log pi_E(a|s) - log u: next to the east goal only east-bound demo states are near, so r* is
    the east-bound expert's log-density ratio; at the start all goals are equally likely."""
    from cairl_jax.demos import multigoal_optimal_reward

    env = envs_mjx.make("multigoal_asym")
    demos = collect_multigoal_demos("multigoal_asym", jax.random.PRNGKey(3), 40)
    reward = jax.jit(multigoal_optimal_reward(demos, env))
    log_u = -2 * np.log(2.0)
    near_east, action = jnp.array([[55.0, 0.3]]), jnp.array([[0.8, 0.05]])
    east_only = jnp.log(jnp.eye(4)[mg.EAST_GOAL_INDEX])[None]
    np.testing.assert_allclose(reward(near_east, action), mg.expert_log_density(env, near_east, action, east_only) - log_u,
                               rtol=1e-3)
    start = jnp.zeros((1, 2))
    for a in ([0.9, 0.0], [-0.9, 0.0]):  # east- and west-bound: each one goal of four, about equally likely
        uniform = jnp.log(jnp.full((1, 4), 0.25))
        got, want = reward(start, jnp.array([a])), mg.expert_log_density(env, start, jnp.array([a]), uniform) - log_u
        np.testing.assert_allclose(got, want, atol=0.5)
