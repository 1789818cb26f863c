"""MJX locomotion tasks: sizes and finite rollouts, MJX == MuJoCo C, slope geometry, the
crippled Ant's edits, Humanoid's COM reward, multigoal_ant's goal terminations, TimeLimit flags,
and one trainer iteration on an MJX task.

MJX compiles slowly on CPU, so each task's `reset`/`step` is jitted once per module (the
`compiled` fixture) and every test of that task reuses it; rollouts are short.
"""
import dataclasses
import inspect
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
mjx = pytest.importorskip("mujoco.mjx")

import envs_mjx  # noqa: E402
from envs_mjx import locomotion as loco  # noqa: E402

# name -> (observation size, action size)
SIZES = {"hopper": (11, 3), "walker2d": (17, 6), "halfcheetah": (17, 6), "ant": (27, 8),
         "slope_hopper": (11, 3), "slope_walker2d": (17, 6), "crippled_ant": (27, 8), "humanoid": (45, 17),
         "multigoal_ant": (10, 8)}
# name -> metrics every step reports (default: the `Locomotion` ones)
METRICS = {"multigoal_ant": ("goal_index", "goal_distance", "reward_progress", "height")}


class Compiled:
    """A registered (time-limited) task and its jitted reset and step."""

    def __init__(self, name):
        self.env = envs_mjx.make(name)
        self.reset = jax.jit(self.env.reset)
        self.step = jax.jit(self.env.step)


@pytest.fixture(scope="module")
def compiled():
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = Compiled(name)
        return cache[name]

    return get


def test_every_locomotion_task_is_registered_with_matching_params():
    assert set(loco.FACTORIES) <= set(envs_mjx.ENV_NAMES)
    for name, factory in loco.FACTORIES.items():
        registered = envs_mjx._entry(name)[0]
        assert inspect.signature(registered) == inspect.signature(factory).replace(return_annotation="Env"), name
        want = loco.MULTIGOAL_ANT_EPISODE_LENGTH if name == "multigoal_ant" else loco.EPISODE_LENGTH
        assert envs_mjx.episode_length(name) == want, name
    assert loco.EPISODE_LENGTH == 1000 and loco.MULTIGOAL_ANT_EPISODE_LENGTH == 500
    with pytest.raises(ValueError, match="theta"):
        envs_mjx.make("slope_hopper", slope=3)


@pytest.mark.parametrize("name", list(SIZES))
def test_reset_and_short_random_rollout(compiled, name):
    c = compiled(name)
    obs_size, act_size = SIZES[name]
    assert (c.env.observation_size, c.env.action_size) == (obs_size, act_size)
    state = c.reset(jax.random.PRNGKey(0))
    assert state.obs.shape == (obs_size,) and state.obs.dtype == jnp.float32
    assert float(state.done) == 0.0 and float(state.info["truncation"]) == 0.0
    # Fresh random initial states: another key, another start.
    other = c.reset(jax.random.PRNGKey(1))
    assert not np.allclose(np.asarray(state.obs), np.asarray(other.obs))
    assert not np.array_equal(np.asarray(state.info["rng"]), np.asarray(other.info["rng"]))
    actions = jax.random.uniform(jax.random.PRNGKey(2), (10, act_size), minval=-1.0, maxval=1.0)
    for a in actions:
        state = c.step(state, a)
        assert state.obs.shape == (obs_size,)
        assert np.all(np.isfinite(np.asarray(state.obs))) and np.isfinite(float(state.reward))
        assert float(state.done) in (0.0, 1.0)
    assert int(state.info["steps"]) == 10
    assert set(METRICS.get(name, ("x_velocity", "reward_forward", "height"))) <= set(state.metrics)
    for m, v in state.metrics.items():
        assert np.isfinite(float(v)), m


def test_crippled_ant_motors_are_clamped_to_k(compiled):
    """Full-throttle actions: the crippled legs' motors give force k = 0.5 (times gear 150 on the
    joint), the others 1: MJX clamps ctrl to the scaled ctrlrange."""
    c = compiled("crippled_ant")
    state = c.step(c.reset(jax.random.PRNGKey(0)), jnp.ones(8))
    m = c.env.unwrapped.mj_model
    crippled = {j for leg in loco.CRIPPLED_LEGS.values() for j in leg["joints"]}
    for i in range(m.nu):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, m.actuator_trnid[i, 0])
        want = 0.5 if name in crippled else 1.0
        assert float(state.pipeline_state.actuator_force[i]) == pytest.approx(want, rel=1e-5), name
        assert m.actuator_gear[i, 0] == 150.0


