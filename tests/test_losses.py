"""Loss pieces against closed forms and plain Python / NumPy references."""
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cairl_jax import losses, ppo


def _sigmoid(x):
    return 1.0 / (1.0 + np.exp(-np.asarray(x, np.float64)))


# ----------------------------------------------------------------------------- logistic loss
def test_logistic_loss_closed_form():
    """L = mean(-log sigmoid(l_E)) + mean(-log(1 - sigmoid(l_pi)))."""
    le = np.array([-3.0, -0.5, 0.0, 1.0, 4.0], np.float32)
    lp = np.array([-2.0, 0.3, 2.5], np.float32)
    ref = np.mean(-np.log(_sigmoid(le))) + np.mean(-np.log(1 - _sigmoid(lp)))
    assert float(losses.logistic_loss(jnp.asarray(le), jnp.asarray(lp))) == pytest.approx(ref, rel=1e-5)
    # log 2 + log 2 at zero logits
    assert float(losses.logistic_loss(jnp.zeros(4), jnp.zeros(3))) == pytest.approx(2 * math.log(2), rel=1e-6)


def test_logistic_loss_weighted():
    """Weighted means sum(w l) / sum(w) on each side; zero-weight rows are ignored."""
    le = np.array([-1.0, 0.5, 2.0], np.float32)
    we = np.array([1.0, 0.0, 3.0], np.float32)
    lp = np.array([0.2, -4.0], np.float32)
    wp = np.array([0.5, 0.5], np.float32)
    ce = -np.log(_sigmoid(le))
    cp = -np.log(1 - _sigmoid(lp))
    ref = np.sum(we * ce) / np.sum(we) + np.sum(wp * cp) / np.sum(wp)
    got = losses.logistic_loss(*(jnp.asarray(v) for v in (le, lp, we, wp)))
    assert float(got) == pytest.approx(ref, rel=1e-5)
    # dropping the zero-weight row gives the same
    assert float(got) == pytest.approx(float(losses.logistic_loss(jnp.asarray(le[[0, 2]]), jnp.asarray(lp),
                                                                   jnp.asarray(we[[0, 2]]))), rel=1e-6)


def test_logistic_loss_is_finite_for_extreme_logits():
    """No overflow for |l| = 1e4: the loss is ~|l| for the wrong sign and ~0 for the right one."""
    got = float(losses.logistic_loss(jnp.array([-1e4]), jnp.array([-1e4])))
    assert got == pytest.approx(1e4, rel=1e-6)


# ----------------------------------------------------------------------------- gradient penalty
def test_gradient_penalty_linear_logit_is_coef_norm_w_squared():
    """l(x) = x @ w has grad w everywhere, so GP = coef ||w||^2 whatever the mix."""
    rng = np.random.default_rng(0)
    w = rng.normal(size=(4,)).astype(np.float32)
    xe = jnp.asarray(rng.normal(size=(7, 4)), jnp.float32)
    xp = jnp.asarray(rng.normal(size=(7, 4)), jnp.float32)
    for seed in (0, 1):
        gp = losses.gradient_penalty(lambda x: x @ jnp.asarray(w), xe, xp, jax.random.PRNGKey(seed), 0.3)
        assert float(gp) == pytest.approx(0.3 * float(np.sum(w.astype(np.float64) ** 2)), rel=1e-5)


