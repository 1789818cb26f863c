"""MuJoCo locomotion tasks (Gym-v3 style) as pure MJX functions behind the `Env` interface.

Each task compiles one MuJoCo model (brax's XML asset, optionally edited with `mujoco.MjSpec`),
puts it on the device with `mjx.put_model` and advances it with `n_frames` calls of `mjx.step`
per environment step, all under `jax.jit`/`jax.vmap` like any other `Env` of this package.
`State.pipeline_state` is the `mjx.Data`; `State.done` is 1.0 on a true termination only (the
body became unhealthy); time limits come from `TimeLimit` (see `envs_mjx.make`).

Observations, rewards and terminations follow Gym's v3 MuJoCo tasks, with two brax-isms:
Ant's observation leaves out the external contact forces (27 dims, as brax and Gym v4 with
`use_contact_forces=False`), and Ant starts from brax's `init_qpos` (ankles bent into their
joint ranges) instead of `qpos0`. Heights and x positions are read from `qpos` (the root
joints sit at the torso's origin in these assets), so they are exact after a step, not the
kinematics of the step's last substep.

Tasks (factories below):
  hopper, walker2d, halfcheetah: planar, obs = [height, qpos[2:], clip(qvel, +-10)]
    (halfcheetah: the raw `qpos[1:]`, unclipped qvel, no termination, as Gym).
  ant: obs = [qpos[2:], qvel], 27 dims.
  humanoid: obs = [qpos[2:], qvel], 45 dims (no cinert / cvel / qfrc_actuator / cfrc_ext);
    reward = 1.25 x the center of mass's x velocity + 5 - 0.1 ||ctrl||^2.
  slope_hopper, slope_walker2d: the floor tilted by `theta` degrees (uphill along +x); reward = x velocity.
  crippled_ant: two front legs' lower segments halved, their joint ranges and motors' control
    ranges scaled by `k`; reward = x velocity.
  multigoal_ant: Ant with four goals at (+-30, 0), (0, +-30), obs = [torso xy, qpos[7:]] (10
    dims), reward = speed towards the nearest goal; ends at a goal (`MultiGoalAnt`).
"""
from __future__ import annotations

import contextlib
import copy
import functools
import importlib.resources
import io
import math
import sys
import types
import warnings
from typing import Callable, NamedTuple, Optional, Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

with contextlib.redirect_stdout(io.StringIO()) as _import_output:
    from mujoco import mjx  # prints "Failed to import warp" where its optional warp backend is absent
sys.stdout.write("".join(line for line in _import_output.getvalue().splitlines(True) if "warp" not in line))

from envs_mjx.base import Env, GoalSet, State, goal_reached

# Default time limit of every task here (Gym's v3 MuJoCo tasks) but multigoal_ant.
EPISODE_LENGTH = 1000
# multigoal_ant's: our choice (the paper gives none). A goal is 29 m from the start; Ant's
# dt is 0.05 s, so 500 steps (25 s) need a mean speed of ~1.2 m/s towards it.
MULTIGOAL_ANT_EPISODE_LENGTH = 500
# multigoal_ant's goals, in multigoal's order (east first), and the radius that ends an episode.
MULTIGOAL_ANT_GOALS = ((30.0, 0.0), (-30.0, 0.0), (0.0, 30.0), (0.0, -30.0))
MULTIGOAL_ANT_GOAL_RADIUS = 1.0
# What the multigoal_ant policy sees: the paper's [torso xy, joint angles], or those and the rest of the state.
MULTIGOAL_ANT_OBSERVATIONS = ("paper", "full")

# Valid parameter values.
SLOPE_DEGREES_RANGE = (1.0, 15.0)
CRIPPLE_K_VALUES = (0.01, 0.25, 0.5, 0.75, 1.0)

# The legs `crippled_ant` disables, by their joint names in brax's ant.xml, and the geoms of
# their lower segments (shin capsule, foot sphere).
CRIPPLED_LEGS = types.MappingProxyType(
    {
        "front_left": {"joints": ("hip_1", "ankle_1"), "shin": "left_ankle_geom", "foot": "left_foot_geom"},
        "front_right": {"joints": ("hip_2", "ankle_2"), "shin": "right_ankle_geom", "foot": "right_foot_geom"},
    }
)


# Physics presets: which model file a task starts from and which simulation options it keeps.
PHYSICS = types.MappingProxyType(
    {
        "fast": "brax's MJX assets and settings: Euler, 4 (ant, humanoid: 1) solver iterations, contacts on "
                "the feet (and a few parts) only, margin 0; cheap and fixed work under vmap",
        "standard": "Gymnasium v4's own model files: their integrator (RK4; halfcheetah Euler), solver and "
                    "iterations (100 Newton / 50 line search; humanoid 50), every body geom colliding with the "
                    "floor (hopper, humanoid: also with each other), their margins; humanoid's PGS solver, "
                    "which MJX lacks, becomes Newton",
    }
)
DEFAULT_PHYSICS = "fast"
GYMNASIUM_INSTALL_HINT = "pip install 'gymnasium[mujoco]>=1.0,<2' (or `make install`, which includes it)"


def check_physics(physics: str) -> str:
    """`physics` if it is a preset name, else ValueError listing them."""
    if physics not in PHYSICS:
        raise ValueError(f"unknown physics preset {physics!r}; valid presets: {', '.join(PHYSICS)}")
    return physics


def asset_path(name: str, physics: str = DEFAULT_PHYSICS) -> str:
    """Path of the MJCF asset `name` (e.g. "hopper.xml"): brax's (`fast`) or Gymnasium's (`standard`)."""
    if check_physics(physics) == "fast":
        return str(importlib.resources.files("brax") / "envs" / "assets" / name)
    try:
        root = importlib.resources.files("gymnasium")
    except ModuleNotFoundError:
        raise ValueError(f"physics 'standard' reads Gymnasium's v4 model files, and gymnasium is not "
                         f"installed: {GYMNASIUM_INSTALL_HINT}") from None
    return str(root / "envs" / "mujoco" / "assets" / name)


def load_spec(name: str, physics: str = DEFAULT_PHYSICS) -> mujoco.MjSpec:
    """A fresh, editable `MjSpec` of the asset `name` under the preset `physics`.

    `fast` also sets brax's MJX solver settings for the task; `standard` keeps Gymnasium's options
    except where MJX has no equivalent (PGS -> Newton, same iterations).
    """
    spec = mujoco.MjSpec.from_file(asset_path(name, physics))
    if physics == "standard" and spec.option.solver == mujoco.mjtSolver.mjSOL_PGS:
        spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON  # MJX implements CG and Newton only
    return spec


def _numeric(model: mujoco.MjModel, name: str) -> Optional[np.ndarray]:
    """The custom numeric field `name` of `model`, or None."""
    for i in range(model.nnumeric):
        if model.numeric(i).name == name:
            return np.array(model.numeric(i).data, dtype=np.float64)
    return None


