"""Reward estimators: CAIRL's Eq. 7 logit, the chain, GAIL/FAIRL rewards, absorbing states.
(Learning on a toy problem and the METHODS registry: test_estimator_registry.py.)

References are computed from the networks' own r / h / d outputs (pulled out with `Module.apply`)
combined by formulas typed here, not by the estimators' helpers. Single-row batches are used
where a metric must not depend on the random minibatch rows (every draw picks row 0), and the
update is `vmap`ped over several such pairs.
"""
import math

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from cairl_jax.estimators import (airl, cairl, discriminator, fairl, gail, reward_discriminator, with_absorbing_state,
                                  with_observation_columns)
from cairl_jax.estimators.airl import ShapedRewardNet
from cairl_jax.estimators.rewards import fairl_reward
from cairl_jax.networks import scalar_mlp
from cairl_jax.types import Transition

O, D = 2, 2  # obs / action sizes
H = (8,)
GAMMA = 0.9
LOG_U = -D * math.log(2.0)


def _batch(seed, shape, obs_mean=0.0, term_p=0.3, extras=None):
    """A random Transition with leading `shape`; obs ~ N(obs_mean, 0.3), actions in (-1, 1)."""
    rng = np.random.default_rng(seed)
    f = lambda *s: jnp.asarray(rng.normal(size=shape + s), jnp.float32)
    return Transition(
        obs=obs_mean + 0.3 * f(O),
        action=jnp.asarray(rng.uniform(-0.9, 0.9, shape + (D,)), jnp.float32),
        reward=f(),
        next_obs=obs_mean + 0.3 * f(O),
        terminated=jnp.asarray(rng.uniform(size=shape) < term_p, jnp.float32),
        truncated=jnp.zeros(shape, jnp.float32),
        log_prob=f(),
        extras={} if extras is None else extras,
    )


def _softplus(x):
    return np.logaddexp(0.0, np.asarray(x, np.float64))


def _finite(tree):
    return all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree_util.tree_leaves(tree))


# ----------------------------------------------------------------------------- CAIRL Eq. 7
def _eq7_parts(net, params, b):
    """r, h(s), h_bar(s') (0 at true terminals) and the Eq. 7 logit, from the network's own outputs."""
    r = net.apply(params, b.obs, b.action, method=ShapedRewardNet.reward)
    h = net.apply(params, b.obs, method=ShapedRewardNet.potential)
    h_next = net.apply(params, b.next_obs, method=ShapedRewardNet.potential)
    h_bar = jnp.where(b.terminated > 0, 0.0, h_next)
    f = r + GAMMA * h_bar - h
    logit = f - (-b.extras["state_logit"] + b.log_prob - LOG_U)
    return r, h, h_bar, logit


def _pairs(n, seed, same_sa=False):
    """n single-row (expert, policy) batches, [n, 1, ...], with a given state logit; optionally the
    policy row shares the expert row's (s, a) (so the gradient-penalty mix is one known point)."""
    e = _batch(seed, (n, 1), obs_mean=0.5, term_p=0.5)
    p = _batch(seed + 1, (n, 1), obs_mean=-0.5, term_p=0.5)
    rng = np.random.default_rng(seed + 2)
    e = e._replace(extras={"state_logit": jnp.asarray(rng.normal(size=(n, 1)), jnp.float32)})
    p = p._replace(extras={"state_logit": jnp.asarray(rng.normal(size=(n, 1)), jnp.float32)})
    if same_sa:
        p = p._replace(obs=e.obs, action=e.action)
    return e, p


def _eq7_objective(net, coef):
    """Eq. 7 logistic loss + shaping with constant targets hb (independently typed):
    objective(params, e, p, hb_e, hb_p) -> (loss, (data, reg, l_e, l_p, h_e, h_p))."""
    def objective(params, e, p, hb_e, hb_p):
        r_e = net.apply(params, e.obs, e.action, method=ShapedRewardNet.reward)
        h_e = net.apply(params, e.obs, method=ShapedRewardNet.potential)
        r_p = net.apply(params, p.obs, p.action, method=ShapedRewardNet.reward)
        h_p = net.apply(params, p.obs, method=ShapedRewardNet.potential)
        l_e = r_e + GAMMA * hb_e - h_e + e.extras["state_logit"] - e.log_prob + LOG_U
        l_p = r_p + GAMMA * hb_p - h_p + p.extras["state_logit"] - p.log_prob + LOG_U
        data = jnp.mean(jax.nn.softplus(-l_e)) + jnp.mean(jax.nn.softplus(l_p))
        reg = 0.5 * coef * (jnp.mean((GAMMA * hb_e - h_e) ** 2) + jnp.mean((GAMMA * hb_p - h_p) ** 2))
        return data + reg, (data, reg, l_e, l_p, h_e, h_p)
    return objective