def test_humanoid_reward_ctrl_and_termination(compiled):
    """The action maps onto ctrlrange +-0.4; x_position is the COM (MuJoCo C's subtree_com of the
    world); reward = 1.25 vx(COM) + 5 - 0.1 ||ctrl||^2; a torso below z = 1 terminates."""
    c = compiled("humanoid")
    env = c.env.unwrapped
    m = env.mj_model
    assert m.opt.iterations == 1 and m.opt.ls_iterations == 4 and m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    state = c.reset(jax.random.PRNGKey(9))
    qpos = np.asarray(state.pipeline_state.qpos)
    assert np.abs(qpos - m.qpos0).max() <= 1e-2 and np.abs(np.asarray(state.pipeline_state.qvel)).max() <= 1e-2

    def com_x(q):
        d = mujoco.MjData(m)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        return d.subtree_com[0, 0]

    assert float(state.metrics["x_position"]) == pytest.approx(com_x(qpos), abs=1e-5)
    action = jnp.linspace(-1.0, 1.0, 17)
    nxt = c.step(state, action)
    np.testing.assert_allclose(np.asarray(nxt.pipeline_state.ctrl), 0.4 * np.asarray(action), atol=1e-6)
    vx = (com_x(np.asarray(nxt.pipeline_state.qpos)) - com_x(qpos)) / env.dt
    assert float(nxt.metrics["x_velocity"]) == pytest.approx(vx, abs=1e-3)
    want = 1.25 * float(nxt.metrics["x_velocity"]) + 5.0 - 0.1 * float(jnp.sum((0.4 * action) ** 2))
    assert float(nxt.reward) == pytest.approx(want, abs=1e-4) and float(nxt.done) == 0.0
    data = state.pipeline_state
    low = state.replace(pipeline_state=data.replace(qpos=data.qpos.at[2].set(0.9)))
    assert float(c.step(low, jnp.zeros(17)).done) == 1.0


def _placed(state, xy):
    data = state.pipeline_state
    return state.replace(pipeline_state=data.replace(qpos=data.qpos.at[:2].set(jnp.asarray(xy, data.qpos.dtype))))


def test_multigoal_ant_terminates_at_goals_with_their_index_and_is_four_fold_symmetric(compiled):
    c = compiled("multigoal_ant")
    env = c.env.unwrapped
    goals = np.asarray(env.goals)
    np.testing.assert_allclose(goals, [[30, 0], [-30, 0], [0, 30], [0, -30]])
    assert env.goal_radius == 1.0 and env.observation_size == 2 + 8
    state = c.reset(jax.random.PRNGKey(10))
    assert float(state.metrics["goal_index"]) == -1.0
    np.testing.assert_allclose(np.asarray(state.obs), np.concatenate(
        [np.asarray(state.pipeline_state.qpos[:2]), np.asarray(state.pipeline_state.qpos[7:])]))
    zero = jnp.zeros(8)
    at_origin = c.step(state, zero)
    assert (float(at_origin.done), float(at_origin.metrics["goal_index"])) == (0.0, -1.0)
    for i, g in enumerate(goals):
        near = c.step(_placed(state, g + np.array([0.3, -0.3])), zero)
        assert (float(near.done), float(near.info["truncation"])) == (1.0, 0.0), i
        assert float(near.metrics["goal_index"]) == float(i)
        assert float(near.metrics["goal_distance"]) <= 1.0
    # 2 m from a goal: not there yet; the reward is the speed towards the nearest goal.
    before = _placed(state, goals[0] - np.array([2.0, 0.0]))
    far = c.step(before, zero)
    assert (float(far.done), float(far.metrics["goal_index"])) == (0.0, -1.0)
    d0, d1 = (float(jnp.min(env.goal_distances(s.pipeline_state.qpos))) for s in (before, far))
    assert float(far.reward) == pytest.approx((d0 - d1) / env.dt, abs=1e-3)
    # Unhealthy height (torso at z = 1.5, above 1.0) ends the episode with no goal.
    data = state.pipeline_state
    fallen = c.step(state.replace(pipeline_state=data.replace(qpos=data.qpos.at[2].set(1.5))), zero)
    assert (float(fallen.done), float(fallen.metrics["goal_index"])) == (1.0, -1.0)
    _check_quarter_turn(c)  # here, not in a test of its own: one compilation of the Ant's step


