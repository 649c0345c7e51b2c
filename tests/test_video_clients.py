"""Video recorders of the ecosystem over frames of :class:`auv_gym.rendering.Renderer`.

Gymnasium's ``RecordVideo`` and stable-baselines3's ``VecVideoRecorder`` (over SB3's own
``make_vec_env``, which passes ``render_mode="rgb_array"``) are driven the way their users
drive them, on ``gym.make("auv_gym:AUVStabilize-v0", render_mode="rgb_array")``. The videos
are read back with imageio-ffmpeg's reader: frame count, size and colours.

Needs the ``clients`` extra (moviepy, which both recorders import).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import auv_gym  # noqa: F401  (registers the env)
from auv_gym.rendering import COLORS

pytest.importorskip("moviepy", reason="the clients extra (moviepy) is not installed")
imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")

STEPS = 12


def make_env() -> gym.Env:
    """The env itself, as a user makes it: its own ``rgb_array`` mode (auv_gym.rendering)."""
    return gym.make("auv_gym:AUVStabilize-v0", render_mode="rgb_array",
                    max_episode_steps=STEPS)


def read_video(path) -> np.ndarray:
    gen = imageio_ffmpeg.read_frames(str(path))
    w, h = next(gen)["size"]
    return np.stack([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen])


def check_video(frames: np.ndarray, n: int) -> None:
    assert frames.shape == (n, 240, 320, 3)
    # the background colour fills the right edge, the hull's yellow is near the centre
    edge = frames[:, 60:180, -12:].reshape(-1, 3).mean(axis=0)
    assert np.allclose(edge, COLORS["background"], atol=12), edge
    centre = frames[:, 100:140, 140:180].reshape(-1, 3).astype(float)
    hull = np.abs(centre - COLORS["hull"]).max(axis=1) < 40
    assert hull.mean() > 0.02


def test_gymnasium_record_video(tmp_path):
    env = gym.wrappers.RecordVideo(make_env(), str(tmp_path / "videos"),
                                   episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=1)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        done = term or trunc
    env.close()
    (video,) = (tmp_path / "videos").glob("*.mp4")
    check_video(read_video(video), STEPS + 1)  # the reset frame and one per step


def test_sb3_vec_video_recorder(tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecVideoRecorder

    venv = make_vec_env("auv_gym:AUVStabilize-v0", n_envs=1,
                        env_kwargs={"max_episode_steps": STEPS})
    venv = VecVideoRecorder(venv, str(tmp_path),
                            record_video_trigger=lambda step: step == 0, video_length=8)
    venv.reset()
    for _ in range(10):
        venv.step(np.array([venv.action_space.sample()]))
    venv.close()
    (video,) = tmp_path.glob("*.mp4")
    frames = read_video(video)
    check_video(frames, len(frames))
    assert 8 <= len(frames) <= 9