def test_cairl_reward_disc_loss_and_update_follow_eq7():
    """Two SGD steps from the fixed init, per (expert, policy) pair: the reported loss is the mean over the
    steps of softplus(-l_E) + softplus(l_pi) with l = Eq. 7 logits, the reported reg is the shaping penalty,
    and the new params follow p <- p - lr grad, where h_bar(s') is a constant (no gradient) evaluated once
    with the params from before the update (0 at true terminals)."""
    coef, lr = 0.3, 0.5
    est = discriminator(reward_discriminator(gamma=GAMMA, gp_coef=0.0, shaping_coef=coef, softplus=True, hidden=H),
                        optax.sgd(lr), num_steps=2, minibatch_size=1)
    net = ShapedRewardNet(H, True)
    state = est.init(jax.random.PRNGKey(0), _batch(9, (2,)))
    n = 6
    E, P = _pairs(n, 10)
    keys = jax.random.split(jax.random.PRNGKey(1), n)
    assert bool(jnp.any(E.terminated > 0)) and bool(jnp.any(E.terminated == 0))

    objective = _eq7_objective(net, coef)

    def reference(e, p):
        *_, hb_e, _ = _eq7_parts(net, state.params, e)  # target from the pre-update params
        *_, hb_p, _ = _eq7_parts(net, state.params, p)
        params, out = state.params, []
        for _ in range(2):
            grads, aux = jax.grad(objective, has_aux=True)(params, e, p, hb_e, hb_p)
            params = jax.tree_util.tree_map(lambda x, g: x - lr * g, params, grads)
            out.append(aux)
        return params, out

    @jax.jit
    def run(E, P, keys):
        return jax.vmap(lambda e, p, k: est.update(state, e, p, k))(E, P, keys), jax.vmap(reference)(E, P)

    (new_state, metrics), (params, out) = run(E, P, keys)
    # the logits of step 0 are those of _eq7_parts at the init params (a second, separate evaluation)
    *_, l_e0 = _eq7_parts(net, state.params, jax.tree_util.tree_map(lambda x: x[:, 0], E))
    np.testing.assert_allclose(out[0][2][:, 0], l_e0, rtol=1e-5, atol=1e-6)
    # loss vs a float64 evaluation of the logistic loss on the Eq. 7 logits, averaged over the two steps
    ref_loss = np.mean([_softplus(-np.asarray(o[2][:, 0])) + _softplus(np.asarray(o[3][:, 0])) for o in out], 0)
    np.testing.assert_allclose(metrics["loss"], ref_loss, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(metrics["reg"], (out[0][1] + out[1][1]) / 2, rtol=1e-5, atol=1e-7)
    assert float(jnp.min(metrics["reg"])) > 0.0
    # diagnostics: mean logits and the logit pass's potential h(s), per side, averaged over the steps
    for name, idx in [("expert_logit", 2), ("policy_logit", 3), ("expert_potential", 4), ("policy_potential", 5)]:
        np.testing.assert_allclose(metrics[name], (out[0][idx][:, 0] + out[1][idx][:, 0]) / 2, rtol=1e-5, atol=1e-6)
    for got, want in zip(jax.tree_util.tree_leaves(new_state.params), jax.tree_util.tree_leaves(params)):
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-6)


