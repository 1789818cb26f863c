"""Running EMA observation normaliser against a NumPy reference of the same recursion."""
import jax.numpy as jnp
import numpy as np

from cairl_jax import normalization as nz


def _np_update(mean, var, count, x, decay):
    """Reference: first update copies the batch moments; later ones EMA the mean and take the
    variance of the (decay, 1 - decay) mixture of old and batch distributions around the new mean."""
    x = x.reshape(-1, x.shape[-1]).astype(np.float64)
    bm, bv = x.mean(0), x.var(0)
    if count == 0:
        return bm, bv, 1
    m = decay * mean + (1 - decay) * bm
    # E[x^2] of the mixture minus m^2
    second = decay * (var + mean**2) + (1 - decay) * (bv + bm**2)
    return m, second - m**2, count + 1


def test_init():
    """Initial stats: mean 0, var 1, count 0."""
    s = nz.init(3)
    np.testing.assert_array_equal(s.mean, np.zeros(3))
    np.testing.assert_array_equal(s.var, np.ones(3))
    assert int(s.count) == 0


def test_first_update_takes_batch_moments():
    """The (0, 1) start is replaced outright by the first batch's mean and (population) variance."""
    rng = np.random.default_rng(0)
    x = rng.normal([3.0, -2.0], [0.5, 4.0], size=(4, 50, 2)).astype(np.float32)  # [..., d] batch
    s = nz.update(nz.init(2), jnp.asarray(x), decay=0.99)
    flat = x.reshape(-1, 2).astype(np.float64)
    np.testing.assert_allclose(s.mean, flat.mean(0), rtol=1e-5)
    np.testing.assert_allclose(s.var, flat.var(0), rtol=1e-4)
    assert int(s.count) == 1