def _check_quarter_turn(c):
    """Ant's four-fold symmetry, which turns an episode to one goal into one to the next: stepping
    the turned state with the turned action gives the turned next state (the physics has no
    preferred direction), and four turns are none."""
    env = c.env.unwrapped
    rng = np.random.default_rng(0)
    state = c.reset(jax.random.PRNGKey(5))
    for _ in range(3):  # a state in motion, with contacts
        state = c.step(state, jnp.asarray(rng.uniform(-1, 1, 8), jnp.float32))
    action = jnp.asarray(rng.uniform(-1, 1, 8), jnp.float32)
    data = state.pipeline_state
    turned = state.replace(pipeline_state=data.replace(qpos=env.turn_qpos(data.qpos), qvel=env.turn_qvel(data.qvel),
                                                       qacc_warmstart=env.turn_qvel(data.qacc_warmstart)))
    np.testing.assert_allclose(env.turn_obs(state.obs), env.observe(turned.pipeline_state.qpos, None), atol=1e-6)
    nxt, nxt_turned = c.step(state, action), c.step(turned, env.turn_action(action))
    np.testing.assert_allclose(env.turn_qpos(nxt.pipeline_state.qpos), nxt_turned.pipeline_state.qpos, atol=1e-4)
    np.testing.assert_allclose(env.turn_qvel(nxt.pipeline_state.qvel), nxt_turned.pipeline_state.qvel, atol=1e-3)
    np.testing.assert_allclose(env.turn_obs(nxt.obs), nxt_turned.obs, atol=1e-4)
    # The full observation turns with the state too, one row or a batch, its first 10 columns as the paper's.
    full = envs_mjx.make("multigoal_ant", observation="full").unwrapped
    obs_full = full.observe(nxt.pipeline_state.qpos, nxt.pipeline_state.qvel)
    turned_full = full.turn_obs(jnp.stack([obs_full, obs_full]))
    for row in turned_full:
        np.testing.assert_allclose(row, full.observe(nxt_turned.pipeline_state.qpos, nxt_turned.pipeline_state.qvel),
                                   atol=1e-3)
    np.testing.assert_allclose(turned_full[0, :10], env.turn_obs(nxt.obs), atol=1e-6)
    with pytest.raises(ValueError, match="10 wide.*29 wide.*width 27"):
        full.turn_obs(obs_full[:27])
    assert float(nxt.reward) == pytest.approx(float(nxt_turned.reward), abs=1e-3) and float(nxt.done) == float(nxt_turned.done)
    # Four turns are the identity; goals go E -> N -> W -> S -> E (indices 0 E, 1 W, 2 N, 3 S).
    q, a = data.qpos, action
    for _ in range(4):
        q, a = env.turn_qpos(q), env.turn_action(a)
    np.testing.assert_allclose(q, data.qpos, atol=1e-6)
    np.testing.assert_array_equal(a, action)
    np.testing.assert_array_equal(env.turn_goal(np.array([0, 1, 2, 3, -1])), [2, 3, 1, 0, -1])
    # The hips keep their angle on the next leg; ankles 1 -> 2 and 3 -> 4 reverse (their axes do).
    assert env.quarter_turn.qpos_source[7:].tolist() == [13, 14, 7, 8, 9, 10, 11, 12]
    assert env.quarter_turn.qpos_sign[7:].tolist() == [1, 1, 1, -1, 1, 1, 1, -1]


