"""Multi-device execution (cairl_jax.sharding) on 4 simulated CPU devices: the seed axis and the env
batch split over the devices give the same training as one device, up to reduction order."""
import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]

# Runs in a fresh interpreter: the device count must be fixed before jax is imported.
SCRIPT = r"""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from conftest import TINY
from cairl_jax import sharding
from cairl_jax.config import HParams
from cairl_jax.demos import collect_multigoal_demos
from experiments import common
from cairl_jax import multiseed

assert jax.device_count() == 4, jax.devices()
config = dataclasses.replace(TINY, num_iterations=2)
hp = HParams()
expert = jax.tree_util.tree_map(jnp.asarray, collect_multigoal_demos("multigoal", jax.random.PRNGKey(0), 20).transitions)


def train(seeds, shard, keys=None, fns=None, states=None):
    metrics = []
    fns = fns or multiseed.make_seed_functions(config, seeds, shard=shard)
    if keys is not None:
        fns = (fns[0], keys, fns[2], fns[3])
    _, states, _ = multiseed.train_seeds(config, hp, expert, seeds, chunk=2, functions=fns, shard=shard, states=states,
                                      on_chunk=lambda first, m: metrics.append(m))
    return states, metrics[0], fns


def close(a, b, what):
    la, lb = jax.tree_util.tree_leaves_with_path(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb), what
    for (path, x), y in zip(la, lb):
        x, y, name = np.asarray(x), np.asarray(y), what + jax.tree_util.keystr(path)
        if np.issubdtype(x.dtype, np.inexact):
            np.testing.assert_allclose(x, y, rtol=1e-4, atol=1e-5, equal_nan=True, err_msg=name)
        else:
            np.testing.assert_array_equal(x, y, err_msg=name)


base, base_m, base_fns = train(4, None)
by_seeds, seeds_m, seeds_fns = train(4, "seeds")
by_envs, envs_m, _ = train(1, "envs", keys=base_fns[1][:1])

# One device vs 4: the same numbers.
host_base = jax.device_get(base)
close(jax.device_get(by_seeds), host_base, "seeds: state")
close(seeds_m, base_m, "seeds: metrics")
close(jax.device_get(by_envs), jax.tree_util.tree_map(lambda x: x[:1], host_base), "envs: state")
close(envs_m, {k: v[:1] for k, v in base_m.items()}, "envs: metrics")
assert int(by_envs.iteration[0]) == 2

# ... and really spread over 4 devices.
leaf = jax.tree_util.tree_leaves(by_seeds.params)[0]
assert len(leaf.sharding.device_set) == 4 and not leaf.sharding.is_fully_replicated, leaf.sharding
assert leaf.addressable_shards[0].data.shape[0] == 1  # one seed per device
env_leaf = by_envs.envs.episode_return  # [1 seed, 8 envs]
assert len(env_leaf.sharding.device_set) == 4 and not env_leaf.sharding.is_fully_replicated, env_leaf.sharding
assert env_leaf.addressable_shards[0].data.shape == (1, 2)
p = jax.tree_util.tree_leaves(by_envs.params)[0]
assert len(p.sharding.device_set) == 4 and p.sharding.is_fully_replicated, p.sharding
assert len(jax.tree_util.tree_leaves(base.params)[0].sharding.device_set) == 1

# Continuing from host arrays (as a resumed checkpoint): moved onto the mesh, same numbers (no recompile).
again, again_m, _ = train(4, None, fns=base_fns, states=host_base)
again_seeds, again_seeds_m, _ = train(4, "seeds", fns=seeds_fns, states=host_base)
close(jax.device_get(again_seeds), jax.device_get(again), "resumed seeds: state")
close(again_seeds_m, again_m, "resumed seeds: metrics")
assert len(jax.tree_util.tree_leaves(again_seeds.params)[0].sharding.device_set) == 4
assert int(again_seeds.iteration[0]) == 4

# Axes that do not split evenly fail early, naming the field.
for kwargs, field in [(dict(seeds=3, shard="seeds"), "seeds (3)"), (dict(seeds=1, shard="envs"), "num_envs (6)")]:
    cfg = dataclasses.replace(config, num_envs=6)
    try:
        multiseed.make_seed_functions(cfg, **kwargs)
    except ValueError as e:
        assert field in str(e) and "divisible by the number of devices (4)" in str(e), e
    else:
        raise AssertionError(f"no ValueError for {kwargs}")
print("SHARDING OK")
"""


def test_seed_and_env_sharding_on_4_cpu_devices_match_one_device():
    env = dict(os.environ)
    env.update(XLA_FLAGS=(env.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4").strip(),
               JAX_PLATFORMS="cpu", PYTHONPATH=os.pathsep.join([str(ROOT / "tests"), str(ROOT), env.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0 and "SHARDING OK" in proc.stdout, proc.stdout[-3000:] + proc.stderr[-6000:]
