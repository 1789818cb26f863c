"""The examples of new adversarial-imitation losses (examples/*.py): each is a few lines of public
names, computes what its docstring says, and trains through make_trainer."""
import importlib.util
import pathlib
import sys

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from cairl_jax.config import Config, HParams
from cairl_jax.estimators import discriminator, reward_discriminator
from cairl_jax.types import Transition

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"
sys.path.insert(0, str(EXAMPLES))  # the examples import their shared driver from beside them


def _load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _sp(x):
    return np.log1p(np.exp(x))


def test_least_squares_and_pu_losses_are_their_closed_forms():
    le, lp = jnp.array([0.5, 2.0, -1.0]), jnp.array([0.0, -3.0, 1.0])
    ls = _load("lsgail").least_squares_loss(le, lp)
    assert float(ls) == pytest.approx(0.5 * np.mean((np.array(le) - 1) ** 2) + 0.5 * np.mean(np.array(lp) ** 2))
    pu = _load("pugail").pu_loss(prior=0.3, beta=0.0)
    want = 0.3 * np.mean(_sp(-np.array(le))) + max(0.0, np.mean(_sp(np.array(lp))) - 0.3 * np.mean(_sp(np.array(le))))
    assert float(pu(le, lp)) == pytest.approx(want, rel=1e-6)
    # beta clips the unlabelled risk from below (the non-negative PU estimator)
    assert float(_load("pugail").pu_loss(0.9, 0.1)(jnp.full(3, 5.0), jnp.full(3, -5.0))) == pytest.approx(
        0.9 * _sp(-5.0) - 0.1, rel=1e-5)
    # row weights (absorbing self-loops): a row of weight 0 is as if it were not there
    w = jnp.array([1.0, 1.0, 0.0])
    for loss in (_load("lsgail").least_squares_loss, _load("pugail").pu_loss(prior=0.3)):
        assert float(loss(le, lp, w, w)) == pytest.approx(float(loss(le[:2], lp[:2])), rel=1e-6)


def test_potential_penalty_adds_exactly_its_gradient_penalty(tiny_config):
    """The example's reward discriminator reports, beside CAIRL's own regularisers, coef E||grad h||^2
    at expert/policy mixes (checked where both sides share the states, so any mix is that state)."""
    module = _load("cairl_potential_penalty")
    config, hp = tiny_config, HParams(gp_coef=0.0, shaping_coef=0.0)
    k = jax.random.split(jax.random.PRNGKey(0), 3)
    obs = jax.random.normal(k[0], (8, 2))
    rows = Transition(obs, jnp.tanh(jax.random.normal(k[1], (8, 2))), jnp.zeros(8), obs, jnp.zeros(8), jnp.zeros(8),
                      jnp.zeros(8), {"state_logit": jnp.zeros(8)})
    est = module.cairl_potential_penalty(config, hp.as_arrays(), coef=0.7)
    state = est.init(jax.random.PRNGKey(1), rows)
    plain = discriminator(reward_discriminator(gamma=config.gamma, gp_coef=0.0, shaping_coef=0.0, softplus=False,
                                               hidden=config.hidden), optax.sgd(0.0), num_steps=1, minibatch_size=8)
    one_step = config.__class__(**{**config.__dict__, "disc_steps": 1})
    est1 = module.cairl_potential_penalty(one_step, hp.as_arrays(), coef=0.7)
    _, m_with = est1.update(state, rows, rows, jax.random.PRNGKey(2))
    _, m_plain = plain.update(state[1], rows, rows, jax.random.PRNGKey(2))
    h = reward_discriminator(gamma=config.gamma, gp_coef=0.0, shaping_coef=0.0, softplus=False,
                             hidden=config.hidden).networks["potential"]
    grads = jax.vmap(jax.grad(lambda x: h(state[1].params, x[None])[0]))(obs)
    # minibatches are rows drawn with replacement, so compare on the full-batch mean of both terms
    penalty = 0.7 * float(jnp.mean(jnp.sum(grads ** 2, -1)))
    assert float(m_with["reward/reg"]) - float(m_plain["reg"]) == pytest.approx(penalty, rel=0.5)
    assert float(m_with["reward/reg"]) > float(m_plain["reg"]) + 0.1 * penalty > 0