def test_the_full_observation_steers_the_ant_expert_by_turning_its_frame():
    """observation="full" holds ant's own observation of the same state; `toward` a point expresses it
    in the frame turned to face that point (closed form: a point due north turns the frame by 90
    degrees, so the torso's heading reads -90 and an eastward velocity reads as -y)."""
    full, ant = envs_mjx.make("multigoal_ant", observation="full").unwrapped, envs_mjx.make("ant").unwrapped
    assert full.observation_size == 29 and full.paper_observation_size == 10
    rng = np.random.default_rng(1)
    qpos = jnp.asarray(rng.normal(size=15), jnp.float32).at[3:7].set(jnp.array([1.0, 0.0, 0.0, 0.0]))
    qvel = jnp.asarray(rng.normal(size=14), jnp.float32).at[0:2].set(jnp.array([1.0, 0.0]))
    obs = full.observe(qpos, qvel)
    np.testing.assert_array_equal(obs[:10], envs_mjx.make("multigoal_ant").unwrapped.observe(qpos, qvel))
    np.testing.assert_allclose(full.ant_observation(obs), ant.observe(qpos, qvel), atol=1e-6)
    ahead = qpos[:2] + jnp.array([10.0, 0.0])
    np.testing.assert_allclose(full.ant_observation(obs, toward=ahead), ant.observe(qpos, qvel), atol=1e-6)
    north = full.ant_observation(obs, toward=qpos[:2] + jnp.array([0.0, 10.0]))
    np.testing.assert_allclose(north[1:5], [math.sqrt(0.5), 0.0, 0.0, -math.sqrt(0.5)], atol=1e-6)
    np.testing.assert_allclose(north[13:15], [0.0, -1.0], atol=1e-6)
    np.testing.assert_allclose(north[15:], ant.observe(qpos, qvel)[15:], atol=1e-6)  # angular and joint rates
    with pytest.raises(ValueError, match="observation='full'"):
        envs_mjx.make("multigoal_ant").unwrapped.ant_observation(obs[:10])


def test_multigoal_ant_rewards_one_goal_when_asked():
    """goal=g (a uni-modal expert's task) pays the speed towards goal g; goal=-1 towards the nearest."""
    nearest, north = (envs_mjx.make("multigoal_ant", goal=g).unwrapped for g in (-1, 2))
    assert north.rewarded_goal == 2 and nearest.rewarded_goal == -1
    qpos0 = np.asarray(north.init_qpos, np.float32).copy()
    qpos0[:2] = 0.0
    east, up = qpos0.copy(), qpos0.copy()
    east[0], up[1] = 1.0, 1.0
    dt = north.dt
    # 1 m east: 1 m nearer the east goal, and sqrt(30^2 + 1) - 30 m further from the north one
    assert float(nearest.progress(qpos0, east)) == pytest.approx(1.0 / dt, rel=1e-5)
    assert float(north.progress(qpos0, east)) == pytest.approx((30.0 - np.hypot(30.0, 1.0)) / dt, rel=1e-4)
    assert float(north.progress(qpos0, up)) == pytest.approx(1.0 / dt, rel=1e-5)
    for bad in (4, -2):
        with pytest.raises(ValueError, match=r"goal index in 0\.\.3"):
            envs_mjx.make("multigoal_ant", goal=bad)


@pytest.mark.parametrize("name", ["hopper", "slope_hopper"])
def test_mjx_matches_mujoco_c(compiled, name):
    """60 env steps (240 substeps) of MJX's step and MuJoCo C's mj_step from the same state."""
    c = compiled(name)
    env = c.env.unwrapped
    state = c.reset(jax.random.PRNGKey(3))
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = np.asarray(state.pipeline_state.qpos)
    d.qvel[:] = np.asarray(state.pipeline_state.qvel)
    actions = np.asarray(jax.random.uniform(jax.random.PRNGKey(4), (60, env.action_size), minval=-0.5, maxval=0.5))
    max_err, touched = 0.0, False
    for a in actions:
        state = c.step(state, a)
        d.ctrl[:] = a
        for _ in range(env.n_frames):
            mujoco.mj_step(m, d)
            touched |= d.ncon > 0
        max_err = max(max_err, np.abs(np.asarray(state.pipeline_state.qpos) - d.qpos).max())
        np.testing.assert_allclose(np.asarray(state.pipeline_state.qvel), d.qvel, atol=1e-3)
    assert max_err < 1e-4
    assert touched  # the foot touched the floor: contacts were compared too
    np.testing.assert_allclose(float(state.obs[0]), env.height(d.qpos), atol=1e-4)