def test_one_centred_gradient_penalty_linear_logit_is_coef_norm_w_minus_one_squared():
    """WGAN-GP's form: l(x) = x @ w, GP = coef (||w|| - 1)^2; zero at ||w|| = 1, where the zero-centred
    one is coef."""
    rng = np.random.default_rng(1)
    xe, xp = (jnp.asarray(rng.normal(size=(5, 3)), jnp.float32) for _ in range(2))
    for w in (np.array([3.0, 0.0, 4.0]), np.array([0.6, 0.8, 0.0])):
        gp = losses.gradient_penalty(lambda x: x @ jnp.asarray(w, jnp.float32), xe, xp, jax.random.PRNGKey(0), 0.5,
                                     centre=1.0)
        assert float(gp) == pytest.approx(0.5 * (np.linalg.norm(w) - 1.0) ** 2, rel=1e-5, abs=1e-6)
    zero = losses.gradient_penalty(lambda x: x @ jnp.asarray([0.6, 0.8, 0.0]), xe, xp, jax.random.PRNGKey(0), 0.5)
    assert float(zero) == pytest.approx(0.5, rel=1e-5)


def test_gradient_penalty_linear_on_pytree_inputs():
    """Pytree inputs (obs, action): l = obs @ w1 + action @ w2 -> GP = coef (||w1||^2 + ||w2||^2)."""
    rng = np.random.default_rng(1)
    w1, w2 = rng.normal(size=(3,)), rng.normal(size=(2,))
    xe = (jnp.asarray(rng.normal(size=(5, 3)), jnp.float32), jnp.asarray(rng.normal(size=(5, 2)), jnp.float32))
    xp = (jnp.asarray(rng.normal(size=(5, 3)), jnp.float32), jnp.asarray(rng.normal(size=(5, 2)), jnp.float32))
    fn = lambda x: x[0] @ jnp.asarray(w1, jnp.float32) + x[1] @ jnp.asarray(w2, jnp.float32)
    gp = losses.gradient_penalty(fn, xe, xp, jax.random.PRNGKey(3), 2.0)
    assert float(gp) == pytest.approx(2.0 * (np.sum(w1**2) + np.sum(w2**2)), rel=1e-5)


def test_gradient_penalty_quadratic_logit_matches_analytic_gradient():
    """l(x) = sum(x^2): grad = 2 x_mix per row, x_mix = e xE + (1-e) xpi with e = uniform(key, (n,))."""
    rng = np.random.default_rng(2)
    n = 9
    xe = rng.normal(size=(n, 3)).astype(np.float32)
    xp = rng.normal(size=(n, 3)).astype(np.float32)
    key = jax.random.PRNGKey(42)
    e = np.asarray(jax.random.uniform(key, (n,)), np.float64)[:, None]
    mix = e * xe + (1 - e) * xp
    ref = 0.5 * np.mean(np.sum((2 * mix) ** 2, axis=-1))
    gp = losses.gradient_penalty(lambda x: jnp.sum(x**2, axis=-1), jnp.asarray(xe), jnp.asarray(xp), key, 0.5)
    assert float(gp) == pytest.approx(ref, rel=1e-5)


def test_input_gradient_penalty_quadratic_is_at_the_points():
    """fn(x) = sum(x^3): grad = 3 x^2 per row, taken at x itself (no interpolation)."""
    x = np.random.default_rng(5).normal(size=(6, 3)).astype(np.float32)
    ref = 0.2 * np.mean(np.sum((3 * x.astype(np.float64) ** 2) ** 2, axis=-1))
    gp = losses.input_gradient_penalty(lambda v: jnp.sum(v**3, axis=-1), jnp.asarray(x), 0.2)
    assert float(gp) == pytest.approx(ref, rel=1e-5)


