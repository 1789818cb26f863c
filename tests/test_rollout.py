"""rollout.over_envs: vmap over the env axis that folds any outer vmap axes into it."""
import jax
import jax.numpy as jnp
import numpy as np

from cairl_jax.rollout import over_envs


def _env_fn(state, action):
    """A stand-in for env.step: per-env state dict (one leaf of size 0, as MJX data has), action [2]."""
    pos = state["pos"] + jnp.tanh(action) * state["speed"]
    return {"pos": pos, "speed": state["speed"] * 0.5 + jnp.sum(pos ** 2), "empty": state["empty"] + 1.0}


def _inputs(shape):
    k1, k2, k3 = jax.random.split(jax.random.PRNGKey(0), 3)
    state = {"pos": jax.random.normal(k1, shape + (2,)), "speed": jax.random.uniform(k2, shape),
             "empty": jnp.zeros(shape + (0,))}
    return state, jax.random.normal(k3, shape + (2,))


def test_outer_vmaps_give_the_nested_vmap_results():
    state, action = _inputs((3, 5))  # [S, B]
    expected = jax.vmap(jax.vmap(_env_fn))(state, action)
    np.testing.assert_allclose(jax.vmap(over_envs(_env_fn))(state, action)["pos"], expected["pos"], rtol=1e-6)
    got = jax.jit(jax.vmap(over_envs(_env_fn)))(state, action)
    for k in expected:
        assert got[k].shape == expected[k].shape
        np.testing.assert_allclose(got[k], expected[k], rtol=1e-6)
    # an argument shared by all outer lanes (in_axes None) is broadcast before folding
    shared = jax.vmap(over_envs(_env_fn), in_axes=(0, None))(state, action[0])
    np.testing.assert_allclose(shared["pos"], jax.vmap(jax.vmap(_env_fn), in_axes=(0, None))(state, action[0])["pos"],
                               rtol=1e-6)
    # two outer axes [R, S, B], and inside a scan, as in training
    state2, action2 = _inputs((2, 3, 5))

    def roll(s, a):
        return jax.lax.scan(lambda c, _: (over_envs(_env_fn)(c, a), None), s, None, length=3)[0]

    def roll_ref(s, a):
        return jax.lax.scan(lambda c, _: (jax.vmap(_env_fn)(c, a), None), s, None, length=3)[0]

    np.testing.assert_allclose(jax.vmap(jax.vmap(roll))(state2, action2)["speed"],
                               jax.vmap(jax.vmap(roll_ref))(state2, action2)["speed"], rtol=1e-5)


def test_the_outer_axis_is_folded_into_the_env_axis():
    state, action = _inputs((3, 5))
    jaxpr = str(jax.make_jaxpr(jax.vmap(over_envs(_env_fn)))(state, action))
    assert "new_sizes=(15, 2)" in jaxpr  # [3, 5, 2] -> [15, 2]: one batch of 15 envs
    unbatched = jax.make_jaxpr(over_envs(_env_fn))(*_inputs((5,)))
    assert "reshape" not in str(unbatched)


def test_episode_metrics_and_replay_closed_form():
    """episode_metrics: means over the episodes that ended (NaN when none did); the replay keeps the
    newest K - 1 rollouts and fills slots not yet written with the current one."""
    from cairl_jax import replay
    from cairl_jax.rollout import EpisodeEnds, episode_metrics
    from cairl_jax.types import Transition

    z = jnp.zeros((2, 3))
    traj = Transition(obs=z[..., None], action=z[..., None], reward=jnp.arange(6.0).reshape(2, 3), next_obs=z[..., None],
                      terminated=jnp.array([[0.0, 1, 0], [0, 0, 0]]), truncated=z, log_prob=z, extras={})
    ends = EpisodeEnds(done=jnp.array([[0.0, 1, 0], [0, 0, 1]]), episode_length=jnp.array([[0.0, 4, 0], [0, 0, 8]]),
                       episode_return=jnp.array([[0.0, 1, 0], [0, 0, 3]]))
    m = episode_metrics(traj, ends)
    assert (float(m["env_reward"]), float(m["episodes"]), float(m["episode_length"]), float(m["episode_return"]),
            float(m["terminated_frac"])) == (2.5, 2.0, 6.0, 2.0, 0.5)
    assert np.isnan(float(episode_metrics(traj, ends._replace(done=z))["episode_length"]))

    rows = lambda v: Transition(*(jnp.full((2,), v) for _ in range(7)), extras={})
    buf = replay.init(rows(0.0), 3, 2)  # two past rollouts of 2 rows
    assert buf.obs.shape == (2, 2)
    np.testing.assert_array_equal(replay.past_rollouts(buf, rows(5.0), 0).obs, [5, 5, 5, 5])  # nothing filled yet
    buf = replay.push(replay.push(buf, rows(1.0)), rows(2.0))
    np.testing.assert_array_equal(buf.obs[:, 0], [2, 1])  # newest first
    np.testing.assert_array_equal(replay.past_rollouts(buf, rows(5.0), 1).obs, [2, 2, 5, 5])  # one slot filled
    np.testing.assert_array_equal(replay.past_rollouts(buf, rows(5.0), 2).obs, [2, 2, 1, 1])