def test_cairl_target_potential_per_step_is_the_current_params_h_without_gradient():
    """target="step" (App. D.2): at each of three SGD steps h_bar(s') is h(s') of the params at that step
    (0 at true terminals), a constant for the gradient; the shaping penalty reads the same target. The
    per-update target (the default) gives other params after the first step, so the mode is not ignored."""
    coef, lr = 0.3, 0.5
    net = ShapedRewardNet(H, True)
    objective = _eq7_objective(net, coef)
    make = lambda target: discriminator(reward_discriminator(gamma=GAMMA, gp_coef=0.0, shaping_coef=coef, softplus=True,
                                                             hidden=H, target=target),
                                        optax.sgd(lr), num_steps=3, minibatch_size=1)
    step_est, update_est = make("step"), make("update")
    state = step_est.init(jax.random.PRNGKey(0), _batch(9, (2,)))
    E, P = _pairs(4, 20)
    keys = jax.random.split(jax.random.PRNGKey(1), 4)

    def reference(e, p):
        params, regs = state.params, []
        for _ in range(3):
            *_, hb_e, _ = _eq7_parts(net, params, e)  # the target from the current params
            *_, hb_p, _ = _eq7_parts(net, params, p)
            grads, aux = jax.grad(objective, has_aux=True)(params, e, p, hb_e, hb_p)
            params = jax.tree_util.tree_map(lambda x, g: x - lr * g, params, grads)
            regs.append(aux[1])
        return params, sum(regs) / 3

    @jax.jit
    def run(E, P, keys):
        step = jax.vmap(lambda e, p, k: step_est.update(state, e, p, k))(E, P, keys)
        once = jax.vmap(lambda e, p, k: update_est.update(state, e, p, k))(E, P, keys)
        return step, once, jax.vmap(reference)(E, P)

    (step_state, metrics), (once_state, _), (params, reg) = run(E, P, keys)
    np.testing.assert_allclose(metrics["reg"], reg, rtol=1e-5, atol=1e-7)
    gaps = []
    for got, want, once in zip(*(jax.tree_util.tree_leaves(t) for t in (step_state.params, params, once_state.params))):
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-6)
        gaps.append(float(jnp.max(jnp.abs(got - once))))
    assert max(gaps) > 1e-3
    with pytest.raises(ValueError, match="target"):
        reward_discriminator(gamma=GAMMA, gp_coef=0.0, shaping_coef=coef, target="epoch")


