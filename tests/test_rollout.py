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