def _max_qvel_error(env, reset, step, steps):
    """Per env step, max |qvel_MJX - qvel_C| from the same reset state and actions."""
    u = env.unwrapped
    state = reset(jax.random.PRNGKey(3))
    m = u.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = np.asarray(state.pipeline_state.qpos)
    d.qvel[:] = np.asarray(state.pipeline_state.qvel)
    actions = np.asarray(jax.random.uniform(jax.random.PRNGKey(4), (steps, u.action_size), minval=-0.5, maxval=0.5))
    errors, touched = [], False
    for a in actions:
        state = step(state, a)
        d.ctrl[:] = np.asarray(u.to_ctrl(jnp.asarray(a)))
        for _ in range(u.n_frames):
            mujoco.mj_step(m, d)
            touched |= d.ncon > 0
        errors.append(np.abs(np.asarray(state.pipeline_state.qvel) - d.qvel).max())
    return np.array(errors), touched


@pytest.mark.parametrize("name", ["walker2d", "slope_walker2d", "halfcheetah"])
def test_mjx_matches_mujoco_c_planar_100_steps(compiled, name):
    """The other planar bodies at the tasks' own solver settings: 100 env steps agree."""
    c = compiled(name)
    errors, touched = _max_qvel_error(c.env, c.reset, c.step, 100)
    assert errors.max() < 2e-3 and touched


# name -> env steps compared. The free bodies' tasks take 1 Newton iteration per substep (cheap,
# as brax's); MJX's and C's single iteration differ, and the states part after ~12 steps. With a
# converged solver they agree until chaotic contact dynamics amplify float32 rounding.
CONVERGED_STEPS = {"ant": 40, "crippled_ant": 25, "humanoid": 60}


@pytest.mark.parametrize("name", sorted(CONVERGED_STEPS))
def test_mjx_matches_mujoco_c_with_a_converged_solver(compiled, name):
    env = envs_mjx.make(name)
    u = env.unwrapped
    u.mj_model.opt.iterations, u.mj_model.opt.ls_iterations = 50, 50
    u.mjx_model = mjx.put_model(u.mj_model)
    errors, touched = _max_qvel_error(env, jax.jit(env.reset), jax.jit(env.step), CONVERGED_STEPS[name])
    assert errors.max() < 1e-2 and touched
    # ... and at the task's own setting they agree over the first 10 steps. crippled_ant, whose start
    # pose lies (just) inside its joint limits, meets the floor at step 8-10, where one Newton
    # iteration (fast preset) lets MJX and C part by 2.1e-2 (2026-12-17; 1e-4 with the converged solver).
    c = compiled(name)
    errors, _ = _max_qvel_error(c.env, c.reset, c.step, 10)
    assert errors.max() < {"crippled_ant": 3e-2}.get(name, 1e-2)


def test_slope_floor_orientation_and_passive_ball_rolls_downhill():
    """A free ball dropped on `tilt_floor`'s plane rolls towards -x (uphill is +x), staying on it."""
    theta = 10.0
    spec = mujoco.MjSpec.from_string(
        """<mujoco><option timestep="0.005"/><worldbody>
        <geom name="floor" type="plane" size="20 20 0.1"/>
        <body name="ball" pos="0 0 0.1"><freejoint/><geom type="sphere" size="0.1"/></body>
        </worldbody></mujoco>""")
    loco.tilt_floor(spec, theta)
    m = spec.compile()
    mx = mjx.put_model(m, impl="jax")
    t = math.radians(theta)
    # The floor lives in mjx.Model.geom_quat: its normal is (-sin, 0, cos).
    normal = np.zeros(9)
    mujoco.mju_quat2Mat(normal, np.asarray(mx.geom_quat[0], np.float64))
    np.testing.assert_allclose(normal.reshape(3, 3)[:, 2], [-math.sin(t), 0.0, math.cos(t)], atol=1e-6)

    def run(d):
        return jax.lax.fori_loop(0, 200, lambda _, d: mjx.step(mx, d), d)

    d = jax.jit(run)(mjx.make_data(mx, impl="jax"))
    x, z = float(d.qpos[0]), float(d.qpos[2])
    assert x < -0.1  # rolled downhill
    # The ball's centre stays one radius (measured along the normal) above the plane z = x tan t.
    assert (z - x * math.tan(t)) * math.cos(t) == pytest.approx(0.1, abs=5e-3)


