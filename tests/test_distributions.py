"""Tanh-squashed Gaussian / GMM densities against float64 NumPy references, and the policies."""
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cairl_jax import distributions as dist
from cairl_jax.networks import tanh_gaussian_policy, tanh_gmm_policy


# Compiled once per shape (op-by-op dispatch would compile every primitive separately).
gauss_log_prob = jax.jit(dist.tanh_gaussian_log_prob)
gauss_sample = jax.jit(dist.tanh_gaussian_sample)
gmm_log_prob = jax.jit(dist.tanh_gmm_log_prob)
gmm_sample = jax.jit(dist.tanh_gmm_sample)


# ----------------------------------------------------------------------------- references
def _np_normal_logpdf(x, mean, std):
    return -0.5 * ((x - mean) / std) ** 2 - np.log(std) - 0.5 * np.log(2 * np.pi)


def _np_tanh_gauss_logp(mean, log_std, a):
    """log N(atanh a; mean, std) - sum log(1 - a^2), float64, summed over the last axis."""
    a = np.asarray(a, np.float64)
    x = np.arctanh(a)
    std = np.exp(np.asarray(log_std, np.float64))
    return np.sum(_np_normal_logpdf(x, np.asarray(mean, np.float64), std) - np.log1p(-a * a), axis=-1)


def _np_tanh_gmm_logp(logits, means, log_stds, a):
    """Loop over rows and components: log sum_k w_k prod_i N(x_i; mu_ki, s_ki) - sum log(1 - a^2)."""
    logits, means, log_stds, a = (np.asarray(v, np.float64) for v in (logits, means, log_stds, a))
    out = []
    for b in range(a.shape[0]):
        w = np.exp(logits[b] - logits[b].max())
        w = w / w.sum()
        x = np.arctanh(a[b])
        dens = 0.0
        for k in range(logits.shape[-1]):
            comp = 1.0
            for i in range(a.shape[-1]):
                s = np.exp(log_stds[b, k, i])
                comp *= math.exp(-0.5 * ((x[i] - means[b, k, i]) / s) ** 2) / (s * math.sqrt(2 * math.pi))
            dens += w[k] * comp
        out.append(math.log(dens) - np.sum(np.log1p(-a[b] ** 2)))
    return np.array(out)


def _rng(seed=0):
    return np.random.default_rng(seed)


# ----------------------------------------------------------------------------- tanh-Gaussian
def test_tanh_gaussian_log_prob_matches_change_of_variables():
    """log_prob(a) == log N(atanh a) - sum log(1 - a^2) for interior actions (|a| <= 0.95)."""
    rng = _rng(0)
    B, d = 64, 3
    mean = rng.normal(0, 1, (B, d)).astype(np.float32)
    log_std = rng.uniform(-1.5, 0.7, (B, d)).astype(np.float32)
    a = rng.uniform(-0.95, 0.95, (B, d)).astype(np.float32)
    got = np.asarray(gauss_log_prob(jnp.asarray(mean), jnp.asarray(log_std), jnp.asarray(a)))
    ref = _np_tanh_gauss_logp(mean, log_std, a)
    assert got.shape == (B,)
    np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-3)


@pytest.mark.parametrize("mean,log_std", [(0.0, 0.0), (0.7, -0.5), (-1.2, -1.0), (2.0, -0.3)])
def test_tanh_gaussian_1d_density_integrates_to_one(mean, log_std):
    """int_{-1}^{1} p(a) da = 1, by trapezoid quadrature in atanh space (da = (1 - tanh^2 x) dx)."""
    x = np.linspace(-8.0, 8.0, 40001)
    a = np.tanh(x)
    keep = np.abs(a) < 1 - 2e-5  # stay inside the library's clip; mass outside is < 1e-9 here
    x, a = x[keep], a[keep]
    logp = np.asarray(gauss_log_prob(jnp.full((x.size, 1), mean), jnp.full((x.size, 1), log_std),
                                                  jnp.asarray(a[:, None], jnp.float32)))
    jac = 1.0 / np.cosh(x) ** 2
    total = np.trapezoid(np.exp(logp) * jac, x)
    assert abs(total - 1.0) < 2e-3, total


def test_tanh_gaussian_1d_density_integrates_to_one_in_action_space():
    """Same normalisation check, quadrature directly on a fine a-grid in (-1, 1)."""
    a = np.linspace(-1 + 1e-5, 1 - 1e-5, 200001)
    logp = np.asarray(gauss_log_prob(jnp.full((a.size, 1), 0.3), jnp.full((a.size, 1), -0.5),
                                                  jnp.asarray(a[:, None], jnp.float32)))
    assert abs(np.trapezoid(np.exp(logp), a) - 1.0) < 2e-3