def test_cairl_gradient_penalty_of_r_minus_h_and_activation_penalty():
    """With expert and policy sharing (s, a), the interpolate is that point whatever the mixing weight, so
    reg = shaping + gp_coef ||grad_(s,a) [r_theta(s,a) - h_psi(s)]||^2 computed with jax.grad here,
    + activation_coef (x_E^2 + x_pi^2) / 2 on r_theta's pre-softplus outputs x."""
    gp, coef, act = 0.5, 0.2, 0.4
    est = discriminator(reward_discriminator(gamma=GAMMA, gp_coef=gp, shaping_coef=coef, softplus=True,
                                             activation_coef=act, hidden=H), optax.sgd(0.0), num_steps=1, minibatch_size=1)
    net = ShapedRewardNet(H, True)
    state = est.init(jax.random.PRNGKey(5), _batch(0, (2,)))
    n = 5
    E, P = _pairs(n, 20, same_sa=True)
    keys = jax.random.split(jax.random.PRNGKey(6), n)

    def ref(e, p):
        _, h_e, hb_e, l_e = _eq7_parts(net, state.params, e)
        _, h_p, hb_p, l_p = _eq7_parts(net, state.params, p)
        shaping = 0.5 * coef * ((GAMMA * hb_e - h_e) ** 2 + (GAMMA * hb_p - h_p) ** 2)[0]
        r_minus_h = lambda s, a: (net.apply(state.params, s, a, method=ShapedRewardNet.reward)
                                  - net.apply(state.params, s, method=ShapedRewardNet.potential))[0]
        gs, ga = jax.grad(r_minus_h, argnums=(0, 1))(e.obs, e.action)
        x = lambda b: net.apply(state.params, b.obs, b.action, method=ShapedRewardNet.reward_preactivation)[0]
        activation = act * 0.5 * (x(e) ** 2 + x(p) ** 2)
        return shaping + gp * (jnp.sum(gs**2) + jnp.sum(ga**2)) + activation, l_e[0], l_p[0]

    @jax.jit
    def run(E, P, keys):
        return jax.vmap(lambda e, p, k: est.update(state, e, p, k))(E, P, keys)[1], jax.vmap(ref)(E, P)

    metrics, (reg, l_e, l_p) = run(E, P, keys)
    np.testing.assert_allclose(metrics["reg"], reg, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(metrics["loss"], _softplus(-np.asarray(l_e)) + _softplus(np.asarray(l_p)),
                               rtol=1e-5, atol=1e-6)


# ----------------------------------------------------------------------------- the chain
def test_cairl_chain_annotates_state_logit_and_feeds_updated_d_phi():
    """cairl = chain(state, reward): annotate sets extras["state_logit"] = d_phi(s); the reward
    discriminator's update sees d_phi from the *updated* state discriminator (reward lr 0 here, so its
    loss is the Eq. 7 logistic loss at its init params with d_phi after the state update); the reward is r_theta."""
    est = cairl(optax.adam(5e-2), optax.sgd(0.0), gamma=GAMMA, num_steps=3, minibatch_size=1, gp_coef=1e-3,
                shaping_coef=1e-3, softplus=True, hidden=H)
    d_net, r_net = scalar_mlp(H), ShapedRewardNet(H, True)
    sample = _batch(0, (2,))
    assert sample.extras == {}
    states = est.init(jax.random.PRNGKey(0), sample)
    b = _batch(1, (6,))
    annotated = est.annotate(states, b)
    np.testing.assert_allclose(annotated.extras["state_logit"], d_net.apply(states[0].params, b.obs)[..., 0],
                               rtol=1e-6)
    r = est.reward(states, b)
    np.testing.assert_allclose(r, r_net.apply(states[1].params, b.obs, b.action, method=ShapedRewardNet.reward),
                               rtol=1e-6)
    assert r.shape == (6,) and float(jnp.min(r)) >= 0.0  # softplus r_theta

    n = 4
    E, P = _batch(2, (n, 1), obs_mean=1.0), _batch(3, (n, 1), obs_mean=-1.0)
    keys = jax.random.split(jax.random.PRNGKey(1), n)

    def ref(state_params, e, p):
        d_e = d_net.apply(state_params, e.obs)[..., 0]
        d_p = d_net.apply(state_params, p.obs)[..., 0]
        *_, l_e = _eq7_parts(r_net, states[1].params, e._replace(extras={"state_logit": d_e}))
        *_, l_p = _eq7_parts(r_net, states[1].params, p._replace(extras={"state_logit": d_p}))
        return l_e[0], l_p[0], d_e[0]

    @jax.jit
    def run(E, P, keys):
        new, m = jax.vmap(lambda e, p, k: est.update(states, e, p, k))(E, P, keys)
        return new, m, jax.vmap(ref)(new[0].params, E, P)

    new, m, (l_e, l_p, d_e) = run(E, P, keys)
    assert {"state/loss", "state/reg", "reward/loss", "reward/reg"} <= set(m)
    # the state discriminator did move, so this really distinguishes old from new d_phi
    d_e_old = d_net.apply(states[0].params, E.obs[:, 0])[..., 0]
    assert float(jnp.max(jnp.abs(d_e - d_e_old))) > 1e-3
    np.testing.assert_allclose(m["reward/loss"], _softplus(-np.asarray(l_e)) + _softplus(np.asarray(l_p)),
                               rtol=1e-5, atol=1e-6)
    for a, c in zip(jax.tree_util.tree_leaves(states[1].params), jax.tree_util.tree_leaves(new[1].params)):
        np.testing.assert_array_equal(np.broadcast_to(a, c.shape), c)


def test_with_observation_columns_is_the_inner_estimator_on_those_columns():
    """CAIRL shown columns (4, 1) of a 5-wide observation whose columns 4 and 1 hold a 2-wide batch's obs
    equals CAIRL on that batch: the same params, update (state and metrics), reward and extras;
    annotate hands back all 5 columns; a column past the observation is refused at init."""
    inner = cairl(optax.adam(5e-2), optax.adam(5e-2), gamma=GAMMA, num_steps=2, minibatch_size=2, gp_coef=1e-3,
                  shaping_coef=1e-3, softplus=False, hidden=H)
    est = with_observation_columns(inner, [4, 1])
    rng = np.random.default_rng(7)

    def wide(b):  # [..., 2] -> [..., 5]: obs column 0 at 4, column 1 at 1, noise elsewhere
        def spread(o):
            w = jnp.asarray(rng.normal(size=o.shape[:-1] + (5,)), jnp.float32)
            return w.at[..., 4].set(o[..., 0]).at[..., 1].set(o[..., 1])
        return b._replace(obs=spread(b.obs), next_obs=spread(b.next_obs))

    sample, expert, policy = _batch(0, (4,)), _batch(1, (4,), obs_mean=1.0), _batch(2, (4,), obs_mean=-1.0)
    key = jax.random.PRNGKey(3)
    states, ref_states = est.init(key, wide(sample)), inner.init(key, sample)
    assert_close = lambda a, b: jax.tree_util.tree_map(lambda x, y: np.testing.assert_allclose(x, y, rtol=1e-6), a, b)
    assert_close(states, ref_states)
    (new, m), (ref_new, ref_m) = est.update(states, wide(expert), wide(policy), key), inner.update(
        ref_states, expert, policy, key)
    assert_close((new, m), (ref_new, ref_m))
    np.testing.assert_allclose(est.reward(new, wide(policy)), inner.reward(ref_new, policy), rtol=1e-6)
    annotated = est.annotate(new, wide(policy))
    assert annotated.obs.shape == (4, 5)
    np.testing.assert_allclose(annotated.extras["state_logit"], inner.annotate(ref_new, policy).extras["state_logit"],
                               rtol=1e-6)
    with pytest.raises(ValueError, match="column 4 asked for, but the observation has 2"):
        est.init(key, sample)
    with pytest.raises(ValueError, match="columns must be"):
        with_observation_columns(inner, 0)


# ----------------------------------------------------------------------------- GAIL / FAIRL rewards
def test_gail_reward_is_softplus_of_logit():
    """GAIL reward = -log(1 - D) = softplus(d(s, a)) with d the network's logit."""
    est = gail(optax.adam(1e-3), num_steps=1, minibatch_size=2, gp_coef=0.0, hidden=H)
    state = est.init(jax.random.PRNGKey(0), _batch(0, (2,)))
    b = _batch(1, (9,))
    d = np.asarray(scalar_mlp(H).apply(state.params, jnp.concatenate([b.obs, b.action], -1))[..., 0], np.float64)
    r = np.asarray(est.reward(state, b))
    np.testing.assert_allclose(r, _softplus(d), rtol=1e-5)
    np.testing.assert_allclose(r, -np.log(1 - 1 / (1 + np.exp(-d))), rtol=1e-4)


def test_fairl_reward_clipped_exp_d_times_minus_d():
    """FAIRL reward = clip(exp(d) (-d), -10, 10), finite for huge |d|, also through the estimator."""
    d = np.array([-1e4, -100.0, -20.0, -3.0, -1.0, -0.1, 0.0, 0.5, 1.0, 1.7, 1.8, 2.5, 3.3, 5.0, 50.0, 1e4, 1e30])
    with np.errstate(over="ignore", invalid="ignore"):
        ref = np.clip(np.exp(d) * (-d), -10.0, 10.0)
    got = np.asarray(fairl_reward(jnp.asarray(d, jnp.float32)))
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-6)
    assert got[4] == pytest.approx(math.exp(-1.0), rel=1e-6)  # the maximum of exp(d)(-d)
    # gradient finite at large logits too
    assert bool(jnp.all(jnp.isfinite(jax.grad(lambda x: jnp.sum(fairl_reward(x)))(jnp.asarray(d, jnp.float32)))))

    est = fairl(optax.adam(1e-3), num_steps=1, minibatch_size=2, gp_coef=0.0, hidden=H)
    state = est.init(jax.random.PRNGKey(0), _batch(0, (2,)))
    b = _batch(1, (9,))
    dl = np.asarray(scalar_mlp(H).apply(state.params, jnp.concatenate([b.obs, b.action], -1))[..., 0], np.float64)
    np.testing.assert_allclose(est.reward(state, b), np.clip(np.exp(dl) * (-dl), -10, 10), rtol=1e-5, atol=1e-6)