def test_penalties_take_their_means_under_row_weights():
    """A weighted penalty is the weighted mean of the per-row terms, so a zero-weight row (an absorbing
    self-loop of no termination) adds nothing: input GP (both centres), activation, and the estimators'
    gradient penalty under the product of the paired rows' weights."""
    from cairl_jax.estimators.base import gradient_penalty as gp_regulariser
    from cairl_jax.estimators.base import pair_weight, with_extras
    from cairl_jax.types import zero_transitions

    x = np.random.default_rng(8).normal(size=(5, 3)).astype(np.float32)
    w = np.array([1.0, 0.0, 2.0, 0.0, 1.0], np.float32)
    norms = np.sqrt(np.sum((2 * x.astype(np.float64)) ** 2, axis=-1))  # fn = sum(x^2): grad 2x
    for centre, per_row in [(0.0, norms ** 2), (1.0, (norms - 1) ** 2)]:
        got = losses.input_gradient_penalty(lambda v: jnp.sum(v**2, axis=-1), jnp.asarray(x), 0.3, centre, jnp.asarray(w))
        assert float(got) == pytest.approx(0.3 * np.sum(w * per_row) / np.sum(w), rel=1e-5)
    xe, xp = np.array([1.0, -2.0, 5.0], np.float32), np.array([-6.0, 0.5], np.float32)
    we, wp = np.array([1.0, 1.0, 0.0], np.float32), np.array([0.0, 2.0], np.float32)
    got = losses.activation_penalty(jnp.asarray(xe), jnp.asarray(xp), 0.4, jnp.asarray(we), jnp.asarray(wp))
    assert float(got) == pytest.approx(0.4 * 0.5 * (np.mean(xe[:2] ** 2) + 0.25), rel=1e-6)
    rows = zero_transitions(5, 3, 1)
    expert = with_extras(rows._replace(obs=jnp.asarray(x)), weight=jnp.asarray(w))
    policy = rows._replace(obs=jnp.asarray(-x))
    assert pair_weight(rows, rows) is None
    np.testing.assert_array_equal(pair_weight(expert, policy), w)
    reg = gp_regulariser(lambda b: b.obs, lambda params, obs: jnp.sum(obs ** 2, axis=-1), 0.3)
    key = jax.random.PRNGKey(2)
    e = np.asarray(jax.random.uniform(key, (5,)), np.float64)[:, None]
    mix_norms = np.sum((2 * (e * x + (1 - e) * -x)) ** 2, axis=-1)
    assert float(reg(None, expert, policy, key)) == pytest.approx(0.3 * np.sum(w * mix_norms) / np.sum(w), rel=1e-5)


def test_ppo_loss_adds_the_value_gradient_penalty():
    """V(s) = s.w: the value GP is coef * ||w||^2, and the loss grows by exactly that."""
    from cairl_jax.networks import tanh_gaussian_policy

    rng = np.random.default_rng(6)
    obs = jnp.asarray(rng.normal(size=(8, 3)), jnp.float32)
    w = jnp.asarray([1.0, -2.0, 0.5])
    policy = tanh_gaussian_policy(2, (8,))
    params = {"policy": policy.init(jax.random.PRNGKey(0), 3), "value": w}
    action = jnp.zeros((8, 2))
    batch = ppo.PPOBatch(obs, action, policy.log_prob(params["policy"], obs, action), jnp.ones(8), jnp.zeros(8),
                         jnp.zeros(8))
    value_apply = lambda v, s: (s @ v)[..., None]
    base, _ = ppo.ppo_loss(params, policy, value_apply, batch, 0.2, 0.5)
    with_gp, m = ppo.ppo_loss(params, policy, value_apply, batch, 0.2, 0.5, 0.1)
    assert float(m["value_gp"]) == pytest.approx(0.1 * 5.25, rel=1e-5)
    assert float(with_gp - base) == pytest.approx(0.1 * 5.25, rel=1e-4)


def test_gradient_penalty_mix_broadcasts_per_row_for_3d_inputs():
    """For 3-D inputs [n, 2, 2] the mixing weight broadcasts per row: GP of sum(x^2) is still 4 E||x_mix||^2."""
    rng = np.random.default_rng(3)
    n = 4
    xe = rng.normal(size=(n, 2, 2)).astype(np.float32)
    xp = rng.normal(size=(n, 2, 2)).astype(np.float32)
    key = jax.random.PRNGKey(7)
    e = np.asarray(jax.random.uniform(key, (n,)), np.float64)[:, None, None]
    mix = e * xe + (1 - e) * xp
    ref = np.mean(np.sum((2 * mix).reshape(n, -1) ** 2, axis=-1))
    gp = losses.gradient_penalty(lambda x: jnp.sum(x**2, axis=(1, 2)), jnp.asarray(xe), jnp.asarray(xp), key, 1.0)
    assert float(gp) == pytest.approx(ref, rel=1e-5)


