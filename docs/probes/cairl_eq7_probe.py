"""CAIRL diagnostics: every CHUNK iterations, the pieces of Eq. 7 on expert and policy rows.

Usage (repo root, venv active, JAX_PLATFORMS=cpu):
    python docs/probes/cairl_eq7_probe.py ALGO ITERATIONS CHUNK ['{"shaping_coef": 0.1, "env": "slope_hopper"}']
Prints mean [5th, 95th percentile] of d_phi(s), h_psi(s), log pi(a|s), r_theta(s, a) on num_envs x unroll_length fresh policy
rows (E: expert rows) and the discriminators' losses/accuracies. 128 envs x 32 steps per iteration
unless OVERRIDES set num_envs / unroll_length (any Config or HParams field, plus env, demos and action_bound).
The expert's actions are clipped to +-action_bound as in experiments.run (default 0.97 on MuJoCo tasks);
The 2026-12-12 probes and the "1 (no clip)" row of method_notes ran unclipped: pass {"action_bound": 1}.
They also ran on demos drawn before collect_demos used per-episode keys, so fresh demos give other numbers,
and before HParams.activation_coef existed: the hyperparameters are the task's defaults (tasks.default_hparams,
activation_coef 1e-4 on MuJoCo tasks), so add {"activation_coef": 0} to reproduce those rows.
Used for docs/method_notes.md ("CAIRL on slope_hopper"); not part of the library.
"""
import sys, time, json
import jax, jax.numpy as jnp, numpy as np
import envs_mjx
from cairl_jax import experts, normalization, rollout, tasks
from cairl_jax.config import Config, HParams
from cairl_jax.train import make_trainer, _flatten
from cairl_jax.methods import METHODS
from cairl_jax.estimators.cairl import STATE_LOGIT, ShapedRewardNet

algo = sys.argv[1]; iters = int(sys.argv[2]); chunk = int(sys.argv[3])
over = json.loads(sys.argv[4]) if len(sys.argv) > 4 else {}
cfg_over = {k: v for k, v in over.items() if k in Config.__dataclass_fields__}
hp_over = {k: v for k, v in over.items() if k in HParams._fields}
env_name = over.get("env", "slope_hopper")
d = tasks.env_defaults(env_name)
env = envs_mjx.make(env_name)
# action_bound: as experiments.run --demo-action-bound (default: the env's, 0.97 on MuJoCo tasks).
expert, _ = experts.task_demos(env_name, jax.random.PRNGKey(0), over.get("demos", 1000),
                               action_bound=over.get("action_bound"))
config = Config(**{"env": env_name, "algo": algo, "policy": "gaussian", "num_envs": 128, "unroll_length": 32,
                   "num_iterations": iters, **cfg_over})
hp = tasks.default_hparams(env_name, **hp_over).as_arrays()
tr = make_trainer(config, env, METHODS[algo])
state = jax.jit(tr.init)(jax.random.PRNGKey(1), hp, expert)
run = jax.jit(tr.run, static_argnums=3)
est = METHODS[algo].estimator(config, hp)

@jax.jit
def probe(state, key):
    k1, k2 = jax.random.split(key)
    _, traj, _ = rollout.unroll(env, tr.policy, state.params["policy"], state.obs_stats, state.envs, k1, config.unroll_length)
    pol = _flatten(traj)
    n = pol.obs.shape[0]
    idx = jax.random.randint(k2, (n,), 0, expert.obs.shape[0])
    exp = jax.tree_util.tree_map(lambda x: x[idx], expert._replace(extras={}))
    out = {}
    for name, b in (("E", exp), ("P", pol)):
        b = b._replace(obs=normalization.normalize(state.obs_stats, b.obs), next_obs=normalization.normalize(state.obs_stats, b.next_obs))
        b = b._replace(log_prob=tr.policy.log_prob(state.params["policy"], b.obs, b.action))
        out[f"logpi_{name}"] = b.log_prob
        if algo.startswith("cairl"):
            r_state = state.estimator_state[1]
            b = est.annotate(state.estimator_state, b)
            out[f"dphi_{name}"] = b.extras[STATE_LOGIT]
            out[f"r_{name}"] = est.reward(state.estimator_state, b)
            net = ShapedRewardNet(tuple(config.hidden), algo != "cairl")
            out[f"h_{name}"] = net.apply(r_state.params, b.obs, method=ShapedRewardNet.potential)
    return {k: jnp.stack([jnp.mean(v), jnp.percentile(v, 5), jnp.percentile(v, 95)]) for k, v in out.items()}

t0 = time.time()
for c in range(iters // chunk):
    state, m = run(state, hp, expert, chunk)
    p = jax.device_get(probe(state, jax.random.PRNGKey(c)))
    m = jax.device_get(m)
    line = f"it {(c+1)*chunk:4d} len {np.nanmean(m['episode_length']):6.1f} ret {np.nanmean(m['episode_return']):7.1f} "
    line += " ".join(f"{k}={v[0]:.2f}[{v[1]:.2f},{v[2]:.2f}]" for k, v in p.items())
    line += " " + " ".join(f"{k.split('/',1)[1]}={float(np.mean(v)):.3g}" for k, v in m.items() if k.startswith("est/") and ("loss" in k or "acc" in k))
    print(line, f"t={time.time()-t0:.0f}", flush=True)
