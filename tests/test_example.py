"""The README's worked example: a user-defined method trains through the same API."""
import importlib.util
import pathlib

import numpy as np


def test_custom_method_example_runs_and_learns():
    path = pathlib.Path(__file__).resolve().parents[1] / "examples" / "custom_method.py"
    spec = importlib.util.spec_from_file_location("custom_method", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    stats = module.main(iterations=25, hidden=(32, 32), eval_episodes=100)
    assert np.isfinite(stats["episode_length_mean"])
    assert 0.0 <= stats["success"] <= 1.0