# ----------------------------------------------------------------------------- shaping / target
def test_activation_penalty_closed_form_and_gradient():
    """coef/2 * (mean x_E^2 + mean x_pi^2); its gradient 2 coef x / (2 n) points back towards 0."""
    xe = np.array([1.0, -2.0], np.float32)
    xp = np.array([-6.0, 0.5, 3.0], np.float32)
    c = 0.3
    ref = c * 0.5 * (np.mean(xe ** 2) + np.mean(xp ** 2))
    assert float(losses.activation_penalty(jnp.asarray(xe), jnp.asarray(xp), c)) == pytest.approx(ref, rel=1e-6)
    g = jax.grad(lambda x: losses.activation_penalty(jnp.asarray(xe), x, c))(jnp.asarray(xp))
    np.testing.assert_allclose(np.asarray(g), c * xp / len(xp), rtol=1e-6)


def test_shaping_penalty_closed_form():
    """coef * mean((gamma h_bar' - h)^2), and the weighted version."""
    h = np.array([0.5, -1.0, 2.0], np.float32)
    hn = np.array([1.0, 0.0, -0.5], np.float32)
    g, c = 0.9, 0.7
    ref = c * np.mean((g * hn - h) ** 2)
    assert float(losses.shaping_penalty(jnp.asarray(h), jnp.asarray(hn), g, c)) == pytest.approx(ref, rel=1e-5)
    w = np.array([0.0, 1.0, 2.0], np.float32)
    refw = c * np.sum(w * (g * hn - h) ** 2) / np.sum(w)
    got = losses.shaping_penalty(jnp.asarray(h), jnp.asarray(hn), g, c, jnp.asarray(w))
    assert float(got) == pytest.approx(refw, rel=1e-5)


def test_target_potential_zero_at_terminals_and_stop_gradient():
    """h_bar = 0 where terminated, h(s') elsewhere, and no gradient flows through it."""
    h_next = jnp.array([1.5, -2.0, 3.0, 0.7])
    term = jnp.array([0.0, 1.0, 0.0, 1.0])
    np.testing.assert_allclose(losses.target_potential(h_next, term), [1.5, 0.0, 3.0, 0.0])
    grad = jax.grad(lambda hn: jnp.sum(losses.target_potential(hn, term) ** 2 + 0.0 * hn))(h_next)
    np.testing.assert_allclose(grad, 0.0)
    # a parameter-dependent potential: d/dtheta of sum(h_bar(theta)) is zero even on non-terminal rows
    g_theta = jax.grad(lambda th: jnp.sum(losses.target_potential(th * h_next, term)))(2.0)
    assert float(g_theta) == 0.0


# ----------------------------------------------------------------------------- GAE
def _gae_loop(r, v, nv, term, trunc, gamma, lam):
    """Plain Python reference: per env, walk back; term -> no bootstrap; term or trunc -> cut recursion."""
    T, B = r.shape
    adv = np.zeros((T, B))
    for b in range(B):
        running = 0.0
        for t in reversed(range(T)):
            boot = 0.0 if term[t, b] else nv[t, b]
            delta = r[t, b] + gamma * boot - v[t, b]
            if term[t, b] or trunc[t, b]:
                running = delta
            else:
                running = delta + gamma * lam * running
            adv[t, b] = running
    return adv, adv + v