def test_a_cairl_variant_built_from_its_parts_keeps_cairls_settings(tiny_config):
    """The potential-penalty example builds on methods.cairl_parts, so --activation-coef and the target
    potential reach it as they reach CAIRL: the activation penalty shows in its loss, and
    target="step" evaluates h_bar at every step (no per-update `prepare`)."""
    from cairl_jax.methods import cairl_parts

    module = _load("cairl_potential_penalty")
    k = jax.random.split(jax.random.PRNGKey(0), 3)
    obs = jax.random.normal(k[0], (8, 2))
    rows = Transition(obs, jnp.tanh(jax.random.normal(k[1], (8, 2))), jnp.zeros(8), obs, jnp.zeros(8), jnp.zeros(8),
                      jnp.zeros(8), {})
    one_step = Config(**{**tiny_config.__dict__, "disc_steps": 1})
    regs = []
    for activation_coef in (0.0, 10.0):
        est = module.cairl_potential_penalty(one_step, HParams(activation_coef=activation_coef).as_arrays(), coef=0.0)
        _, metrics = est.update(est.init(jax.random.PRNGKey(1), rows), rows, rows, jax.random.PRNGKey(2))
        regs.append(float(metrics["reward/reg"]))
    assert regs[1] > regs[0] + 1e-3, regs
    step = Config(**{**tiny_config.__dict__, "target_potential": "step"})
    assert cairl_parts(step, HParams(), False)[1].prepare is None
    assert cairl_parts(tiny_config, HParams(), False)[1].prepare is not None


@pytest.mark.parametrize("name, method", [("lsgail", "LS_GAIL"), ("pugail", "PU_GAIL"),
                                          ("cairl_potential_penalty", "CAIRL_POTENTIAL_PENALTY"),
                                          ("wasserstein_critic", "WASSERSTEIN"), ("log_odds_gail", "LOG_ODDS_GAIL"),
                                          ("cairl_least_squares_potential", "CAIRL_LS_POTENTIAL")])
def test_example_method_learns_to_tell_expert_from_policy_and_trains(tiny_config, expert, name, method):
    """On fixed rows (the scripted expert's vs the same states with uniform random actions) the
    example's discriminator learns to score the expert's higher; and the method trains through
    make_trainer (a few iterations, finite results)."""
    from cairl_jax import distributions as dist

    module = _load(name)
    config = Config(**{**tiny_config.__dict__, "num_iterations": 4, "policy": "gaussian", "disc_steps": 10,
                       "disc_minibatch": 64})
    hp = HParams(disc_lr=3e-3).as_arrays()
    rows = jax.tree_util.tree_map(lambda x: x[:256], expert)._replace(extras={})
    log_u = dist.log_uniform_density(2)
    rows = rows._replace(log_prob=jnp.full(rows.reward.shape, log_u))
    random = rows._replace(action=jax.random.uniform(jax.random.PRNGKey(7), rows.action.shape, minval=-1, maxval=1))
    est = getattr(module, method).estimator(config, hp)
    state = est.init(jax.random.PRNGKey(0), rows)
    update = jax.jit(est.update)
    prefix = "reward/" if name.startswith("cairl") else ""
    gaps = []
    for i in range(16):
        state, m = update(state, rows, random, jax.random.PRNGKey(i))
        gaps.append(float(m[prefix + "expert_logit"] - m[prefix + "policy_logit"]))
    assert gaps[-1] > 0.25 and gaps[-1] > gaps[0] + 0.2, gaps
    train = _load("train_on_multigoal").train
    stats, metrics = train(getattr(module, method), config, demos=50, eval_episodes=20)
    assert np.isfinite(stats["episode_length_mean"]) and 0.0 <= stats["success"] <= 1.0
    assert all(np.all(np.isfinite(np.asarray(v))) for k, v in metrics.items() if k.startswith("est/"))
