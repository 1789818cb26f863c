"""cairl_jax.aggregate: our arrangement of results for rliable, checked against closed forms."""
import numpy as np
import pytest
from scipy import stats

from cairl_jax import aggregate


def test_score_matrices_keep_only_the_tasks_every_method_has():
    per_seed = {"a": {"hopper": [1.0, 0.5], "ant": [0.2, 0.4], "walker2d": None},
                "b": {"hopper": [0.9, 0.8], "ant": [0.1, 0.3], "walker2d": [1.0, 1.0]}}
    scores, tasks = aggregate.score_matrices(per_seed, ["hopper", "walker2d", "ant"])
    assert tasks == ["hopper", "ant"]
    np.testing.assert_array_equal(scores["a"], [[1.0, 0.2], [0.5, 0.4]])  # [seeds, tasks]
    assert aggregate.score_matrices({"a": {"hopper": [1.0]}, "b": {}}, ["hopper"]) == ({}, [])
    # different seed counts do not make one matrix
    assert aggregate.score_matrices({"a": {"x": [1.0], "y": [1.0, 2.0]}}, ["x", "y"]) == ({}, [])


def test_iqm_is_the_25_percent_trimmed_mean_with_an_interval_around_it():
    rng = np.random.default_rng(0)
    scores = {"a": rng.normal(1.0, 0.2, (10, 3)), "b": np.full((10, 3), 0.5)}
    out = aggregate.iqm_intervals(scores, reps=500)
    iqm, low, high = out["a"]
    assert iqm == pytest.approx(stats.trim_mean(scores["a"].ravel(), 0.25))
    assert low < iqm < high and high - low < 0.5
    assert out["b"] == pytest.approx((0.5, 0.5, 0.5))  # no spread, no interval
    assert aggregate.iqm_intervals(scores, reps=500) == out  # seeded: the same numbers twice


def test_performance_profile_is_the_fraction_of_runs_above_tau(tmp_path):
    scores = {"a": np.array([[0.1, 0.6], [0.9, 1.2]])}
    taus = np.array([0.0, 0.5, 1.0, 1.5])
    profiles, cis = aggregate.performance_profiles(scores, taus, reps=200)
    np.testing.assert_allclose(profiles["a"], [1.0, 0.75, 0.25, 0.0])
    assert cis["a"].shape == (2, 4)
    aggregate.plot_profiles(scores, str(tmp_path / "p.png"), reps=50)
    assert (tmp_path / "p.png").stat().st_size > 1000
    assert aggregate.iqm_lines({}, [])[0].startswith("No aggregate")