# clip_init_qpos keeps the start pose this far (rad / m) inside the joint ranges: on a bound exactly,
# MJX counts the limit as active and MuJoCo C does not (their velocities then differ by 1e-2 from the
# first step on crippled_ant; 1e-3 inside, by 1e-4 over 25 steps).
START_POSE_MARGIN = 1e-3


class Locomotion(Env):
    """A MuJoCo body rewarded for moving along +x, on MJX.

    Reward per step: `forward_weight * vx + healthy_reward - ctrl_cost_weight * ||u||^2`, with
    `vx = (x' - x) / dt` the torso's (or, `forward_com`, the center of mass's) x velocity over
    the step (`dt = n_frames * timestep`) and `u` the control (the action, or with
    `action_to_ctrlrange` the action mapped onto the actuators' ranges).
    Termination (`done = 1`): the body is unhealthy after the step, i.e. its height leaves
    `healthy_z_range`, or (planar bodies) the torso angle `qpos[2]` leaves
    `healthy_angle_range`, or an entry of `[qpos[2:], qvel]` leaves `healthy_state_range`.

    The "height" is the torso's vertical distance above the floor, `z - x * tan(slope)`, with
    `z` and `x` the torso position (for a flat floor, `slope = 0`, just `z`).

    Args:
      model: the compiled MuJoCo model; kept as `mj_model` (e.g. to compare with MuJoCo C).
      n_frames: physics substeps per environment step.
      planar: True for x-z bodies with root joints rootx, rootz, rooty (qpos[0:3]); False for a
        free root joint (qpos[0:3] position, qpos[3:7] quaternion).
      obs_height: planar only; True: obs[0] is the height above the floor (Gym hopper/walker2d,
        whose rootz joint has ref = torso height); False: the raw rootz displacement `qpos[1]`.
      qvel_clip: velocities in the observation are clipped to +-qvel_clip (None: unclipped).
      reset_noise_scale: reset adds U(-s, s) noise to `init_qpos`, and to zero velocities
        U(-s, s) (`qvel_noise="uniform"`) or s * N(0, 1) (`qvel_noise="normal"`).
      init_qpos: [nq] the noise-free start pose; None: the model's `qpos0`.
      clip_init_qpos: clip the start pose of limited hinge/slide joints into their ranges (to
        START_POSE_MARGIN inside them).
      slope: floor tilt in radians about the y axis; the floor is `z = x * tan(slope)`.
      terminate_when_unhealthy: False: never terminate, and pay the healthy bonus only while
        healthy.
      action_to_ctrlrange: map the action in [-1, 1] affinely onto each actuator's ctrlrange
        (brax's Humanoid); False: ctrl = action (MuJoCo clamps it to the ctrlrange).
      forward_com: vx and metrics["x_position"] are the whole body's center of mass (Gym's
        Humanoid `mass_center`), from an extra `mjx.kinematics` pass on each qpos.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        n_frames: int,
        planar: bool,
        obs_height: bool = True,
        qvel_clip: Optional[float] = None,
        forward_weight: float = 1.0,
        healthy_reward: float = 1.0,
        ctrl_cost_weight: float = 1e-3,
        healthy_z_range: Optional[Sequence[float]] = None,
        healthy_angle_range: Optional[Sequence[float]] = None,
        healthy_state_range: Optional[Sequence[float]] = None,
        terminate_when_unhealthy: bool = True,
        reset_noise_scale: float = 5e-3,
        qvel_noise: str = "uniform",
        init_qpos: Optional[Sequence[float]] = None,
        clip_init_qpos: bool = False,
        slope: float = 0.0,
        action_to_ctrlrange: bool = False,
        forward_com: bool = False,
    ):
        if n_frames < 1:
            raise ValueError(f"n_frames must be >= 1, got {n_frames}")
        if qvel_noise not in ("uniform", "normal"):
            raise ValueError(f"qvel_noise must be 'uniform' or 'normal', got {qvel_noise!r}")
        self.mj_model = model
        self.mjx_model = mjx.put_model(model, impl="jax")
        self.n_frames = int(n_frames)
        self.dt = float(model.opt.timestep) * self.n_frames
        self.planar = bool(planar)
        self.obs_height = bool(obs_height)
        self.qvel_clip = qvel_clip
        self.forward_weight = float(forward_weight)
        self.healthy_reward = float(healthy_reward)
        self.ctrl_cost_weight = float(ctrl_cost_weight)
        self.healthy_z_range = None if healthy_z_range is None else tuple(map(float, healthy_z_range))
        self.healthy_angle_range = None if healthy_angle_range is None else tuple(map(float, healthy_angle_range))
        self.healthy_state_range = None if healthy_state_range is None else tuple(map(float, healthy_state_range))
        self.terminate_when_unhealthy = bool(terminate_when_unhealthy)
        self.reset_noise_scale = float(reset_noise_scale)
        self.qvel_noise = qvel_noise
        self.slope = float(slope)
        self._tan_slope = math.tan(self.slope)
        # torso z = qpos[1] + z0 (planar bodies): the root body's height in the model minus the rootz
        # joint's reference (brax's assets: no ref, so z0 = 1.25; Gymnasium's: ref 1.25, so z = qpos[1],
        # the value Gymnasium reads as the height).
        self._z0 = float(model.body_pos[model.jnt_bodyid[1], 2] - model.qpos0[1]) if self.planar else 0.0

        qpos = np.array(model.qpos0 if init_qpos is None else init_qpos, dtype=np.float64)
        if qpos.shape != (model.nq,):
            raise ValueError(f"init_qpos must have shape ({model.nq},), got {qpos.shape}")
        self._raw_init_qpos = qpos.copy()  # before clipping: another task parameter clips it anew
        # set by the tasks with a parameter (with_task_param): its name, its built value, the variant maker
        self.task_param_name, self.task_param_value, self._vary = None, None, None
        self._joint_lo, self._joint_hi = self._limited_ranges(model)
        self.clip_init_qpos = bool(clip_init_qpos)
        if self.clip_init_qpos:
            qpos = np.clip(qpos, self._joint_lo + START_POSE_MARGIN, self._joint_hi - START_POSE_MARGIN)
        qpos.setflags(write=False)
        self._init_qpos = qpos
        self.action_to_ctrlrange = bool(action_to_ctrlrange)
        if self.action_to_ctrlrange and not np.all(model.actuator_ctrllimited):
            raise ValueError("action_to_ctrlrange needs every actuator ctrl-limited")
        self._ctrl_lo = np.array(model.actuator_ctrlrange[:, 0], dtype=np.float32)
        self._ctrl_hi = np.array(model.actuator_ctrlrange[:, 1], dtype=np.float32)
        self.forward_com = bool(forward_com)
        self._body_mass = np.array(model.body_mass, dtype=np.float32)

    @staticmethod
    def _limited_ranges(model: mujoco.MjModel):
        """[nq] lower and upper bounds: the ranges of limited 1-dof joints, +-inf elsewhere."""
        lo, hi = np.full(model.nq, -np.inf), np.full(model.nq, np.inf)
        for j in range(model.njnt):
            # int(): a numpy int32 is not `in` a tuple of mjtJoint members, though it compares == to one
            one_dof = int(model.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
            if one_dof and model.jnt_limited[j]:
                a = model.jnt_qposadr[j]
                lo[a], hi[a] = model.jnt_range[j]
        return lo, hi

    def with_task_param(self, value) -> "Locomotion":
        """This env with its task parameter (`task_param_name`: slope_*'s theta in degrees,
        crippled_ant's k) at `value`, a float32 scalar that may be traced, e.g. one per lane of a
        vmapped sweep: the MJX model's arrays that depend on it are replaced, nothing is recompiled.
        NaN: the value the env was built with (bitwise the same env). Other tasks return themselves.
        The value is not range-checked here (it may be traced): the caller checks it."""
        return self if self._vary is None else self._vary(self, jnp.asarray(value, jnp.float32))

    @property
    def init_qpos(self) -> np.ndarray:
        """[nq] the noise-free start pose (read-only)."""
        return self._init_qpos

    @property
    def observation_size(self) -> int:
        m = self.mj_model
        return (m.nq - 1 if self.planar else m.nq - 2) + m.nv

    @property
    def action_size(self) -> int:
        return int(self.mj_model.nu)

    # --- state readouts (qpos [nq], qvel [nv] -> scalars / [obs_size]) ---

    def torso_x(self, qpos: jax.Array) -> jax.Array:
        """[] the torso's x position."""
        return qpos[0]

    def torso_z(self, qpos: jax.Array) -> jax.Array:
        """[] the torso's (world) z position."""
        return qpos[1] + self._z0 if self.planar else qpos[2]

    def center_of_mass(self, qpos: jax.Array) -> jax.Array:
        """[3] the whole body's center of mass at qpos [nq] (mass-weighted body COMs, `xipos`)."""
        data = mjx.kinematics(self.mjx_model, self.init_data(qpos, jnp.zeros(self.mj_model.nv)))
        mass = jnp.asarray(self._body_mass, data.xipos.dtype)
        return jnp.sum(mass[:, None] * data.xipos, axis=0) / jnp.sum(mass)

    def forward_x(self, qpos: jax.Array) -> jax.Array:
        """[] the x position whose velocity is rewarded: the torso's, or (`forward_com`) the COM's."""
        return self.center_of_mass(qpos)[0] if self.forward_com else self.torso_x(qpos)

    def height(self, qpos: jax.Array) -> jax.Array:
        """[] the torso's vertical distance above the floor, z - x * tan(slope)."""
        return self.torso_z(qpos) - self.torso_x(qpos) * self._tan_slope

    def observe(self, qpos: jax.Array, qvel: jax.Array) -> jax.Array:
        """qpos [nq], qvel [nv] -> obs [observation_size] float32."""
        if self.qvel_clip is not None:
            qvel = jnp.clip(qvel, -self.qvel_clip, self.qvel_clip)
        if self.planar:
            first = self.height(qpos) if self.obs_height else qpos[1]
            pos = jnp.concatenate([first[None], qpos[2:]])
        else:
            pos = qpos[2:].at[0].set(self.height(qpos))
        return jnp.concatenate([pos, qvel]).astype(jnp.float32)

    def is_healthy(self, qpos: jax.Array, qvel: jax.Array) -> jax.Array:
        """[] bool: the body is within its healthy ranges."""
        ok = jnp.ones((), bool)
        if self.healthy_z_range is not None:
            z = self.height(qpos)
            ok &= (z > self.healthy_z_range[0]) & (z < self.healthy_z_range[1])
        if self.healthy_angle_range is not None:
            ok &= (qpos[2] > self.healthy_angle_range[0]) & (qpos[2] < self.healthy_angle_range[1])
        if self.healthy_state_range is not None:
            s = jnp.concatenate([qpos[2:], qvel])
            ok &= jnp.all((s > self.healthy_state_range[0]) & (s < self.healthy_state_range[1]))
        return ok

    # --- Env interface ---

    def init_data(self, qpos: jax.Array, qvel: jax.Array) -> mjx.Data:
        """The mjx.Data at (qpos [nq], qvel [nv]), zero controls; derived fields not computed yet."""
        data = mjx.make_data(self.mjx_model, impl="jax")
        return data.replace(qpos=jnp.asarray(qpos, data.qpos.dtype), qvel=jnp.asarray(qvel, data.qvel.dtype))

    def reset(self, rng: jax.Array) -> State:
        """rng: a PRNG key -> State at a noisy start pose; info["rng"] is the next key."""
        rng, k_pos, k_vel = jax.random.split(rng, 3)
        m, s = self.mj_model, self.reset_noise_scale
        qpos = jnp.asarray(self._init_qpos, jnp.float32) + jax.random.uniform(k_pos, (m.nq,), minval=-s, maxval=s)
        if self.clip_init_qpos:
            qpos = jnp.clip(qpos, self._joint_lo + START_POSE_MARGIN, self._joint_hi - START_POSE_MARGIN)
        if self.qvel_noise == "uniform":
            qvel = jax.random.uniform(k_vel, (m.nv,), minval=-s, maxval=s)
        else:
            qvel = s * jax.random.normal(k_vel, (m.nv,))
        data = self.init_data(qpos, qvel)
        zero = jnp.zeros((), jnp.float32)
        metrics = {"x_position": self.forward_x(data.qpos).astype(jnp.float32), "x_velocity": zero,
                   "reward_forward": zero, "reward_healthy": zero, "reward_ctrl": zero,
                   "height": self.height(data.qpos).astype(jnp.float32)}
        return State(pipeline_state=data, obs=self.observe(data.qpos, data.qvel), reward=zero, done=zero,
                     metrics=metrics, info={"rng": rng})

    def to_ctrl(self, action: jax.Array) -> jax.Array:
        """action [nu] in [-1, 1] -> ctrl [nu]: the action, or mapped onto the ctrlrange."""
        if self.action_to_ctrlrange:
            return self._ctrl_lo + (action + 1.0) * 0.5 * (self._ctrl_hi - self._ctrl_lo)
        return action

    def physics_step(self, data: mjx.Data, ctrl: jax.Array) -> mjx.Data:
        """data, ctrl [nu] -> data after n_frames mjx.step calls with this ctrl.

        MuJoCo clamps ctrl to the actuators' ctrlrange (all of them are ctrl-limited here)."""
        data = data.replace(ctrl=jnp.asarray(ctrl, data.ctrl.dtype))
        return jax.lax.fori_loop(0, self.n_frames, lambda _, d: mjx.step(self.mjx_model, d), data)

    def step(self, state: State, action: jax.Array) -> State:
        """action [nu] in [-1, 1] (clipped) -> State one env step (n_frames substeps) later."""
        ctrl = self.to_ctrl(jnp.clip(jnp.asarray(action, jnp.float32), -1.0, 1.0))
        data0 = state.pipeline_state
        data = self.physics_step(data0, ctrl)
        x_after = self.forward_x(data.qpos)
        x_velocity = (x_after - self.forward_x(data0.qpos)) / self.dt
        healthy = self.is_healthy(data.qpos, data.qvel)
        forward = self.forward_weight * x_velocity
        if self.terminate_when_unhealthy:
            healthy_bonus = jnp.full((), self.healthy_reward)
            done = 1.0 - healthy.astype(jnp.float32)
        else:
            healthy_bonus = self.healthy_reward * healthy.astype(jnp.float32)
            done = jnp.zeros((), jnp.float32)
        ctrl_cost = self.ctrl_cost_weight * jnp.sum(jnp.square(ctrl))
        reward = forward + healthy_bonus - ctrl_cost
        metrics = dict(state.metrics, x_position=x_after.astype(jnp.float32),
                       x_velocity=x_velocity.astype(jnp.float32), reward_forward=forward.astype(jnp.float32),
                       reward_healthy=healthy_bonus.astype(jnp.float32), reward_ctrl=(-ctrl_cost).astype(jnp.float32),
                       height=self.height(data.qpos).astype(jnp.float32))
        return state.replace(pipeline_state=data, obs=self.observe(data.qpos, data.qvel),
                             reward=reward.astype(jnp.float32), done=done, metrics=metrics)


# --- model building ---


def _set_solver(spec: mujoco.MjSpec, iterations: int, ls_iterations: int) -> None:
    """Few solver iterations, as brax's MJX tasks use: cheap, and fixed work under vmap."""
    spec.option.iterations = iterations
    spec.option.ls_iterations = ls_iterations


def tilt_floor(spec: mujoco.MjSpec, theta_degrees: float, floor: str = "floor") -> mujoco.MjSpec:
    """Rotates the plane geom `floor` by -theta about the world y axis, in place.

    The plane's normal becomes (-sin theta, 0, cos theta): the floor is `z = x * tan(theta)`,
    uphill along +x. The orientation is the geom's quaternion, which MJX keeps in
    `mjx.Model.geom_quat`: another angle needs no recompilation (replace that row).
    """
    half = math.radians(theta_degrees) / 2.0
    spec.geom(floor).quat = [math.cos(half), 0.0, -math.sin(half), 0.0]
    return spec


def _vary_theta(env: Locomotion, theta: jax.Array) -> Locomotion:
    """`env` (a slope task) with its floor at `theta` degrees: the floor's row of the MJX model's
    geom_quat (as `tilt_floor` sets it) and the tan(theta) of the height readout."""
    built = jnp.isnan(theta)
    half = jnp.deg2rad(theta) / 2.0
    zero = jnp.zeros_like(half)
    floor = env.mj_model.geom("floor").id
    quat = jnp.where(built, env.mjx_model.geom_quat[floor], jnp.stack([jnp.cos(half), zero, -jnp.sin(half), zero]))
    varied = copy.copy(env)
    varied.mjx_model = env.mjx_model.replace(geom_quat=env.mjx_model.geom_quat.at[floor].set(quat))
    varied._tan_slope = jnp.where(built, env._tan_slope, jnp.tan(2.0 * half))
    return varied


def _check_theta(theta: float) -> float:
    lo, hi = SLOPE_DEGREES_RANGE
    if not (lo <= theta <= hi):
        raise ValueError(f"theta must be in [{lo:g}, {hi:g}] degrees, got {theta}")
    return float(theta)


def _planar_model(xml: str, theta: float = 0.0, physics: str = DEFAULT_PHYSICS) -> mujoco.MjModel:
    """hopper.xml / walker2d.xml under `physics`, its floor tilted by theta degrees if theta != 0."""
    spec = load_spec(xml, physics)
    if physics == "fast":
        _set_solver(spec, iterations=4, ls_iterations=6)
    if theta:
        tilt_floor(spec, theta)
    return spec.compile()


# The slope tasks' reward is the forward velocity alone (DESIGN.md section 3): no healthy bonus, so a
# policy that merely stays up scores 0, and no control cost.
_GYM_REWARD = dict(healthy_reward=1.0, ctrl_cost_weight=1e-3)
_VELOCITY_REWARD = dict(healthy_reward=0.0, ctrl_cost_weight=0.0)


def _hopper(model: mujoco.MjModel, slope: float, reward: dict) -> Locomotion:
    return Locomotion(model, n_frames=4, planar=True, qvel_clip=10.0,
                      healthy_z_range=(0.7, math.inf), healthy_angle_range=(-0.2, 0.2),
                      healthy_state_range=(-100.0, 100.0), reset_noise_scale=5e-3, slope=slope, **reward)


def _walker(model: mujoco.MjModel, slope: float, reward: dict) -> Locomotion:
    return Locomotion(model, n_frames=4, planar=True, qvel_clip=10.0,
                      healthy_z_range=(0.8, 2.0), healthy_angle_range=(-1.0, 1.0), reset_noise_scale=5e-3,
                      slope=slope, **reward)


def hopper(physics: str = DEFAULT_PHYSICS) -> Locomotion:
    """Hopper (Gym v3/v4): obs [11], action [3], dt = 4 x 0.002 s; healthy: z > 0.7, |angle| < 0.2.

    physics: a `PHYSICS` preset ("standard": Gymnasium's hopper.xml, RK4)."""
    return _hopper(_planar_model("hopper.xml", 0.0, check_physics(physics)), 0.0, _GYM_REWARD)


def walker2d(physics: str = DEFAULT_PHYSICS) -> Locomotion:
    """Walker2d (Gym v3/v4): obs [17], action [6], dt = 4 x 0.002 s; healthy: 0.8 < z < 2, |angle| < 1.

    physics: a `PHYSICS` preset ("standard": Gymnasium's v4 walker2d.xml, RK4)."""
    return _walker(_planar_model("walker2d.xml", 0.0, check_physics(physics)), 0.0, _GYM_REWARD)


def slope_hopper(theta: float = 5.0, physics: str = DEFAULT_PHYSICS) -> Locomotion:
    """Hopper on a floor tilted uphill along +x by `theta` degrees, theta in [1, 15].

    Height (obs[0] and the z > 0.7 health check) is the vertical distance from the slope,
    `z - x * tan(theta)`; reward = x velocity (no healthy bonus, no control cost; termination as `hopper`).
    The start pose is `hopper`'s (same slope-relative height, x = 0), so on steep slopes the toe
    starts inside the floor (3 cm at 15 degrees, none at 1); contact pushes it out in the first
    substeps.
    """
    theta = _check_theta(theta)
    return _with_theta(_hopper(_planar_model("hopper.xml", theta, check_physics(physics)), math.radians(theta),
                               _VELOCITY_REWARD))


def slope_walker2d(theta: float = 5.0, physics: str = DEFAULT_PHYSICS) -> Locomotion:
    """Walker2d on a floor tilted uphill along +x by `theta` degrees, theta in [1, 15].

    Height (obs[0] and the 0.8 < h < 2 health check) is `z - x * tan(theta)`; reward = x velocity
    (no healthy bonus, no control cost; termination as `walker2d`). The start pose is `walker2d`'s; at 15
    degrees the toes start 1.5 cm inside the floor.
    """
    theta = _check_theta(theta)
    return _with_theta(_walker(_planar_model("walker2d.xml", theta, check_physics(physics)), math.radians(theta),
                               _VELOCITY_REWARD))


def _with_theta(env: Locomotion) -> Locomotion:
    env.task_param_name, env.task_param_value, env._vary = "theta", math.degrees(env.slope), _vary_theta
    return env


def halfcheetah(physics: str = DEFAULT_PHYSICS) -> Locomotion:
    """HalfCheetah (Gym v3/v4): obs [17], action [6], dt = 5 x 0.01 s; reward vx - 0.1 ||a||^2, never terminates.

    physics: a `PHYSICS` preset ("standard": Gymnasium's half_cheetah.xml, Euler as there)."""
    spec = load_spec("half_cheetah.xml", check_physics(physics))
    if physics == "fast":
        _set_solver(spec, iterations=4, ls_iterations=6)
    with warnings.catch_warnings():  # the asset's settotalmass="14" still works, but warns
        warnings.filterwarnings("ignore", message=".*settotalmass.*")
        model = spec.compile()
    return Locomotion(model, n_frames=5, planar=True, obs_height=False, qvel_clip=None,
                      healthy_reward=0.0, ctrl_cost_weight=0.1, terminate_when_unhealthy=False,
                      reset_noise_scale=0.1, qvel_noise="normal")


def _ant_spec(physics: str = DEFAULT_PHYSICS) -> mujoco.MjSpec:
    spec = load_spec("ant.xml", check_physics(physics))
    if physics == "standard":  # Gymnasium's model as it is: RK4, Newton 100/50, every geom on the floor, margin 0.01
        return spec
    # Each leg's first body has no joint. The compiler fuses it into the torso, as brax's loader
    # does: MJX's kinematics run over 10 bodies instead of 14. The dynamics are the same, because
    # the fused bodies hold no colliding geom (`test_fused_ant_is_the_same_body`). Humanoid is left
    # unfused, because there fusion moves the feet's contacts to the shins and changes their softness.
    spec.compiler.fusestatic = True
    # brax's MJX settings for Ant: one Newton iteration, few line-search steps, no Euler damping.
    _set_solver(spec, iterations=1, ls_iterations=4)
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    return spec


def _ant(model: mujoco.MjModel, physics: str, cls: type = Locomotion, **overrides) -> Locomotion:
    # brax starts from the asset's custom `init_qpos`; Gymnasium's Ant-v4 from `qpos0`, though its
    # ant.xml carries the same custom field.
    init = _numeric(model, "init_qpos") if physics == "fast" else None
    kwargs = dict(n_frames=5, planar=False, qvel_clip=None, ctrl_cost_weight=0.5, healthy_z_range=(0.2, 1.0),
                  reset_noise_scale=0.1, qvel_noise="normal", init_qpos=init)
    kwargs.update(overrides)
    return cls(model, **kwargs)


def ant(physics: str = DEFAULT_PHYSICS) -> Locomotion:
    """Ant (Gym v3/v4 without contact forces): obs [27], action [8], dt = 5 x 0.01 s.

    Reward vx + 1 (healthy) - 0.5 ||a||^2; terminates when the torso height leaves (0.2, 1).
    physics "fast": brax's ant.xml, starting from its `init_qpos` (z 0.55, ankles bent);
    "standard": Gymnasium's ant.xml, starting from its `qpos0` (z 0.75, legs flat) as Ant-v4.
    """
    return _ant(_ant_spec(physics).compile(), physics)


def _scale_range(lo: float, hi: float, k: float) -> list:
    """[lo, hi] shrunk about its midpoint to width k * (hi - lo)."""
    mid, half = (lo + hi) / 2.0, (hi - lo) / 2.0
    return [mid - k * half, mid + k * half]


def crippled_ant_spec(k: float, physics: str = DEFAULT_PHYSICS) -> mujoco.MjSpec:
    """Ant's spec with the `CRIPPLED_LEGS` (both front legs) disabled by k:

    each such leg's lower segment (the shin capsule's `fromto` end and, in brax's asset, the foot
    sphere's position; Gymnasium's has no foot spheres) is halved; its hip and ankle joint ranges shrink about their midpoints to k times
    their width (the hip's [-30, 30] deg becomes [-30k, 30k]); the ctrlrange of the motors
    driving those joints becomes k * [-1, 1] (the action stays in [-1, 1]; MuJoCo clamps).
    """
    if k not in CRIPPLE_K_VALUES:
        raise ValueError(f"k must be one of {CRIPPLE_K_VALUES}, got {k}")
    spec = _ant_spec(physics)
    joints = set()
    for leg in CRIPPLED_LEGS.values():
        shin = spec.geom(leg["shin"])
        ft = np.array(shin.fromto, dtype=np.float64)
        shin.fromto = np.concatenate([ft[:3], ft[:3] + 0.5 * (ft[3:] - ft[:3])])
        foot = spec.geom(leg["foot"])
        if foot is not None:
            foot.pos = 0.5 * np.array(foot.pos, dtype=np.float64)
        for name in leg["joints"]:
            joint = spec.joint(name)
            joint.range = _scale_range(*joint.range, k)
            joints.add(name)
    for actuator in spec.actuators:
        if actuator.target in joints:
            actuator.ctrlrange = [k * c for c in actuator.ctrlrange]
    return spec


def crippled_ant(k: float = 0.5, physics: str = DEFAULT_PHYSICS) -> Locomotion:
    """Ant with both front legs crippled by k in {0.01, 0.25, 0.5, 0.75, 1.0} (`crippled_ant_spec`).

    Reward = x velocity only (no healthy bonus, no control cost); terminates as `ant`. The
    start pose is Ant's, clipped into the shrunk joint ranges (also after the reset noise).
    """
    env = _ant(crippled_ant_spec(k, physics).compile(), physics, healthy_reward=0.0, ctrl_cost_weight=0.0,
               clip_init_qpos=True)
    env.task_param_name, env.task_param_value, env._vary = "k", float(k), functools.partial(_vary_k, built_k=float(k))
    return env


def _vary_k(env: Locomotion, k: jax.Array, built_k: float) -> Locomotion:
    """`env` (crippled_ant built with `built_k`) crippled by `k` instead: the crippled joints' ranges
    (shrunk about their midpoints to k times Ant's width) and their motors' ctrlrange (k times
    Ant's) in the MJX model, the joint bounds of the start pose, and that pose clipped into them."""
    m, mj = env.mjx_model, env.mj_model
    built = jnp.isnan(k)
    crippled = {j for leg in CRIPPLED_LEGS.values() for j in leg["joints"]}
    joint_ids = [mj.joint(name).id for name in sorted(crippled)]
    motor_ids = [i for i in range(mj.nu) if mj.actuator_trnid[i, 0] in joint_ids]
    lo, hi = mj.jnt_range[joint_ids, 0], mj.jnt_range[joint_ids, 1]
    mid, full_half = (lo + hi) / 2.0, (hi - lo) / 2.0 / built_k  # Ant's own half-widths
    ranges = jnp.stack([mid - k * full_half, mid + k * full_half], axis=-1)
    jnt_range = m.jnt_range.at[np.array(joint_ids)].set(jnp.where(built, m.jnt_range[np.array(joint_ids)], ranges))
    ctrl = mj.actuator_ctrlrange[motor_ids] / built_k * k
    ctrlrange = m.actuator_ctrlrange.at[np.array(motor_ids)].set(
        jnp.where(built, m.actuator_ctrlrange[np.array(motor_ids)], ctrl))
    varied = copy.copy(env)
    varied.mjx_model = m.replace(jnt_range=jnt_range, actuator_ctrlrange=ctrlrange)
    adr = np.array([mj.jnt_qposadr[j] for j in joint_ids])
    varied._joint_lo = jnp.asarray(env._joint_lo, jnp.float32).at[adr].set(jnt_range[np.array(joint_ids), 0])
    varied._joint_hi = jnp.asarray(env._joint_hi, jnp.float32).at[adr].set(jnt_range[np.array(joint_ids), 1])
    varied._init_qpos = jnp.where(built, jnp.asarray(env._init_qpos, jnp.float32),
                                  jnp.clip(jnp.asarray(env._raw_init_qpos, jnp.float32),
                                           varied._joint_lo + START_POSE_MARGIN, varied._joint_hi - START_POSE_MARGIN))
    return varied


def humanoid(physics: str = DEFAULT_PHYSICS) -> Locomotion:
    """Humanoid (Gym v3 reward and termination): obs [45], action [17], dt = 5 x 0.003 s.

    obs = [qpos[2:], qvel] (22 + 23): Gym's cinert, cvel, qfrc_actuator and cfrc_ext terms (331
    more dims) are left out; they are derived from the state, and cost extra passes. Reward =
    1.25 * vx + 5 (healthy) - 0.1 ||ctrl||^2, vx the x velocity of the whole body's center of mass
    over the step (Gym's `mass_center`); the action in [-1, 1] is mapped onto the motors'
    ctrlrange [-0.4, 0.4] (brax), and the control cost is on that ctrl, as Gym's on its action.
    Terminates when the torso's z leaves (1.0, 2.0). Reset: `qpos0` (torso at z = 1.4) + U(-0.01,
    0.01), qvel ~ U(-0.01, 0.01), fresh each episode. physics "fast": brax's humanoid.xml (contacts
    on the feet only) with its MJX settings (Newton, one iteration, 4 line-search steps, no Euler
    damping); "standard": Gymnasium's humanoid.xml (RK4, 50 iterations, every geom colliding,
    margin 0.001, the hip-knee tendons), its PGS solver replaced by Newton.
    """
    spec = load_spec("humanoid.xml", check_physics(physics))
    if physics == "fast":
        spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
        _set_solver(spec, iterations=1, ls_iterations=4)
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    return Locomotion(spec.compile(), n_frames=5, planar=False, qvel_clip=None, forward_weight=1.25,
                      healthy_reward=5.0, ctrl_cost_weight=0.1, healthy_z_range=(1.0, 2.0), reset_noise_scale=1e-2,
                      qvel_noise="uniform", action_to_ctrlrange=True, forward_com=True)


class QuarterTurn(NamedTuple):
    """Ant's four-fold symmetry: a quarter turn (+90 degrees about z) maps leg i onto leg i+1.

    Each array says where a turned vector's entries come from: turned[i] = sign[i] * v[source[i]].
    qpos_source / qpos_sign [nq] (the free joint's entries map to themselves: `turn_qpos` turns them),
    qvel_source / qvel_sign [nv], action_source / action_sign [nu]; goal_source [G]: the goal whose
    turned position is goal i.
    """

    qpos_source: np.ndarray
    qpos_sign: np.ndarray
    qvel_source: np.ndarray
    qvel_sign: np.ndarray
    action_source: np.ndarray
    action_sign: np.ndarray
    goal_source: np.ndarray


def quarter_turn_maps(model: mujoco.MjModel, goals: np.ndarray, atol: float = 1e-6) -> QuarterTurn:
    """The index maps of a quarter turn about z for a body on a free joint whose hinges come in
    four turned copies (Ant), read from the model at qpos0: a hinge maps onto the one whose anchor
    and axis are its own turned (sign -1 where the axis is reversed), an actuator onto the one
    driving that hinge with the same gear and control range. ValueError if the model or the goals
    have no such symmetry."""
    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    hinge = int(mujoco.mjtJoint.mjJNT_HINGE)  # mjtJoint members never equal numpy ints: compare ints
    hinges = [j for j in range(model.njnt) if int(model.jnt_type[j]) == hinge]
    qpos_source, qpos_sign = np.arange(model.nq), np.ones(model.nq)
    qvel_source, qvel_sign = np.arange(model.nv), np.ones(model.nv)
    joint_to = {}
    for j in hinges:
        anchor, axis = turn @ d.xanchor[j], turn @ d.xaxis[j]
        match = [i for i in hinges if np.allclose(d.xanchor[i], anchor, atol=atol)
                 and abs(abs(float(d.xaxis[i] @ axis)) - 1.0) < atol]
        if len(match) != 1:
            raise ValueError(f"no four-fold symmetry: joint {j}'s turned anchor and axis match joints {match}")
        i, sign = match[0], float(np.sign(d.xaxis[match[0]] @ axis))
        if not np.allclose(np.sort(sign * model.jnt_range[j]), model.jnt_range[i], atol=atol):
            raise ValueError(f"no four-fold symmetry: joint {j}'s range turned is not joint {i}'s")
        joint_to[j] = (i, sign)
        qpos_source[model.jnt_qposadr[i]], qpos_sign[model.jnt_qposadr[i]] = model.jnt_qposadr[j], sign
        qvel_source[model.jnt_dofadr[i]], qvel_sign[model.jnt_dofadr[i]] = model.jnt_dofadr[j], sign
    action_source, action_sign = np.arange(model.nu), np.ones(model.nu)
    by_joint = {int(model.actuator_trnid[a, 0]): a for a in range(model.nu)}
    for a in range(model.nu):
        i, sign = joint_to[int(model.actuator_trnid[a, 0])]
        b = by_joint[i]
        if not (np.allclose(model.actuator_gear[a], model.actuator_gear[b])
                and np.allclose(model.actuator_ctrlrange[a], model.actuator_ctrlrange[b])):
            raise ValueError(f"no four-fold symmetry: actuators {a} and {b} differ in gear or control range")
        action_source[b], action_sign[b] = a, sign
    goals = np.asarray(goals, np.float64)
    goal_source = np.full(len(goals), -1)
    for g, xy in enumerate(goals):
        hit = np.flatnonzero(np.all(np.abs(goals - turn[:2, :2] @ xy) < atol, axis=1))
        if hit.size != 1:
            raise ValueError(f"no four-fold symmetry: goal {g} turned is no goal")
        goal_source[hit[0]] = g
    return QuarterTurn(qpos_source, qpos_sign, qvel_source, qvel_sign, action_source, action_sign, goal_source)


def _multigoal_ant_obs(qpos: jax.Array, qvel: jax.Array, full: bool) -> jax.Array:
    """[..., nq], [..., nv] -> [..., obs] float32: [qpos[0:2], qpos[7:]], and if full then qpos[2:7] and qvel."""
    paper = [qpos[..., :2], qpos[..., 7:]]
    return jnp.concatenate(paper + ([qpos[..., 2:7], qvel] if full else []), axis=-1).astype(jnp.float32)


def _quarter_turn_xy(xy: jax.Array) -> jax.Array:
    """[..., 2] vectors turned +90 degrees about z: (x, y) -> (-y, x)."""
    return jnp.stack([-xy[..., 1], xy[..., 0]], axis=-1)


class MultiGoalAnt(GoalSet, Locomotion):
    """An Ant (free root joint) that walks to one of several absorbing goals on the floor.

    obs [2 + nq - 7]: the torso's xy position and the joint angles `qpos[7:]` (no height,
    orientation or velocities), the observation the CAIRL paper states for its multi-goal Ant.
    Reward per step: `(d - d') / dt`, d and d' the torso's xy distance to its nearest goal before
    and after the step (the speed towards the nearest goal, m/s; no healthy bonus, no control
    cost), or with `rewarded_goal=g` to goal g (`progress`). Termination (`done = 1`): the torso's xy is within `goal_radius` of a goal after the
    step, or the body is unhealthy (`healthy_z_range`). `metrics["goal_index"]` is the (float)
    index of the goal reached on the last step, -1.0 if none, as `envs_mjx.multigoal`.

    Args:
      model, **kwargs: as `Locomotion` (free root joint: `planar=False`).
      goals: sequence of (x, y) goal positions, G >= 1.
      goal_radius: the episode ends once the torso is within this xy distance of a goal.
      rewarded_goal: -1 (reward progress towards the nearest goal), or the index of the one goal
        whose progress is rewarded (termination still happens at every goal).
      observation: "paper" (the 10 entries above) or "full": those 10 first, then the rest of Ant's
        state, qpos[2:7] and qvel (29), for an expert that acts on the whole state; a demo recorded
        so is the paper's after keeping its first 10 columns.

    A quarter turn about z maps the task onto itself (`turn_qpos`, `turn_qvel`, `turn_obs`,
    `turn_action`, `turn_goal`; `quarter_turn_maps`): an episode to one goal, turned, is an episode
    to the next.
    """

    def __init__(self, model: mujoco.MjModel, *, goals: Sequence[Sequence[float]], goal_radius: float,
                 rewarded_goal: int = -1, observation: str = "paper", **kwargs):
        super().__init__(model, **kwargs)
        if self.planar:
            raise ValueError("MultiGoalAnt needs a free root joint (planar=False)")
        if observation not in MULTIGOAL_ANT_OBSERVATIONS:
            raise ValueError(f"observation must be one of {', '.join(MULTIGOAL_ANT_OBSERVATIONS)}, got {observation!r}")
        self.observation = observation
        self._init_goals(goals, goal_radius)
        if not (isinstance(rewarded_goal, (int, np.integer)) and -1 <= rewarded_goal < len(goals)):
            raise ValueError(f"goal must be -1 (the nearest goal) or a goal index in 0..{len(goals) - 1}, "
                             f"got {rewarded_goal!r}")
        self.rewarded_goal = int(rewarded_goal)

    @functools.cached_property
    def quarter_turn(self) -> QuarterTurn:
        """The quarter turn's index maps (`quarter_turn_maps`), found on first use: a set of goals
        without the four-fold symmetry is a valid task, only not a turnable one."""
        return quarter_turn_maps(self.mj_model, self._goals)

    @property
    def paper_observation_size(self) -> int:
        """Width of the paper's observation, [torso xy, qpos[7:]]: the first columns of either kind."""
        return 2 + self.mj_model.nq - 7

    @property
    def observation_size(self) -> int:
        extra = 5 + self.mj_model.nv if self.observation == "full" else 0
        return self.paper_observation_size + extra

    def observe(self, qpos: jax.Array, qvel: jax.Array) -> jax.Array:
        """qpos [..., nq], qvel [..., nv] -> obs [..., observation_size] float32: [qpos[0:2], qpos[7:]],
        and with observation "full" then qpos[2:7] (height, orientation) and qvel."""
        return _multigoal_ant_obs(qpos, qvel, self.observation == "full")

    def ant_observation(self, obs: jax.Array, toward=None) -> jax.Array:
        """A "full" obs [29] -> [27] `ant`'s observation (qpos[2:], qvel) of the same state, so that the
        shipped ant expert (which walks along +x) can act in this task.

        toward: None, or an (x, y) point: the observation is then expressed in the world frame turned
        by phi = atan2(y - y_torso, x - x_torso), in which that point lies along +x: the orientation
        quaternion premultiplied by the rotation of -phi about z, the linear velocity rotated by -phi
        (the angular one is in the body's frame). The world has no preferred direction, so the expert
        then walks towards the point; near phi = 0 (a goal ahead) this only corrects its drift.
        """
        if self.observation != "full":
            raise ValueError("ant_observation needs observation='full' (the paper's lacks height, orientation, qvel)")
        p = self.paper_observation_size
        height, quat, joints, qvel = obs[p], obs[p + 1:p + 5], obs[2:p], obs[p + 5:]
        if toward is not None:
            phi = jnp.arctan2(toward[1] - obs[1], toward[0] - obs[0])
            c, s = jnp.cos(-phi / 2), jnp.sin(-phi / 2)  # q_rot = (c, 0, 0, s), then q_rot * q
            w, x, y, z = quat
            quat = jnp.stack([c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w])
            cp, sp = jnp.cos(phi), jnp.sin(phi)
            qvel = qvel.at[0:2].set(jnp.stack([cp * qvel[0] + sp * qvel[1], -sp * qvel[0] + cp * qvel[1]]))
        return jnp.concatenate([height[None], quat, joints, qvel])

    def turn_qpos(self, qpos: jax.Array) -> jax.Array:
        """qpos [..., nq] -> [..., nq] the state turned +90 degrees about z, legs relabelled: the world
        turned (which carries leg i to leg i+1's place), then each leg given the angles of the one now in
        its place, so the torso keeps its heading. xy turned; the orientation q conjugated by the turn,
        (w, v) -> (w, R v); each hinge's angle moved to its turned leg."""
        t = self.quarter_turn
        out = qpos[..., t.qpos_source] * jnp.asarray(t.qpos_sign, qpos.dtype)
        return out.at[..., 0:2].set(_quarter_turn_xy(qpos[..., 0:2])).at[..., 4:6].set(_quarter_turn_xy(qpos[..., 4:6]))

    def turn_qvel(self, qvel: jax.Array) -> jax.Array:
        """qvel [..., nv] -> [..., nv] of the turned state: the linear velocity (world frame) turned, the
        angular one (the body's frame, itself conjugated by the turn) turned too; hinge rates move as
        their angles."""
        t = self.quarter_turn
        out = qvel[..., t.qvel_source] * jnp.asarray(t.qvel_sign, qvel.dtype)
        return out.at[..., 0:2].set(_quarter_turn_xy(qvel[..., 0:2])).at[..., 3:5].set(_quarter_turn_xy(qvel[..., 3:5]))

    def turn_obs(self, obs: jax.Array) -> jax.Array:
        """obs [..., 10] (the paper's) or [..., 29] (the full one, whatever this env observes) -> the
        same kind of obs of the turned state (`turn_qpos`, `turn_qvel`)."""
        p, full = self.paper_observation_size, self.paper_observation_size + 5 + self.mj_model.nv
        if obs.shape[-1] not in (p, full):
            raise ValueError(f"turn_obs takes the paper's observation ({p} wide) or the full one ({full} wide), "
                             f"got width {obs.shape[-1]}")
        if obs.shape[-1] == full:  # rebuild the state, turn it, observe it again
            qpos = jnp.concatenate([obs[..., :2], obs[..., p:p + 5], obs[..., 2:p]], axis=-1)
            return _multigoal_ant_obs(self.turn_qpos(qpos), self.turn_qvel(obs[..., p + 5:]), full=True)
        t = self.quarter_turn
        joints = np.asarray(t.qpos_source[7:]) - 7
        turned = obs[..., 2:][..., joints] * jnp.asarray(t.qpos_sign[7:], obs.dtype)
        return jnp.concatenate([_quarter_turn_xy(obs[..., :2]), turned], axis=-1)

    def turn_action(self, action: jax.Array) -> jax.Array:
        """action [..., nu] -> [..., nu] that drives the turned body as `action` drives this one."""
        t = self.quarter_turn
        return action[..., t.action_source] * jnp.asarray(t.action_sign, action.dtype)

    def turn_goal(self, goal_index):
        """Goal indices [...] (int; -1 = none) -> the turned goals' indices (-1 stays)."""
        source_of = np.argsort(self.quarter_turn.goal_source)  # goal g turns into goal source_of[g]
        goal_index = np.asarray(goal_index)
        return np.where(goal_index >= 0, source_of[np.maximum(goal_index, 0)], -1)

    def goal_distances(self, qpos: jax.Array) -> jax.Array:
        """qpos [nq] -> [G] the torso's xy distance to each goal."""
        return jnp.linalg.norm(qpos[:2].astype(jnp.float32) - self.goals, axis=-1)

    def progress(self, qpos0: jax.Array, qpos1: jax.Array) -> jax.Array:
        """qpos0, qpos1 [nq] before and after a step -> [] the reward `(d0 - d1) / dt`, d the torso's xy
        distance to the nearest goal (rewarded_goal = -1) or to goal `rewarded_goal`."""
        def distance(qpos):
            d = self.goal_distances(qpos)
            return jnp.min(d) if self.rewarded_goal < 0 else d[self.rewarded_goal]

        return (distance(qpos0) - distance(qpos1)) / self.dt

    def _metrics(self, qpos: jax.Array, goal_index: jax.Array, progress: jax.Array) -> dict:
        f32 = jnp.float32
        return {"goal_index": jnp.asarray(goal_index, f32), "goal_distance": jnp.min(self.goal_distances(qpos)).astype(f32),
                "reward_progress": jnp.asarray(progress, f32), "x_position": qpos[0].astype(f32),
                "y_position": qpos[1].astype(f32), "height": self.height(qpos).astype(f32)}

    def reset(self, rng: jax.Array) -> State:
        """rng: a PRNG key -> State at Ant's noisy start pose (the origin); goal_index = -1."""
        state = super().reset(rng)
        zero = jnp.zeros((), jnp.float32)
        return state.replace(metrics=self._metrics(state.pipeline_state.qpos, jnp.full((), -1.0), zero))

    def step(self, state: State, action: jax.Array) -> State:
        """action [nu] in [-1, 1] (clipped) -> State one env step (n_frames substeps) later."""
        ctrl = self.to_ctrl(jnp.clip(jnp.asarray(action, jnp.float32), -1.0, 1.0))
        data0 = state.pipeline_state
        data = self.physics_step(data0, ctrl)
        dist = self.goal_distances(data.qpos)  # [G]
        progress = self.progress(data0.qpos, data.qpos)
        reached, goal_index = goal_reached(dist, self.goal_radius)
        healthy = self.is_healthy(data.qpos, data.qvel)
        done = (reached | ~healthy).astype(jnp.float32)
        return state.replace(pipeline_state=data, obs=self.observe(data.qpos, data.qvel),
                             reward=progress.astype(jnp.float32), done=done,
                             metrics=dict(state.metrics, **self._metrics(data.qpos, goal_index, progress)))


def multigoal_ant(goal: int = -1, observation: str = "paper", physics: str = DEFAULT_PHYSICS) -> MultiGoalAnt:
    """Ant with four goals at (30, 0), (-30, 0), (0, 30), (0, -30) (`MultiGoalAnt`): obs [10]
    (torso xy + 8 joint angles), action [8], dt = 5 x 0.01 s.

    Reward = speed towards the nearest goal, or with goal = g in 0..3 towards goal g only (the task of
    one of the paper's uni-modal experts, App. C.1); terminates within 1.0 of any goal (goal_index
    set) or when the torso height leaves Ant's (0.2, 1.0). Start pose, noise and solver are `ant`'s.
    """
    return _ant(_ant_spec(physics).compile(), physics, cls=MultiGoalAnt, goals=MULTIGOAL_ANT_GOALS,
                goal_radius=MULTIGOAL_ANT_GOAL_RADIUS, rewarded_goal=goal, observation=observation, healthy_reward=0.0,
                ctrl_cost_weight=0.0)


FACTORIES: types.MappingProxyType[str, Callable[..., Locomotion]] = types.MappingProxyType(
    {
        "hopper": hopper,
        "walker2d": walker2d,
        "halfcheetah": halfcheetah,
        "ant": ant,
        "slope_hopper": slope_hopper,
        "slope_walker2d": slope_walker2d,
        "crippled_ant": crippled_ant,
        "humanoid": humanoid,
        "multigoal_ant": multigoal_ant,
    }
)
