"""Cost of an ``rgb_array`` frame beside what a recorded step does anyway.

Measured side by side in one run, on one episode of ``AUVStabilize-v0`` driven by random
actions: the env step alone, ``Renderer.add`` + ``Renderer.frame`` on its info (what the env
does per step with ``render_mode="rgb_array"``), and the video encoding per frame of
Gymnasium's ``RecordVideo`` (moviepy's ``ImageSequenceClip.write_videofile``, if moviepy is
installed). Prints milliseconds per step and the ratios.

    PYTHONPATH=$PWD .venv/bin/python scripts/bench_render.py [--steps 300] [--size 320x240]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import gymnasium as gym
import numpy as np

import auv_gym  # noqa: F401  (registers the env)
from auv_gym.rendering import Renderer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--size", default="320x240", help="WIDTHxHEIGHT")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))

    env = gym.make("AUVStabilize-v0")
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    for _ in range(5):  # compile the kernels first
        env.step(env.action_space.sample())
    env.reset(seed=0)
    infos, t_step = [], 0.0
    for _ in range(args.steps):
        a = rng.uniform(-1, 1, 6).astype(np.float32)
        t0 = time.perf_counter()
        _, _, term, trunc, info = env.step(a)
        t_step += time.perf_counter() - t0
        infos.append(info)
        if term or trunc:
            env.reset()
    env.close()

    r = Renderer(w, h)
    r.add(infos[0]["state"], infos[0]["position_ned"], infos[0]["quaternion"],
          infos[0]["tau"], 0.0)
    r.frame()  # fonts, glyphs, background
    r.reset()
    frames = []
    t0 = time.perf_counter()
    for k, info in enumerate(infos):
        r.add(info["state"], info["position_ned"], info["quaternion"], info["tau"], 0.1 * k)
        frames.append(r.frame())
    t_frame = time.perf_counter() - t0

    n = len(infos)
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          f"(shared machine: figures are contended)")
    print(f"env step             {1e3 * t_step / n:8.3f} ms/step")
    print(f"Renderer add+frame   {1e3 * t_frame / n:8.3f} ms/frame  ({w}x{h}; "
          f"{t_frame / t_step:.2f}x the env step)")
    try:
        from moviepy.video.io.ImageSequenceClip import ImageSequenceClip
    except ImportError:
        print("moviepy not installed: video encoding not measured")
        return
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        ImageSequenceClip(frames, fps=10).write_videofile(os.path.join(d, "v.mp4"), logger=None)
        t_enc = time.perf_counter() - t0
    print(f"moviepy encode       {1e3 * t_enc / n:8.3f} ms/frame  (frame/encode = "
          f"{t_frame / t_enc:.2f})")


if __name__ == "__main__":
    main()