def test_log_prob_finite_at_box_bounds():
    """Actions exactly at +-1 (an expert's clipped action) get a finite log-density."""
    a = jnp.array([[1.0, -1.0], [1.0, 1.0], [-1.0, 0.0]])
    lg = gauss_log_prob(jnp.zeros((3, 2)), jnp.zeros((3, 2)), a)
    assert lg.shape == (3,) and bool(jnp.all(jnp.isfinite(lg)))
    gm = gmm_log_prob(jnp.zeros((3, 2)), jnp.zeros((3, 2, 2)), jnp.zeros((3, 2, 2)), a)
    assert gm.shape == (3,) and bool(jnp.all(jnp.isfinite(gm)))
    # gradients w.r.t. the distribution parameters stay finite as well
    g = jax.grad(lambda m: jnp.sum(gauss_log_prob(m, jnp.zeros((3, 2)), a)))(jnp.zeros((3, 2)))
    assert bool(jnp.all(jnp.isfinite(g)))


def test_tanh_gaussian_samples_in_box_and_entropy_matches_monte_carlo():
    """Samples lie in [-1, 1]; mean sampled log_prob ~ E[log N(x) - sum log(1-tanh^2 x)] (NumPy MC)."""
    n, d = 20000, 2
    mean = np.array([0.4, -1.0], np.float32)
    log_std = np.array([-0.3, 0.2], np.float32)
    a, lp = gauss_sample(jax.random.PRNGKey(3), jnp.broadcast_to(mean, (n, d)),
                                      jnp.broadcast_to(log_std, (n, d)))
    a, lp = np.asarray(a), np.asarray(lp)
    assert a.shape == (n, d) and lp.shape == (n,)
    assert np.all(np.abs(a) <= 1.0) and np.all(np.isfinite(lp))
    x = _rng(1).normal(mean, np.exp(log_std), (200000, d))
    ref = np.sum(_np_normal_logpdf(x, mean, np.exp(log_std)) - 2 * (np.log(2) - x - np.logaddexp(0, -2 * x)), -1)
    se = np.std(ref) / math.sqrt(n)
    assert abs(lp.mean() - ref.mean()) < 5 * se + 1e-3, (lp.mean(), ref.mean(), se)


def test_sampled_log_prob_equals_reevaluated_log_prob():
    """The log_prob returned with a sample equals log_prob evaluated on that action (Gaussian and GMM)."""
    key = jax.random.PRNGKey(5)
    n, d, k = 512, 2, 3
    mean = 2.0 * jax.random.normal(key, (n, d))
    log_std = jnp.full((n, d), 0.5)
    a, lp = gauss_sample(jax.random.PRNGKey(6), mean, log_std)
    np.testing.assert_allclose(lp, gauss_log_prob(mean, log_std, a), rtol=1e-5, atol=1e-5)
    logits = jax.random.normal(jax.random.PRNGKey(7), (n, k))
    means = 2.0 * jax.random.normal(jax.random.PRNGKey(8), (n, k, d))
    log_stds = jnp.full((n, k, d), -0.5)
    a, lp = gmm_sample(jax.random.PRNGKey(9), logits, means, log_stds)
    assert bool(jnp.all(jnp.abs(a) <= 1.0)) and bool(jnp.all(jnp.isfinite(lp)))
    np.testing.assert_allclose(lp, gmm_log_prob(logits, means, log_stds, a), rtol=1e-5, atol=1e-5)


# ----------------------------------------------------------------------------- tanh-GMM
def test_tanh_gmm_log_prob_matches_component_loop():
    """GMM log_prob == log sum_k w_k N(atanh a; mu_k, s_k) - sum log(1 - a^2), NumPy loop reference."""
    rng = _rng(2)
    B, K, d = 16, 3, 2
    logits = rng.normal(0, 1.5, (B, K)).astype(np.float32)
    means = rng.normal(0, 1, (B, K, d)).astype(np.float32)
    log_stds = rng.uniform(-1.0, 0.5, (B, K, d)).astype(np.float32)
    a = rng.uniform(-0.95, 0.95, (B, d)).astype(np.float32)
    got = np.asarray(gmm_log_prob(*(jnp.asarray(v) for v in (logits, means, log_stds, a))))
    np.testing.assert_allclose(got, _np_tanh_gmm_logp(logits, means, log_stds, a), rtol=1e-4, atol=1e-3)