# ----------------------------------------------------------------------------- absorbing states
def test_with_absorbing_state_reward_and_shapes():
    """r'(s,a,s') = r(s,a,s_a or s') + term gamma/(1-gamma) r(s_a, 0, s_a), with the inner AIRL reward
    f - log pi computed here from the network outputs on hand-built rewritten / self-loop rows."""
    inner = airl(optax.adam(1e-3), gamma=GAMMA, num_steps=2, minibatch_size=4, gp_coef=1e-3, hidden=H)
    est = with_absorbing_state(inner, GAMMA)
    net = ShapedRewardNet(H, False)
    state = jax.jit(est.init)(jax.random.PRNGKey(0), _batch(0, (2,)))
    reward = jax.jit(est.reward)
    # observations grew by one indicator feature
    p = state.params["params"]
    assert p["potential_net"]["Dense_0"]["kernel"].shape == (O + 1, H[0])
    assert p["reward_net"]["Dense_0"]["kernel"].shape == (O + 1 + D, H[0])

    b = _batch(1, (8,), term_p=0.5)
    term = np.asarray(b.terminated)
    assert term.sum() > 0 and (1 - term).sum() > 0
    obs = np.concatenate([np.asarray(b.obs), np.zeros((8, 1))], -1)
    s_a = np.concatenate([np.zeros((8, O)), np.ones((8, 1))], -1)
    nxt = np.where(term[:, None] > 0, s_a, np.concatenate([np.asarray(b.next_obs), np.zeros((8, 1))], -1))

    @jax.jit
    def airl_reward(o, a, o2, lp):  # f - log pi with no termination (the absorbing state is not terminal)
        g = net.apply(state.params, o, a, method=ShapedRewardNet.reward)
        h = net.apply(state.params, o, method=ShapedRewardNet.potential)
        h2 = net.apply(state.params, o2, method=ShapedRewardNet.potential)
        return g + GAMMA * h2 - h - lp

    main = np.asarray(airl_reward(jnp.asarray(obs, jnp.float32), b.action, jnp.asarray(nxt, jnp.float32),
                                  b.log_prob), np.float64)
    loop = np.asarray(airl_reward(jnp.asarray(s_a, jnp.float32), jnp.zeros((8, D)), jnp.asarray(s_a, jnp.float32),
                                  jnp.full((8,), LOG_U)), np.float64)
    got = np.asarray(reward(state, b))
    assert got.shape == (8,)
    np.testing.assert_allclose(got, main + term * GAMMA / (1 - GAMMA) * loop, rtol=1e-4, atol=1e-5)
    # non-terminated rows: no loop term
    np.testing.assert_allclose(got[term == 0], main[term == 0], rtol=1e-5, atol=1e-6)
    # flipping one row's termination changes only that row
    i = int(np.flatnonzero(term == 0)[0])
    flipped = b._replace(terminated=b.terminated.at[i].set(1.0))
    got2 = np.asarray(reward(state, flipped))
    np.testing.assert_allclose(np.delete(got2, i), np.delete(got, i), rtol=1e-6)
    assert abs(got2[i] - got[i]) > 1e-4