def test_slope_relative_height_of_initial_pose_equals_flat(compiled):
    flat, slope = compiled("hopper").env.unwrapped, compiled("slope_hopper").env.unwrapped
    assert slope.slope == pytest.approx(math.radians(5.0))
    q0 = jnp.asarray(flat.init_qpos)
    assert float(slope.height(q0)) == pytest.approx(float(flat.height(q0))) == pytest.approx(1.25)
    key = jax.random.PRNGKey(5)
    s_flat, s_slope = compiled("hopper").reset(key), compiled("slope_hopper").reset(key)
    np.testing.assert_allclose(np.asarray(s_slope.pipeline_state.qpos), np.asarray(s_flat.pipeline_state.qpos))
    x = float(s_flat.pipeline_state.qpos[0])
    assert float(s_slope.obs[0]) == pytest.approx(float(s_flat.obs[0]) - x * math.tan(slope.slope), abs=1e-6)
    assert float(s_slope.obs[0]) == pytest.approx(float(s_flat.obs[0]), abs=1e-3)  # |x| <= 5e-3 at reset
    np.testing.assert_allclose(np.asarray(s_slope.obs[1:]), np.asarray(s_flat.obs[1:]))
    # 10 m up the slope, 1.25 m above it: healthy. 0.5 m above it (world z 1.37): unhealthy on the
    # slope, though the same qpos is healthy on the flat floor.
    up = q0.at[0].set(10.0).at[1].set(10.0 * math.tan(slope.slope))
    assert float(slope.height(up)) == pytest.approx(1.25, abs=1e-5) and bool(slope.is_healthy(up, jnp.zeros(6)))
    low = up.at[1].add(-0.75)
    assert float(slope.height(low)) == pytest.approx(0.5, abs=1e-5)
    assert not bool(slope.is_healthy(low, jnp.zeros(6))) and bool(flat.is_healthy(low, jnp.zeros(6)))


@pytest.mark.parametrize("flat, slope", [("hopper", "slope_hopper"), ("walker2d", "slope_walker2d")])
def test_slope_reward_is_forward_velocity_alone(compiled, flat, slope):
    """Slope tasks: reward = x velocity (DESIGN.md section 3); the flat tasks keep Gym's +1 healthy and
    -1e-3 ||a||^2. The x velocity is (x' - x) / dt of the torso, from MuJoCo's qpos."""
    for name, bonus, ctrl_w in ((flat, 1.0, 1e-3), (slope, 0.0, 0.0)):
        c = compiled(name)
        state = c.reset(jax.random.PRNGKey(2))
        action = jnp.linspace(-0.8, 0.8, c.env.action_size)
        nxt = c.step(state, action)
        vx = (float(nxt.pipeline_state.qpos[0]) - float(state.pipeline_state.qpos[0])) / c.env.unwrapped.dt
        assert float(nxt.metrics["x_velocity"]) == pytest.approx(vx, abs=1e-4)
        want = vx + bonus - ctrl_w * float(jnp.sum(action ** 2))
        assert float(nxt.reward) == pytest.approx(want, abs=1e-4) and float(nxt.done) == 0.0, name


@pytest.mark.parametrize("bad", [0.5, 0.0, 15.5, -5.0])
def test_slope_angle_out_of_range_is_rejected(bad):
    for factory in (loco.slope_hopper, loco.slope_walker2d):
        with pytest.raises(ValueError, match=r"theta must be in \[1, 15\] degrees"):
            factory(theta=bad)


def _leg_geometry(model, leg):
    g_shin = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, leg["shin"])
    g_foot = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, leg["foot"])
    shin_length = 2.0 * model.geom_size[g_shin, 1]  # capsule half-length
    foot_offset = np.linalg.norm(model.geom_pos[g_foot])  # foot sphere from the ankle
    ranges = [model.jnt_range[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)].copy() for j in leg["joints"]]
    return shin_length, foot_offset, ranges