def test_gae_matches_python_loop_with_terminations_and_truncations():
    """Random [T, B] rollout with both kinds of episode ends, against the loop reference."""
    rng = np.random.default_rng(0)
    T, B = 13, 5
    r = rng.normal(size=(T, B))
    v = rng.normal(size=(T, B))
    nv = rng.normal(size=(T, B))
    u = rng.uniform(size=(T, B))
    term = (u < 0.15).astype(np.float64)
    trunc = ((u >= 0.15) & (u < 0.3)).astype(np.float64)
    assert term.sum() > 0 and trunc.sum() > 0
    gamma, lam = 0.97, 0.9
    adv, tgt = losses.gae(*(jnp.asarray(x, jnp.float32) for x in (r, v, nv, term, trunc)), gamma, lam)
    ref_adv, ref_tgt = _gae_loop(r, v, nv, term, trunc, gamma, lam)
    np.testing.assert_allclose(adv, ref_adv, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(tgt, ref_tgt, rtol=1e-5, atol=1e-5)


def test_gae_hand_computed_tiny_case():
    """T = 3, B = 1; step 0 truncated (bootstraps, cuts), step 2 terminated (no bootstrap)."""
    r = np.array([[1.0], [2.0], [3.0]])
    v = np.array([[0.5], [1.0], [1.5]])
    nv = np.array([[4.0], [2.0], [9.0]])
    term = np.array([[0.0], [0.0], [1.0]])
    trunc = np.array([[1.0], [0.0], [0.0]])
    g, lam = 0.5, 0.5
    a2 = 3.0 - 1.5                          # 1.5: terminal, V(s') ignored
    a1 = (2.0 + g * 2.0 - 1.0) + g * lam * a2   # 2.0 + 0.375 = 2.375
    a0 = 1.0 + g * 4.0 - 0.5                # 2.5: truncated, bootstraps, does not see a1
    adv, tgt = losses.gae(*(jnp.asarray(x, jnp.float32) for x in (r, v, nv, term, trunc)), g, lam)
    np.testing.assert_allclose(adv[:, 0], [a0, a1, a2], rtol=1e-6)
    np.testing.assert_allclose(tgt[:, 0], [a0 + 0.5, a1 + 1.0, a2 + 1.5], rtol=1e-6)


# ----------------------------------------------------------------------------- PPO
def test_ppo_clip_objective_against_numpy():
    """min(rho A, clip(rho) A) for ratios inside / above / below the range, both advantage signs."""
    eps = 0.2
    ratios = np.array([1.0, 1.1, 1.5, 0.5, 0.9, 1.5, 0.5, 0.85])
    adv = np.array([1.0, 2.0, 1.0, 1.0, -1.0, -2.0, -1.0, 3.0])
    old = np.array([-1.0, 0.3, -2.0, 0.0, 1.0, -0.5, 0.2, -1.2])
    new = old + np.log(ratios)
    per_row = np.array([min(rho * A, min(max(rho, 1 - eps), 1 + eps) * A) for rho, A in zip(ratios, adv)])
    # spot-check the cases by hand: +A above range clips to 1.2, -A below range clips to 0.8
    assert per_row[2] == pytest.approx(1.2) and per_row[6] == pytest.approx(-0.8)
    assert per_row[3] == pytest.approx(0.5) and per_row[5] == pytest.approx(-3.0)  # unclipped (pessimistic) side
    got = losses.ppo_clip_objective(*(jnp.asarray(x, jnp.float32) for x in (new, old, adv)), eps)
    assert float(got) == pytest.approx(per_row.mean(), rel=1e-5)


def test_ppo_clip_gradient_vanishes_outside_range():
    """d/dlogpi is zero where the clip binds in the advantage's favour and rho A elsewhere."""
    old = jnp.zeros(4)
    new = jnp.log(jnp.array([1.5, 0.5, 1.1, 0.5]))
    adv = jnp.array([1.0, -1.0, 1.0, 1.0])
    g = jax.grad(lambda lp: losses.ppo_clip_objective(lp, old, adv, 0.2))(new)
    np.testing.assert_allclose(g, np.array([0.0, 0.0, 1.1, 0.5]) / 4, rtol=1e-5, atol=1e-7)


def test_kl_advantages():
    """A - alpha unnormalised; normalised = (A - mean - alpha) / std, whose mean is -alpha / std(A)."""
    rng = np.random.default_rng(5)
    A = rng.normal(2.0, 3.0, size=(50,)).astype(np.float32)
    alpha = 0.7
    np.testing.assert_allclose(losses.kl_advantages(jnp.asarray(A), alpha, False), A - alpha, rtol=1e-6)
    out = np.asarray(losses.kl_advantages(jnp.asarray(A), alpha, True), np.float64)
    sd = np.std(A.astype(np.float64))
    np.testing.assert_allclose(out, (A - A.mean() - alpha) / sd, rtol=1e-4, atol=1e-5)
    assert out.mean() == pytest.approx(-alpha / sd, rel=1e-3)
    assert out.std() == pytest.approx(1.0, rel=1e-4)
    # alpha = 0 gives plain standardisation
    z = np.asarray(losses.kl_advantages(jnp.asarray(A), 0.0, True))
    assert abs(z.mean()) < 1e-5


def test_policy_regularisers_closed_form():
    """kl_to_uniform: alpha (r - log pi + log u), shift alpha; entropy_bonus: alpha (r - log pi), shift
    alpha; no_regulariser: alpha r, shift 0. The uniform policy pays no KL."""
    from cairl_jax.methods import entropy_bonus, kl_to_uniform, no_regulariser

    r = jnp.array([[1.0, -2.0], [0.5, 3.0]])
    lp = jnp.array([[-1.0, 0.5], [2.0, -3.0]])
    alpha, log_u = 0.5, -2 * math.log(2)
    rn, lpn = np.asarray(r), np.asarray(lp)
    for fn, want, shift in [(kl_to_uniform, alpha * rn - alpha * lpn + alpha * log_u, alpha),
                            (entropy_bonus, alpha * rn - alpha * lpn, alpha), (no_regulariser, alpha * rn, 0.0)]:
        got, got_shift = fn(r, lp, alpha, log_u)
        np.testing.assert_allclose(got, want, rtol=1e-6)
        assert float(got_shift) == shift, fn.__name__
    np.testing.assert_allclose(kl_to_uniform(r, jnp.full_like(lp, log_u), alpha, log_u)[0], alpha * rn, rtol=1e-6)


def test_weighted_mean():
    """sum(w x)/sum(w); all-zero weights give 0, not NaN."""
    x = jnp.array([1.0, 2.0, 4.0])
    assert float(losses.weighted_mean(x)) == pytest.approx(7 / 3)
    assert float(losses.weighted_mean(x, jnp.array([1.0, 0.0, 1.0]))) == pytest.approx(2.5)
    assert float(losses.weighted_mean(x, jnp.zeros(3))) == 0.0


def test_minibatch_size_rounds_large_minibatches_to_gemm_rows():
    from cairl_jax import ppo

    # hopper at 32768 envs x 16 steps in 5 minibatches: 104857 -> 104832 = 819 x 128 (25 rows fewer)
    assert ppo.minibatch_size(32768 * 16, 5) == 104832 == 819 * ppo.GEMM_ROWS
    assert ppo.minibatch_size(2048 * 16, 5) == 6528  # 6553 -> 51 x 128
    assert ppo.minibatch_size(40 * 128, 1) == 40 * 128  # already a multiple: unchanged
    # below 32 x 128 rows rounding could drop more than 1/32 of them: left as n // k
    assert ppo.minibatch_size(4095, 1) == 4095 and ppo.minibatch_size(1000, 5) == 200
    for n in (4096, 5000, 70001, 524288):
        for k in (1, 2, 5):
            mb = ppo.minibatch_size(n, k)
            assert mb <= n // k and n // k - mb < ppo.GEMM_ROWS and (mb < 32 * 128 or mb % 128 == 0)


def test_value_loss_plain_and_ppo2_clipped():
    """Plain: mean (V - t)^2. Clipped (PPO2): mean max((V - t)^2, (V_old + clip(V - V_old, -eps, eps) - t)^2),
    checked row by row against values worked out by hand (eps = 0.2)."""
    v = jnp.asarray([1.0, 1.0, 0.0, 0.5])
    old = jnp.asarray([0.0, 0.9, 0.0, 0.5])
    t = jnp.asarray([1.0, 0.0, 2.0, -1.0])
    # row 0: V moved 1.0 from V_old, clipped to 0.2: max(0, (0.2 - 1)^2) = 0.64
    # row 1: moved 0.1 (inside the clip): max(1, 1) = 1;  row 2: no move: 4;  row 3: no move: 2.25
    assert float(ppo.value_loss(v, t, old)) == pytest.approx((0.0 + 1.0 + 4.0 + 2.25) / 4)
    assert float(ppo.value_loss(v, t, old, 0.2)) == pytest.approx((0.64 + 1.0 + 4.0 + 2.25) / 4)
    # the clipped term never lowers the loss, and it stops the gradient of a row that moved too far
    grad = jax.grad(lambda x: ppo.value_loss(x, t, old, 0.2))(v)
    assert float(grad[0]) == 0.0 and float(grad[1]) == pytest.approx(2 * 1.0 / 4)


def test_ppo_clip_objective_stays_finite_where_the_ratio_would_overflow():
    """A row whose log-density rose by 200 (exp overflows float32 past 88) with A < 0: the value and the
    gradient stay finite, and that row adds no gradient; the other rows' gradients are as without it."""
    old = jnp.asarray([0.0, 0.0, 0.0])
    new = jnp.asarray([200.0, 0.05, -0.05])
    adv = jnp.asarray([-1.0, 2.0, -3.0])
    value, grad = jax.value_and_grad(lambda lp: losses.ppo_clip_objective(lp, old, adv, 0.2))(new)
    assert bool(jnp.isfinite(value)) and bool(jnp.all(jnp.isfinite(grad)))
    assert float(value) == pytest.approx((-np.exp(20.0) + 2 * np.exp(0.05) - 3 * np.exp(-0.05)) / 3, rel=1e-5)
    np.testing.assert_allclose(grad, [0.0, 2 * np.exp(0.05) / 3, -3 * np.exp(-0.05) / 3], rtol=1e-5)


def test_ppo_optimizer_takes_its_adam_betas():
    """Two steps of ppo.optimizer on fixed gradients against Adam's recursion (eps 1e-8, no clip hit):
    Table 3's betas (0, 0.99) and Adam's own (0.9, 0.999) give the same first step and different second ones."""
    from cairl_jax.config import PPO_ADAM_BETAS

    lr, grads = 1e-2, [jnp.array([0.1, -0.2]), jnp.array([0.3, 0.05])]
    seconds = {}
    for name, (b1, b2) in PPO_ADAM_BETAS.items():
        opt = ppo.optimizer(lr, max_grad_norm=10.0, betas=(b1, b2))
        params, state = jnp.zeros(2), opt.init(jnp.zeros(2))
        m, v = np.zeros(2), np.zeros(2)
        for t, g in enumerate(grads, start=1):
            updates, state = opt.update(g, state, params)
            params = params + updates
            m, v = b1 * m + (1 - b1) * np.asarray(g), b2 * v + (1 - b2) * np.asarray(g) ** 2
            step = -lr * (m / (1 - b1**t)) / (np.sqrt(v / (1 - b2**t)) + 1e-8)
            np.testing.assert_allclose(updates, step, rtol=1e-4)
        seconds[name] = np.asarray(updates)
    assert np.abs(seconds["table3"] - seconds["standard"]).max() > 1e-4