def test_discriminator_regularisers_read_and_differentiate_through_logit_extras():
    """logits may return (logits, extras); a regulariser on those extras trains the network exactly
    as one that recomputes the same quantity itself."""
    from cairl_jax.estimators.base import Discriminator

    net = scalar_mlp(H)
    init = lambda key, sample: net.init(key, sample.obs)
    plain = lambda params, b: net.apply(params, b.obs)[..., 0]
    with_extra = lambda params, b: (plain(params, b), {"out": plain(params, b)})
    square_recomputed = lambda params, e, p, key: 0.3 * jnp.mean(plain(params, e) ** 2 + plain(params, p) ** 2)
    square_from_extras = lambda params, e, p, key: 0.3 * jnp.mean(e.extras["out"] ** 2 + p.extras["out"] ** 2)
    expert, policy = _batch(0, (16,), obs_mean=0.5), _batch(1, (16,), obs_mean=-0.5)
    states = []
    for logits, reg in [(plain, square_recomputed), (with_extra, square_from_extras), (plain, None)]:
        parts = Discriminator(init, logits, plain, regularisers=() if reg is None else (reg,))
        est = discriminator(parts, optax.sgd(0.1), num_steps=3, minibatch_size=8)
        s0 = est.init(jax.random.PRNGKey(0), expert)
        states.append(est.update(s0, expert, policy, jax.random.PRNGKey(1)))
    (a, ma), (b, mb), (c, _) = states
    for x, y, z in zip(jax.tree_util.tree_leaves(a.params), jax.tree_util.tree_leaves(b.params),
                       jax.tree_util.tree_leaves(c.params)):
        np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-7)
    assert float(ma["reg"]) == pytest.approx(float(mb["reg"]), rel=1e-5) and float(ma["reg"]) > 0
    # ... and the penalty does change the update (else the comparison above proves nothing)
    assert any(float(jnp.max(jnp.abs(x - z))) > 1e-4
               for x, z in zip(jax.tree_util.tree_leaves(a.params), jax.tree_util.tree_leaves(c.params)))
