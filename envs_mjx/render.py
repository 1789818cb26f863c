"""Offscreen rendering of MuJoCo-task rollouts to frames and PNG strips (mujoco's Renderer).

On a machine without a display, mujoco needs MUJOCO_GL=osmesa and PYOPENGL_PLATFORM=osmesa (Debian
package libosmesa6, which `make install` installs where it can), or MUJOCO_GL=egl on a GPU machine,
set before mujoco is first imported. The command-line tools set them by themselves; a script of
your own must set them.
"""
from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np


def rollout_qpos(env, key, steps: int, action_fn=None) -> np.ndarray:
    """qpos [steps + 1, nq] of one episode of `env` (a MuJoCo task), actions from
    action_fn(key, obs) -> [act] (uniform random if None). Steps after a termination repeat the
    last state."""
    def act(k, obs):
        if action_fn is None:
            return jax.random.uniform(k, (env.action_size,), minval=-1.0, maxval=1.0)
        return action_fn(k, obs)

    def body(carry, k):
        state, alive = carry
        nxt = env.step(state, act(k, state.obs))
        state = jax.tree_util.tree_map(lambda a, b: jnp.where(alive > 0, a, b), nxt, state)
        return (state, alive * (1.0 - nxt.done)), state.pipeline_state.qpos

    k_reset, k_run = jax.random.split(key)
    state = env.reset(k_reset)
    _, qpos = jax.jit(lambda s, ks: jax.lax.scan(body, (s, jnp.ones(())), ks))(state, jax.random.split(k_run, steps))
    return np.concatenate([np.asarray(state.pipeline_state.qpos)[None], np.asarray(qpos)], axis=0)


def render_frames(mj_model, qpos: np.ndarray, height: int = 240, width: int = 320,
                  distance: float = 3.0, elevation: float = -15.0, azimuth: float = 90.0) -> np.ndarray:
    """uint8 frames [T, height, width, 3] of the model at each qpos [T, nq], with a camera that
    follows body 1 (the torso)."""
    import mujoco

    data = mujoco.MjData(mj_model)
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.distance, camera.elevation, camera.azimuth = distance, elevation, azimuth
    renderer = mujoco.Renderer(mj_model, height, width)
    try:
        frames = []
        for q in np.asarray(qpos):
            data.qpos[:] = q
            mujoco.mj_forward(mj_model, data)
            camera.lookat[:] = data.xpos[1]
            renderer.update_scene(data, camera=camera)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()  # explicitly: the renderer's __del__ can fail at interpreter exit
    return np.stack(frames)


def save_strip(frames: np.ndarray, path: str, count: int = 8, labels=None) -> str:
    """A PNG of `count` frames evenly spaced over `frames`, side by side, each under its label
    (e.g. its time step) where `labels` (one per frame of `frames`) is given; written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    idx = np.linspace(0, len(frames) - 1, min(count, len(frames))).round().astype(int)
    strip = np.concatenate([frames[i] for i in idx], axis=1)
    tmp = path + ".tmp.png"
    if labels is None:
        plt.imsave(tmp, strip)
    else:
        h, w = strip.shape[:2]
        fig = plt.figure(figsize=(w / 100, h / 100 + 0.3), dpi=100)
        ax = fig.add_axes((0, 0, 1, h / (h + 30)))
        ax.imshow(strip)
        ax.axis("off")
        width = frames.shape[2]
        for j, i in enumerate(idx):
            fig.text((j + 0.5) * width / w, 1 - 15 / (h + 30), str(labels[i]), ha="center", va="center", fontsize=9)
        fig.savefig(tmp, format="png")
        plt.close(fig)
    os.replace(tmp, path)
    return path


def save_gif(frames: np.ndarray, path: str, fps: int = 25) -> str:
    """An animated GIF of uint8 frames [T, H, W, 3] (Pillow, which matplotlib brings); written atomically."""
    from PIL import Image

    images = [Image.fromarray(f) for f in np.asarray(frames)]
    tmp = path + ".tmp.gif"
    images[0].save(tmp, save_all=True, append_images=images[1:], duration=max(1, round(1000 / max(fps, 1))), loop=0)
    os.replace(tmp, path)
    return path


def render_episode(env, act, key, png: str | None = None, gif: str | None = None, frames: int = 8) -> None:
    """One episode of MuJoCo task `env` acting with act(key, obs [o]) -> action [d]: `frames` frames
    spread over it, each labelled with its time step, to `png`; every 4th step to the animated `gif`.
    Needs an OpenGL backend (this module's docstring)."""
    qpos = rollout_qpos(env, key, env.episode_length, act)
    moving = np.flatnonzero(np.any(np.diff(qpos, axis=0) != 0, axis=1))  # the state freezes once done
    qpos = qpos[: (moving[-1] + 2) if moving.size else 1]
    model = env.unwrapped.mj_model
    if png is not None:
        idx = np.linspace(0, len(qpos) - 1, min(frames, len(qpos))).round().astype(int)
        save_strip(render_frames(model, qpos[idx]), png, labels=[f"t = {i}" for i in idx])
    if gif is not None:
        save_gif(render_frames(model, qpos[::4]), gif, fps=round(1.0 / (4 * env.unwrapped.dt)))