def test_subsequent_updates_match_numpy_recursion():
    """Five updates with shifting batches, decay 0.9, against the float64 reference (mean and mixture variance)."""
    rng = np.random.default_rng(1)
    decay = 0.9
    s = nz.init(3)
    m, v, c = np.zeros(3), np.ones(3), 0
    for i in range(5):
        x = rng.normal(i * np.array([1.0, -0.5, 0.0]), 1.0 + i, size=(64, 3)).astype(np.float32)
        s = nz.update(s, jnp.asarray(x), decay)
        m, v, c = _np_update(m, v, c, x, decay)
        np.testing.assert_allclose(s.mean, m, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(s.var, v, rtol=1e-4, atol=1e-5)
        assert int(s.count) == c


def test_cumulative_stats_are_the_moments_of_every_batch_so_far():
    """decay None: after k equal-size batches the stats are the plain mean and population variance of
    all k batches pooled (float64 reference), however far the batches' distributions moved."""
    rng = np.random.default_rng(2)
    s = nz.init(2)
    seen = []
    for i in range(6):
        x = rng.normal([2.0 * i, -1.0], [1.0, 0.5 + i], size=(32, 2)).astype(np.float32)
        s = nz.update(s, jnp.asarray(x), decay=None)
        seen.append(x.astype(np.float64))
        pooled = np.concatenate(seen)
        np.testing.assert_allclose(s.mean, pooled.mean(0), rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(s.var, pooled.var(0), rtol=1e-4)
        assert int(s.count) == i + 1


def test_mixture_variance_counts_the_mean_shift():
    """Old N(0, 1) stats and a constant batch at 10: var = 0.5 (1 + 25) + 0.5 (0 + 25) = 25.5 for decay 0.5."""
    s = nz.RunningStats(jnp.zeros(1), jnp.ones(1), jnp.ones((), jnp.int32))
    s = nz.update(s, jnp.full((8, 1), 10.0), decay=0.5)
    np.testing.assert_allclose(s.mean, [5.0], rtol=1e-6)
    np.testing.assert_allclose(s.var, [25.5], rtol=1e-6)


def test_normalize_standardises_and_clips():
    """(x - m) / sqrt(v), clipped at +-10 (default) or a given clip."""
    s = nz.RunningStats(jnp.array([1.0, -2.0]), jnp.array([4.0, 0.25]), jnp.ones((), jnp.int32))
    x = jnp.array([[3.0, -1.0], [1.0, -2.0], [100.0, -100.0], [-1e6, 1e6]])
    out = np.asarray(nz.normalize(s, x))
    np.testing.assert_allclose(out[0], [1.0, 2.0], rtol=1e-5)
    np.testing.assert_allclose(out[1], [0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(out[2], [10.0, -10.0])
    np.testing.assert_allclose(out[3], [-10.0, 10.0])
    np.testing.assert_allclose(nz.normalize(s, x, clip=3.0)[2], [3.0, -3.0])


def test_normalize_constant_feature_is_finite():
    """A zero-variance feature (first update on a constant batch) normalises to 0, not NaN."""
    s = nz.update(nz.init(2), jnp.array([[1.0, 5.0], [2.0, 5.0]]))
    out = nz.normalize(s, jnp.array([[1.5, 5.0], [1.5, 6.0]]))
    assert bool(jnp.all(jnp.isfinite(out)))
    np.testing.assert_allclose(out[0], [0.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(out[1, 1], 10.0)


def test_update_mixture_weighs_both_batches_equally_whatever_their_sizes():
    """A batch of 100 rows at 0 and one of 4 rows at 4 (zero variance each): the equal-parts mixture has
    mean 2 and var 0 + (4/2)^2 = 4 (pooling the rows would give mean 0.15); later updates EMA it."""
    a, b = jnp.zeros((100, 1)), jnp.full((2, 2, 1), 4.0)
    s = nz.update_mixture(nz.init(1), a, b)
    np.testing.assert_allclose(s.mean, [2.0], rtol=1e-6)
    np.testing.assert_allclose(s.var, [4.0], rtol=1e-6)
    assert int(s.count) == 1
    rng = np.random.default_rng(2)
    x, y = rng.normal(1.0, 2.0, (64, 3)).astype(np.float32), rng.normal(-3.0, 0.5, (16, 3)).astype(np.float32)
    mixed = nz.update_mixture(s, jnp.asarray(x), jnp.asarray(y), decay=0.9)
    mean, var = (x.mean(0) + y.mean(0)) / 2, (x.var(0) + y.var(0)) / 2 + ((x.mean(0) - y.mean(0)) / 2) ** 2
    ref = nz.update_moments(s, jnp.asarray(mean), jnp.asarray(var), decay=0.9)
    np.testing.assert_allclose(mixed.mean, ref.mean, rtol=1e-5)
    np.testing.assert_allclose(mixed.var, ref.var, rtol=1e-5)


def test_scale_by_return_std_matches_a_numpy_reference():
    """VecNormalize's reward scale: R_t = gamma R_{t-1} + r_t, reset after an episode's end; the EMA
    of R's moments (the first update takes them as they are); r / sqrt(Var R + 1e-8), clipped; the
    envs' running returns carry to the next rollout."""
    rng = np.random.default_rng(0)
    T, B, gamma = 7, 3, 0.9
    stats = nz.init_returns(B)
    ret, mean, var, count = np.zeros(B), np.zeros(1), np.ones(1), 0
    for _ in range(3):
        r = rng.normal(2.0, 1.5, (T, B))
        done = (rng.random((T, B)) < 0.2).astype(np.float32)
        scaled, stats, inv_std = nz.scale_by_return_std(stats, jnp.asarray(r, jnp.float32), jnp.asarray(done), gamma,
                                                        decay=0.8, clip=0.5)
        seen = []
        for t in range(T):
            ret = gamma * ret + r[t]
            seen.append(ret.copy())
            ret = ret * (1 - done[t])
        mean, var, count = _np_update(mean, var, count, np.asarray(seen).reshape(-1, 1), 0.8)
        np.testing.assert_allclose(stats.returns, ret, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(stats.moments.var, var, rtol=1e-4)
        np.testing.assert_allclose(inv_std, 1 / np.sqrt(var[0] + 1e-8), rtol=1e-4)
        np.testing.assert_allclose(scaled, np.clip(r / np.sqrt(var[0] + 1e-8), -0.5, 0.5), rtol=1e-4, atol=1e-6)
    assert np.any(np.abs(np.asarray(scaled)) == np.float32(0.5))  # the clip was reached