@pytest.mark.parametrize("k", loco.CRIPPLE_K_VALUES)
def test_crippled_ant_geometry_and_ranges(k):
    base = loco._ant_spec().compile()
    model = loco.crippled_ant_spec(k).compile()
    for leg in loco.CRIPPLED_LEGS.values():
        shin0, foot0, ranges0 = _leg_geometry(base, leg)
        shin, foot, ranges = _leg_geometry(model, leg)
        assert shin0 == pytest.approx(math.hypot(0.4, 0.4))
        assert shin == pytest.approx(shin0 / 2) and foot == pytest.approx(foot0 / 2)
        for r0, r in zip(ranges0, ranges):
            assert r[1] - r[0] == pytest.approx(k * (r0[1] - r0[0]))
            assert r.mean() == pytest.approx(r0.mean())
    crippled = {j for leg in loco.CRIPPLED_LEGS.values() for j in leg["joints"]}
    for i in range(model.nu):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, model.actuator_trnid[i, 0])
        scale = k if name in crippled else 1.0
        np.testing.assert_allclose(model.actuator_ctrlrange[i], scale * base.actuator_ctrlrange[i])
    # The other two legs are untouched.
    np.testing.assert_allclose(model.geom_size[-4:], base.geom_size[-4:])
    env = loco.crippled_ant(k)
    # every hinge has its (shrunk) range as bounds, and the start pose lies inside them
    hinges = [model.jnt_qposadr[j] for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    np.testing.assert_array_equal(np.stack([env._joint_lo, env._joint_hi])[:, hinges], model.jnt_range[1:].T)
    assert np.all(env.init_qpos >= env._joint_lo) and np.all(env.init_qpos <= env._joint_hi)
    # ... which moved the ankles out of qpos0 = 0 (outside Ant's [30, 70] degree range) onto their bound
    assert np.any(env.init_qpos != model.qpos0)


def test_fused_ant_is_the_same_body():
    """Ant's jointless leg bodies are fused into the torso (as brax's loader does): 4 fewer bodies,
    the same mass, and MuJoCo C steps both models to the same states through floor contacts."""
    fused = loco._ant_spec().compile()
    spec = loco._ant_spec()
    spec.compiler.fusestatic = False
    unfused = spec.compile()
    assert (fused.nbody, unfused.nbody) == (10, 14) and fused.nq == unfused.nq and fused.nv == unfused.nv
    assert fused.body_mass.sum() == pytest.approx(unfused.body_mass.sum(), rel=1e-12)
    rng = np.random.default_rng(0)
    d_fused, d_unfused = mujoco.MjData(fused), mujoco.MjData(unfused)
    for d in (d_fused, d_unfused):
        d.qpos[:] = fused.qpos0
    touched = False
    for _ in range(40):
        a = rng.uniform(-1.0, 1.0, fused.nu)
        for d, m in ((d_fused, fused), (d_unfused, unfused)):
            d.ctrl[:] = a
            for _ in range(5):
                mujoco.mj_step(m, d)
        touched |= d_fused.ncon > 0
        np.testing.assert_allclose(d_fused.qvel, d_unfused.qvel, atol=1e-8)
    assert touched


@pytest.mark.parametrize("bad", [0.0, 0.3, 2.0])
def test_crippled_ant_rejects_other_k(bad):
    with pytest.raises(ValueError, match=r"k must be one of \(0.01, 0.25, 0.5, 0.75, 1.0\)"):
        loco.crippled_ant(bad)


def test_time_limit_truncation_versus_termination(compiled):
    """At the 1000th step a healthy hopper is truncated (done, truncation = 1); a fallen one is
    terminated (done = 1, truncation = 0); earlier, a fall is a termination only."""
    c = compiled("hopper")
    state = c.reset(jax.random.PRNGKey(6))
    last = state.replace(info=dict(state.info, steps=jnp.asarray(999, jnp.int32)))
    cut = c.step(last, jnp.zeros(3))
    assert (float(cut.done), float(cut.info["truncation"]), int(cut.info["steps"])) == (1.0, 1.0, 1000)
    data = state.pipeline_state
    fallen = state.replace(pipeline_state=data.replace(qpos=data.qpos.at[2].set(0.5)))  # torso tilted 0.5 rad
    end = c.step(fallen.replace(info=dict(last.info)), jnp.zeros(3))
    assert (float(end.done), float(end.info["truncation"])) == (1.0, 0.0)
    early = c.step(fallen, jnp.zeros(3))
    assert (float(early.done), float(early.info["truncation"]), int(early.info["steps"])) == (1.0, 0.0, 1)
    mid = c.step(state, jnp.zeros(3))
    assert (float(mid.done), float(mid.info["truncation"])) == (0.0, 0.0)


def test_trainer_runs_one_iteration_on_hopper(tiny_config):
    """The trainer, unchanged, vmaps the MJX task: one CAIRL iteration on 4 hoppers."""
    from cairl_jax.config import HParams
    from cairl_jax.methods import METHODS
    from cairl_jax.train import make_trainer
    from cairl_jax.types import Transition

    config = dataclasses.replace(tiny_config, env="hopper", num_envs=4, unroll_length=4, policy="gaussian")
    env = envs_mjx.make("hopper")
    n = 32
    keys = jax.random.split(jax.random.PRNGKey(7), 3)
    expert = Transition(obs=jax.random.normal(keys[0], (n, 11)), action=jax.random.uniform(keys[1], (n, 3), minval=-0.9,
                        maxval=0.9), reward=jnp.zeros(n), next_obs=jax.random.normal(keys[2], (n, 11)),
                        terminated=jnp.zeros(n), truncated=jnp.zeros(n), log_prob=jnp.zeros(n), extras={})
    trainer = make_trainer(config, env, METHODS[config.algo])
    hp = HParams().as_arrays()
    state = trainer.init(jax.random.PRNGKey(8), hp, expert)
    state, metrics = jax.jit(trainer.step)(state, hp, expert)
    assert int(state.iteration) == 1
    for leaf in jax.tree_util.tree_leaves(state.params):
        assert np.all(np.isfinite(np.asarray(leaf)))
    assert state.envs.state.obs.shape == (4, 11)


def _model_arrays(env):
    u = env.unwrapped
    m = u.mjx_model
    return {"geom_quat": m.geom_quat, "jnt_range": m.jnt_range, "actuator_ctrlrange": m.actuator_ctrlrange,
            "tan_slope": u._tan_slope, "joint_lo": u._joint_lo, "joint_hi": u._joint_hi, "init_qpos": u._init_qpos}


@pytest.mark.parametrize("name, field, built, other", [("slope_hopper", "theta", 5.0, 12.0),
                                                       ("crippled_ant", "k", 0.5, 0.25)])  # slope_walker2d: slope_hopper's code
def test_a_task_parameter_as_data_is_the_env_built_with_it(name, field, built, other):
    """with_task_param(v) replaces exactly the model arrays that building the task with v changes;
    NaN keeps the env as built; both under jit, as a lane of a vmapped program would see them."""
    env, target = envs_mjx.make(name, **{field: built}), envs_mjx.make(name, **{field: other})
    assert env.task_param_name == field and env.task_param_value == pytest.approx(built)
    varied = jax.jit(lambda v: _model_arrays(env.with_task_param(v)))
    for k, v in varied(other).items():
        np.testing.assert_allclose(np.asarray(v, np.float32), np.asarray(_model_arrays(target)[k], np.float32),
                                   rtol=1e-6, atol=1e-6, err_msg=k)
    for k, v in varied(np.nan).items():
        np.testing.assert_array_equal(np.asarray(v, np.float32), np.asarray(_model_arrays(env)[k], np.float32),
                                      err_msg=k)
    plain = envs_mjx.make("hopper")
    assert plain.with_task_param(3.0) is plain and plain.task_param_name is None


def test_lanes_of_one_program_roll_out_in_their_own_tilted_env():
    """rollout.unroll with a per-lane task parameter, vmapped over lanes [12, NaN], gives the 12 lane the
    transitions of the env built with theta 12 (5 steps: vmapped numerics agree to 1e-5)."""
    from cairl_jax import normalization, rollout
    from cairl_jax.networks import tanh_gaussian_policy

    env5, env12 = envs_mjx.make("slope_hopper", theta=5.0), envs_mjx.make("slope_hopper", theta=12.0)
    policy = tanh_gaussian_policy(env5.action_size, (8,))
    params, stats = policy.init(jax.random.PRNGKey(0), env5.observation_size), normalization.init(env5.observation_size)
    key = jax.random.PRNGKey(1)

    def roll(env, task_param):
        carry = rollout.init_envs(env, key, 3, task_param)
        return rollout.unroll(env, policy, params, stats, carry, key, 5, task_param)[1]

    lanes = jax.jit(jax.vmap(lambda p: roll(env5, p)))(jnp.array([12.0, jnp.nan]))
    alone = jax.jit(lambda: roll(env12, None))()  # (the NaN lane's env is env5 bitwise: the test above)
    np.testing.assert_allclose(lanes.next_obs[0], alone.next_obs, atol=1e-5)
    np.testing.assert_allclose(lanes.reward[0], alone.reward, atol=1e-5)
    assert np.max(np.abs(lanes.next_obs[0] - lanes.next_obs[1])) > 1e-3  # the two lanes' floors differ
