"""The standard physics preset against Gymnasium's MuJoCo v4 tasks (MuJoCo C), and evaluation there.

- Our observation built from Gymnasium's state equals Gymnasium's, for every task (no MJX step).
- Under the standard preset, from Gymnasium's initial state and the same actions, our MJX env
  tracks Gymnasium v4 step by step: observations within 1e-4 for the first 5 steps and 1e-2 after
  20 (float32 MJX against float64 MuJoCo C; contacts amplify the gap as the motion goes on; measured
  on hopper: 5.5e-6 after 20 steps, halfcheetah: 3.2e-5 after 5, 5.8e-3 after 20), rewards within 1e-3.
- A shipped expert's mean-action return agrees within 5% between the two over a few episodes.

The standard preset compiles slowly on a CPU (RK4 and 100 solver iterations; halfcheetah, Euler in
Gym too, compiles fastest), so the stepping tests run halfcheetah only, through one jitted step.
Set CAIRL_GYM_TASKS=hopper,walker2d,... to run them on other tasks (hopper's step compiles in ~2 min).
"""
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("gymnasium")

import envs_mjx  # noqa: E402
from envs_mjx import gymnasium_v4 as gv4  # noqa: E402
from envs_mjx.base import State  # noqa: E402
from cairl_jax import experts

STEP_TASKS = [t for t in os.environ.get("CAIRL_GYM_TASKS", "halfcheetah").split(",") if t]


@pytest.mark.parametrize("task", list(gv4.GYM_IDS))
def test_our_observation_of_gymnasium_state_equals_gymnasiums(task):
    ours = envs_mjx.make(task, physics="standard").unwrapped
    env = gv4.make(task)
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(5):  # away from the start pose, with velocities
        env.step(gv4.gym_action(ours, rng.uniform(-1, 1, ours.action_size)))
    gym_obs = env.unwrapped._get_obs()
    obs = gv4.observation(ours, env)
    assert obs.shape == (ours.observation_size,)
    # humanoid's 45 are the first 45 of Gymnasium's 376 (qpos[2:], qvel); the others are all of them
    np.testing.assert_allclose(obs, gym_obs[:ours.observation_size], rtol=1e-6, atol=1e-6)  # float32
    env.close()


def test_gym_action_maps_onto_gymnasiums_action_space():
    ours = envs_mjx.make("humanoid", physics="standard").unwrapped
    env = gv4.make("humanoid")
    a = np.linspace(-1, 1, ours.action_size)
    ctrl = gv4.gym_action(ours, a)
    np.testing.assert_allclose(ctrl[[0, -1]], [env.action_space.low[0], env.action_space.high[-1]], rtol=1e-6)
    assert env.action_space.contains(ctrl.astype(env.action_space.dtype))
    env.close()


class Stepper:
    """One task under the standard preset with its jitted step, started from Gymnasium's state."""

    def __init__(self, task):
        self.task = task
        self.ours = envs_mjx.make(task, physics="standard").unwrapped
        self.step = jax.jit(self.ours.step)

    def state_from(self, env) -> State:
        d = env.unwrapped.data
        data = self.ours.init_data(jnp.asarray(d.qpos, jnp.float32), jnp.asarray(d.qvel, jnp.float32))
        zero = jnp.zeros((), jnp.float32)
        metrics = {k: zero for k in ("x_position", "x_velocity", "reward_forward", "reward_healthy", "reward_ctrl",
                                     "height")}
        return State(pipeline_state=data, obs=jnp.asarray(gv4.observation(self.ours, env)), reward=zero, done=zero,
                     metrics=metrics, info={})


@pytest.fixture(scope="module")
def steppers():
    cache = {}

    def get(task):
        if task not in cache:
            cache[task] = Stepper(task)
        return cache[task]

    return get


@pytest.mark.parametrize("task", STEP_TASKS)
def test_standard_preset_tracks_gymnasium_step_by_step(task, steppers):
    s = steppers(task)
    env = gv4.make(task)
    env.reset(seed=0)
    state = s.state_from(env)
    rng = np.random.default_rng(1)
    n = s.ours.observation_size
    for t in range(1, 21):
        a = rng.uniform(-1, 1, s.ours.action_size).astype(np.float32)
        state = s.step(state, jnp.asarray(a))
        gym_obs, gym_reward, terminated, _, _ = env.step(gv4.gym_action(s.ours, a))
        gap = np.max(np.abs(gym_obs[:n] - np.asarray(state.obs)))
        assert gap <= (1e-4 if t <= 5 else 1e-2), (task, t, gap)
        assert float(state.reward) == pytest.approx(gym_reward, abs=1e-3), (task, t)
        assert bool(state.done) == terminated, (task, t)
    env.close()


