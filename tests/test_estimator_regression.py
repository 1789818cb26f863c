"""Every shipped method's estimator gives, on fixed inputs, the losses and rewards it gave when
tests/data/estimator_regression.json was recorded (`python -m tests.estimator_regression`)."""
import json

import numpy as np
import pytest

import estimator_regression as reg  # tests/ is on sys.path under pytest

with open(reg.PATH) as f:
    RECORDED = json.load(f)


@pytest.mark.parametrize("algo", reg.METHODS)
def test_method_gives_its_recorded_losses_and_rewards(algo):
    got, want = reg.outputs(algo), RECORDED[algo]
    assert sorted(got["metrics"]) == sorted(want["metrics"])
    for k, v in want["metrics"].items():
        np.testing.assert_allclose(got["metrics"][k], v, rtol=2e-5, atol=1e-6, err_msg=k)
    for k in ("reward_before", "reward_after"):
        np.testing.assert_allclose(got[k], want[k], rtol=2e-5, atol=1e-6, err_msg=k)
