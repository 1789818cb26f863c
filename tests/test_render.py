"""Rendering a MuJoCo-task rollout offscreen, to frames and a PNG strip."""
import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import jax  # noqa: E402

import envs_mjx  # noqa: E402
from envs_mjx import render  # noqa: E402


def test_hopper_rollout_renders_to_a_png_strip(tmp_path):
    env = envs_mjx.make("hopper")
    qpos = render.rollout_qpos(env, jax.random.PRNGKey(0), steps=6)
    assert qpos.shape == (7, env.unwrapped.mj_model.nq) and np.all(np.isfinite(qpos))
    frames = render.render_frames(env.unwrapped.mj_model, qpos[::3], height=48, width=64)
    assert frames.shape == (3, 48, 64, 3) and frames.dtype == np.uint8
    assert frames.std() > 1.0  # a scene, not a blank image
    path = render.save_strip(frames, str(tmp_path / "strip.png"))
    import matplotlib.image

    img = matplotlib.image.imread(path)
    assert img.shape[0] == 48 and img.shape[1] == 3 * 64
    # Labelled (e.g. with time steps): a band of text above the same strip.
    labelled = matplotlib.image.imread(render.save_strip(frames, str(tmp_path / "t.png"), labels=["t = 0", "3", "6"]))
    assert labelled.shape[:2] == (48 + 30, 3 * 64)
    band = labelled[:30, :, :3]
    assert band.min() < 0.5 and band.max() > 0.9  # dark text on a light band


def test_render_episode_writes_labelled_frames_and_a_gif(tmp_path):
    """The runs' policy.png / policy.gif and `experiments.evaluate --video`: one episode, 8 frames with
    their time steps, and every 4th step animated."""
    from PIL import Image

    env = envs_mjx.make("hopper", episode_length=9)
    png, gif = tmp_path / "e.png", tmp_path / "e.gif"
    render.render_episode(env, lambda k, obs: jax.numpy.zeros(env.action_size), jax.random.PRNGKey(0), str(png),
                          str(gif), frames=4)
    import matplotlib.image

    strip = matplotlib.image.imread(str(png))
    assert strip.shape[1] == 4 * 320 and strip.shape[0] == 240 + 30  # 4 frames side by side, a label band
    with Image.open(gif) as g:
        assert g.n_frames == 3  # steps 0, 4, 8 of the 10 states
