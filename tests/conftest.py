"""Shared fixtures: a tiny trainer config and expert demos, built once per session."""
import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")
# Offscreen rendering without a GPU; must be set before mujoco is first imported.
os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
# Demos generated from the shipped experts are cached here, not in the user's ~/.cache.
os.environ.setdefault("CAIRL_JAX_CACHE", os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), ".jax_cache", "cairl_jax"))

# The tests compile many small programs and run each briefly, so compile time is most of the suite's
# time. XLA's CPU flags for compiling fast (measured on 2 cores, jax 0.10.2; CI installs the same):
# backend level 0 skips LLVM's optimisation passes, and without its expensive passes too a hopper
# trainer test takes 30 s -> 22 s cold. Level 0 alone makes the fusion emitters' code slow: an MJX
# hopper step ran 58 ms against 0.7 ms at the default, so a 1000-step episode took a minute. With the
# fusion emitters off it runs in 1 ms and compiles faster still (a 200-step hopper scan: 12.8 s -> 6.6 s).
# pyproject bounds jax below 0.12, where these flags exist; an unknown flag would stop XLA at start-up.
FAST_COMPILE_FLAGS = ("--xla_backend_optimization_level=0", "--xla_llvm_disable_expensive_passes=true",
                      "--xla_cpu_use_fusion_emitters=false")
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = " ".join([os.environ.get("XLA_FLAGS", ""), *FAST_COMPILE_FLAGS]).strip()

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