def test_tanh_gmm_with_one_component_equals_tanh_gaussian():
    """K = 1 (any logit) reduces to the tanh-Gaussian."""
    rng = _rng(3)
    B, d = 32, 3
    mean = rng.normal(0, 1, (B, d)).astype(np.float32)
    log_std = rng.uniform(-1, 0.5, (B, d)).astype(np.float32)
    a = rng.uniform(-0.99, 0.99, (B, d)).astype(np.float32)
    gmm = gmm_log_prob(jnp.full((B, 1), 3.7), jnp.asarray(mean[:, None]), jnp.asarray(log_std[:, None]),
                                 jnp.asarray(a))
    gauss = gauss_log_prob(jnp.asarray(mean), jnp.asarray(log_std), jnp.asarray(a))
    np.testing.assert_allclose(gmm, gauss, rtol=1e-5, atol=1e-5)


def test_tanh_gmm_samples_follow_mixture_weights():
    """Two separated modes (pre-tanh means -2, +2) are sampled with frequencies softmax(logits) = (0.2, 0.8)."""
    n = 20000
    logits = jnp.broadcast_to(jnp.log(jnp.array([0.2, 0.8])), (n, 2))
    means = jnp.broadcast_to(jnp.array([[-2.0], [2.0]]), (n, 2, 1))
    log_stds = jnp.full((n, 2, 1), -1.0)
    a, _ = gmm_sample(jax.random.PRNGKey(11), logits, means, log_stds)
    frac_pos = float(jnp.mean(a[:, 0] > 0))
    assert abs(frac_pos - 0.8) < 0.015, frac_pos


def test_log_uniform_density():
    """log u = -d log 2, the log-density of the uniform distribution on [-1, 1]^d."""
    for d in (1, 2, 6, 17):
        assert dist.log_uniform_density(d) == pytest.approx(-d * math.log(2.0), abs=1e-12)
        assert dist.log_uniform_density(d) == pytest.approx(math.log(1.0 / 2.0**d), abs=1e-12)


# ----------------------------------------------------------------------------- policies
@pytest.mark.parametrize("make", [lambda: tanh_gaussian_policy(2, hidden=(8,)),
                                  lambda: tanh_gmm_policy(2, num_modes=3, hidden=(8,))],
                         ids=["gaussian", "gmm"])
def test_policies_give_finite_log_probs_of_batch_shape(make):
    """sample/log_prob of the network policies: shapes [B, d] / [B], finite, in the box, consistent."""
    pol = make()
    params = jax.jit(pol.init, static_argnums=1)(jax.random.PRNGKey(0), 3)
    pol = pol._replace(sample=jax.jit(pol.sample), log_prob=jax.jit(pol.log_prob))
    obs = jax.random.normal(jax.random.PRNGKey(1), (5, 3))
    a, lp = pol.sample(params, obs, jax.random.PRNGKey(2))
    assert a.shape == (5, 2) and lp.shape == (5,)
    assert bool(jnp.all(jnp.abs(a) <= 1.0)) and bool(jnp.all(jnp.isfinite(lp)))
    np.testing.assert_allclose(pol.log_prob(params, obs, a), lp, rtol=1e-5, atol=1e-5)
    edge = jnp.array([[1.0, -1.0]] * 5)
    lp_edge = pol.log_prob(params, obs, edge)
    assert lp_edge.shape == (5,) and bool(jnp.all(jnp.isfinite(lp_edge)))


def test_fresh_gaussian_policy_has_unit_pre_tanh_std():
    """A fresh tanh-Gaussian policy has mean ~ 0 and std ~ 1 before the squashing (sample spread)."""
    pol = tanh_gaussian_policy(2, hidden=(8,))
    params = pol.init(jax.random.PRNGKey(0), 3)
    obs = jnp.broadcast_to(jax.random.normal(jax.random.PRNGKey(1), (3,)), (8000, 3))
    a, _ = jax.jit(pol.sample)(params, obs, jax.random.PRNGKey(2))
    x = np.arctanh(np.clip(np.asarray(a, np.float64), -1 + 1e-6, 1 - 1e-6))
    np.testing.assert_allclose(x.std(axis=0), 1.0, atol=0.08)
    np.testing.assert_allclose(x.mean(axis=0), 0.0, atol=0.1)


def test_fresh_gmm_policy_components_have_unit_std():
    """A fresh GMM policy's components have pre-tanh std 1 (K = 1 isolates one component's spread)."""
    pol = tanh_gmm_policy(2, num_modes=1, hidden=(8,))
    params = pol.init(jax.random.PRNGKey(4), 3)
    obs = jnp.broadcast_to(jax.random.normal(jax.random.PRNGKey(1), (3,)), (8000, 3))
    a, _ = jax.jit(pol.sample)(params, obs, jax.random.PRNGKey(5))
    x = np.arctanh(np.clip(np.asarray(a, np.float64), -1 + 1e-6, 1 - 1e-6))
    np.testing.assert_allclose(x.std(axis=0), 1.0, atol=0.08)