@pytest.mark.parametrize("task", STEP_TASKS)
def test_shipped_expert_mean_action_return_agrees_with_gymnasium(task, steppers):
    from cairl_jax import normalization
    from cairl_jax.networks import act

    s = steppers(task)
    _, policy, params, stats, _ = experts.load_expert_policy(task)
    mean_action = jax.jit(lambda obs: act(policy, params, normalization.normalize(stats, obs[None]), None, "mean")[0])
    episodes, length = 2, envs_mjx.episode_length(task)
    ours = []
    for i in range(episodes):  # our env, started from Gymnasium's reset distribution's own draws
        env = gv4.make(task)
        env.reset(seed=100 + i)
        state, total = s.state_from(env), 0.0
        env.close()
        for _ in range(length):
            state = s.step(state, mean_action(state.obs))
            total += float(state.reward)
            if float(state.done):
                break
        ours.append(total)
    gym = gv4.run_episodes(task, s.ours, lambda obs, e, t: np.asarray(mean_action(jnp.asarray(obs))), episodes, seed=200)
    assert np.mean(gym["return"]) > 1000  # the expert runs there: this compares two real returns
    assert np.mean(ours) == pytest.approx(np.mean(gym["return"]), rel=0.05)


def test_gymnasium_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium", None)  # `import gymnasium` now fails
    with pytest.raises(ValueError, match="gymnasium is not installed: pip install"):
        gv4.make("hopper")
    with pytest.raises(ValueError, match="physics 'standard'.*gymnasium is not installed"):
        envs_mjx.make("hopper", physics="standard")
    envs_mjx.make("hopper", physics="fast")  # the fast preset needs no gymnasium


def test_unknown_physics_and_tasks_are_refused_by_name():
    with pytest.raises(ValueError, match="unknown physics preset 'exact'.*fast, standard"):
        envs_mjx.make("ant", physics="exact")
    with pytest.raises(ValueError, match="unknown params.*physics"):
        envs_mjx.make("multigoal", physics="fast")
    with pytest.raises(ValueError, match="no v4 counterpart of 'slope_hopper'"):
        gv4.make("slope_hopper")
    assert envs_mjx.has_physics("crippled_ant") and not envs_mjx.has_physics("multigoal_asym")


def test_standard_preset_is_gymnasiums_model():
    """The standard preset's options are Gymnasium's (MJX's Newton for humanoid's PGS); fast keeps brax's."""
    import mujoco

    for task, integrator in [("hopper", mujoco.mjtIntegrator.mjINT_RK4), ("halfcheetah", mujoco.mjtIntegrator.mjINT_EULER),
                             ("ant", mujoco.mjtIntegrator.mjINT_RK4), ("humanoid", mujoco.mjtIntegrator.mjINT_RK4)]:
        std = envs_mjx.make(task, physics="standard").unwrapped.mj_model
        fast = envs_mjx.make(task, physics="fast").unwrapped.mj_model
        gym = gv4.make(task).unwrapped.model
        assert std.opt.integrator == gym.opt.integrator == integrator, task
        assert std.opt.iterations == gym.opt.iterations and std.opt.timestep == gym.opt.timestep, task
        assert std.ngeom == gym.ngeom and np.array_equal(std.geom_contype, gym.geom_contype), task
        np.testing.assert_allclose(std.geom_margin, gym.geom_margin)
        np.testing.assert_allclose(std.body_mass, gym.body_mass)
        assert fast.opt.iterations < std.opt.iterations, task
    assert envs_mjx.make("humanoid", physics="standard").unwrapped.mj_model.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    # ant: Gymnasium's start pose (qpos0, torso at 0.75), not brax's init_qpos (0.55)
    assert envs_mjx.make("ant", physics="standard").unwrapped.init_qpos[2] == pytest.approx(0.75)
    assert envs_mjx.make("ant", physics="fast").unwrapped.init_qpos[2] == pytest.approx(0.55)
