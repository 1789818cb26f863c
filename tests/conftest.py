"""Shared fixtures: a tiny trainer config and expert demos, built once per session."""
import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# Offscreen rendering without a GPU; must be set before mujoco is first imported.
os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
# Demos generated from the shipped experts are cached here, not in the user's ~/.cache.
os.environ.setdefault("CAIRL_JAX_CACHE", os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), ".jax_cache", "cairl_jax"))

# The tests compile many small programs and run each briefly; on CPU most of their compile time is
# LLVM's optimisation passes, which level 0 skips (a hopper trainer test: 38 s -> 28 s cold). The
# programs that step whole episodes (evaluation, demos, rendering) go through envs_mjx.jit_stepping,
# which compiles them at level 1: at level 0 an MJX hopper step runs 60x slower.
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=0").strip()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import pytest  # noqa: E402

from cairl_jax.config import Config  # noqa: E402
from cairl_jax.demos import collect_multigoal_demos  # noqa: E402

TINY = Config(env="multigoal", algo="cairl", num_envs=8, unroll_length=8, num_iterations=3, ppo_epochs=1,
              ppo_minibatches=2, disc_steps=2, disc_minibatch=16, hidden=(16, 16), policy="gmm")


@pytest.fixture(scope="session")
def tiny_config():
    return TINY


@pytest.fixture(scope="session")
def expert():
    demos = collect_multigoal_demos("multigoal", jax.random.PRNGKey(0), 50)
    return jax.tree_util.tree_map(jnp.asarray, demos.transitions)
