"""CPU cost of the value-network gradient penalty: hopper, 256 envs x 16 steps, env-steps/s with value_gp_coef 0 vs 1e-4.

Usage (repo root, venv active, JAX_PLATFORMS=cpu): python docs/probes/value_gp_cost.py. Used for docs/performance.md, change 2."""
import time, jax, numpy as np
from cairl_jax.config import Config, HParams
from cairl_jax import experts, multiseed

expert, _ = experts.task_demos("hopper", jax.random.PRNGKey(0), 20)
res = {}
for rep in range(3):
    for coef in (0.0, 1e-4):
        cfg = Config(env="hopper", algo="cairl_softplus", policy="gaussian", num_envs=256, unroll_length=16,
                     num_iterations=4, value_gp_coef=coef)
        tr, keys, init, run = multiseed.make_seed_functions(cfg, 1)
        hp = HParams(alpha=1e-2).as_arrays()
        st = init(keys, hp, expert)
        st, _ = run(st, hp, expert, 4); jax.block_until_ready(st)  # same static n: compiles here
        t = time.perf_counter(); st, _ = run(st, hp, expert, 4); jax.block_until_ready(st)
        res.setdefault(coef, []).append(4 * 256 * 16 / (time.perf_counter() - t))
for c, v in res.items():
    print(f"value_gp_coef={c:g}: env-steps/s {[round(x) for x in v]} median {np.median(v):.0f}")
