"""Every registered method (cairl_jax.methods.METHODS) builds from a tiny Config, runs init / update /
reward with finite [B] outputs, and its discriminator learns a separable toy problem
(expert obs ~ +1, policy obs ~ -1). One compiled update per method, called repeatedly."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cairl_jax.config import Config, HParams
from cairl_jax import methods
from cairl_jax.methods import METHODS
from cairl_jax.types import Transition

O, D = 2, 2
CONFIG = Config(hidden=(8,), disc_steps=2, disc_minibatch=4)
CALLS = 40  # update calls of CONFIG.disc_steps Adam steps each


def _batch(seed, n, obs_mean, term_p=0.3):
    """A [n] Transition with obs ~ N(obs_mean, 0.3), uniform actions, log_prob 0 (the toy problem is in s)."""
    rng = np.random.default_rng(seed)
    return Transition(
        obs=jnp.asarray(obs_mean + 0.3 * rng.normal(size=(n, O)), jnp.float32),
        action=jnp.asarray(rng.uniform(-0.9, 0.9, (n, D)), jnp.float32),
        reward=jnp.zeros((n,)),
        next_obs=jnp.asarray(obs_mean + 0.3 * rng.normal(size=(n, O)), jnp.float32),
        terminated=jnp.asarray(rng.uniform(size=n) < term_p, jnp.float32),
        truncated=jnp.zeros((n,)),
        log_prob=jnp.zeros((n,)),
        extras={},
    )


def _compile(fn, *args):
    """jit-compile fn for these argument shapes (under conftest's FAST_COMPILE_FLAGS: these programs
    are tiny and run in milliseconds, so compile time is what the test pays for)."""
    return jax.jit(fn).lower(*args).compile()


def _finite(tree):
    return all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree_util.tree_leaves(tree))


def test_registry_names_and_regularisers():
    """The CLI's names are all there; each pairs its estimator with one of the policy regularisers;
    bc has no estimator."""
    assert {"cairl", "airl", "airl_absorb", "gail", "fairl", "bc"} <= set(METHODS)
    for name, method in METHODS.items():
        assert method.regulariser in (methods.kl_to_uniform, methods.entropy_bonus, methods.no_regulariser), name
        assert method.description
    assert METHODS["bc"].estimator is None
    assert METHODS["cairl"].regulariser is methods.kl_to_uniform and METHODS["cairl_nokl"].regulariser is methods.entropy_bonus
    # GAIL and FAIRL: their reward alone, at their own gradient penalty (the others at HParams' Table 3 values)
    assert METHODS["gail"].regulariser is METHODS["fairl"].regulariser is methods.no_regulariser
    assert {n for n, m in METHODS.items() if m.hparams} == {"gail", "fairl"}
    assert all(f in HParams._fields for m in METHODS.values() for f, _ in m.hparams)


@pytest.mark.parametrize("name", sorted(n for n in METHODS if n != "bc"))
def test_registered_algo_runs_and_learns_toy_problem(name):
    """init + update + reward: finite metrics, rewards of shape [B]; the logistic loss (every discriminator's)
    falls by half over CALLS updates and the learned reward ranks expert rows above policy rows (not for
    FAIRL, whose reward exp(d)(-d) is not monotone in the logit d)."""
    est = METHODS[name].estimator(CONFIG, HParams(disc_lr=1e-2))
    expert, policy = _batch(0, 32, +1.0), _batch(1, 32, -1.0)
    sample = _batch(2, 2, 0.0)
    state = _compile(est.init, jax.random.PRNGKey(0), sample)(jax.random.PRNGKey(0), sample)
    update = _compile(est.update, state, expert, policy, jax.random.PRNGKey(0))
    reward = _compile(est.reward, state, policy)
    r0 = reward(state, policy)
    assert r0.shape == (32,) and _finite(r0)
    history = []
    for i in range(CALLS):
        state, m = update(state, expert, policy, jax.random.PRNGKey(100 + i))
        history.append(m)
    assert _finite(history)
    loss_keys = [k for k in history[0] if k.split("/")[-1] == "loss"]
    assert loss_keys, history[0].keys()
    for k in loss_keys:  # e.g. "loss", or "state/loss" and "reward/loss" for CAIRL's chain
        first = np.mean([float(m[k]) for m in history[:3]])
        last = np.mean([float(m[k]) for m in history[-5:]])
        assert last < 0.5 * first, (k, first, last)
    r_e, r_p = reward(state, expert), reward(state, policy)
    assert r_e.shape == (32,) and _finite(r_e) and _finite(r_p)
    if name != "fairl":
        assert float(jnp.mean(r_e)) > float(jnp.mean(r_p))
