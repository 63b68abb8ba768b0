"""Benchmarks that print the kit beside its baseline, as a ratio, from one run."""

from __future__ import annotations

import time

import numpy as np

from ifo_kit.domains import PAPER_DOMAINS

def _gym_capture(env_id: str, n_frames: int, seed: int = 0):
    import gymnasium as gym

    from ifo_kit.rendering import rgb_to_gray

    kwargs = {"render_mode": "rgb_array"}
    if not env_id.startswith("MountainCar"):
        kwargs.update(width=64, height=64)  # MountainCar's pygame renderer is 600x400
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    frame = rgb_to_gray(env.render())  # the reset state; context creation is not timed
    start = time.perf_counter()
    for _ in range(n_frames):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
        env.render()
    elapsed = time.perf_counter() - start
    env.close()
    return n_frames / elapsed, frame


def _kit_capture(env_id: str, n_frames: int, seed: int = 0):
    from ifo_kit.envs import make_env

    env = make_env(env_id, seed=seed)
    frame = env.render()  # the reset state, as for gymnasium above
    start = time.perf_counter()
    for _ in range(n_frames):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
        env.render()
    elapsed = time.perf_counter() - start
    env.close()
    return n_frames / elapsed, frame


def bench_capture(domains=PAPER_DOMAINS, gym_frames: int = 60, kit_frames: int = 3000,
                  seed: int = 0, print_table: bool = True) -> list[dict]:
    """Step + render of one 64x64 frame, frames/s, one process: gymnasium vs the kit.

    Returns one row per domain with both rates, their ratio and each one's frame of the
    same reset state (``reset(seed)``), for a side-by-side look.
    """
    rows = []
    for env_id in domains:
        gym_fps, gym_frame = _gym_capture(env_id, gym_frames, seed)
        kit_fps, kit_frame = _kit_capture(env_id, kit_frames, seed)
        rows.append({"env_id": env_id, "gym_fps": gym_fps, "kit_fps": kit_fps,
                     "ratio": kit_fps / gym_fps, "gym_frame": gym_frame,
                     "kit_frame": kit_frame})
    if print_table:
        print(format_capture_table(rows))
    return rows


def format_capture_table(rows) -> str:
    lines = [f"{'domain':28s} {'gymnasium fps':>14s} {'ifo-kit fps':>12s} {'ratio':>8s}"]
    for r in rows:
        lines.append(f"{r['env_id']:28s} {r['gym_fps']:14.0f} {r['kit_fps']:12.0f} "
                     f"{r['ratio']:7.0f}x")
    return "\n".join(lines)


def capture_comparison_figure(rows):
    """Gymnasium's render (top) beside the kit's (bottom), per domain, at 64x64 gray."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(rows), figsize=(1.8 * len(rows), 4), squeeze=False)
    for col, r in enumerate(rows):
        for row, (key, label) in enumerate((("gym_frame", "gymnasium"), ("kit_frame", "ifo-kit"))):
            frame = r[key]
            if frame.shape != (64, 64):  # MountainCar's 600x400: show it downsampled
                from PIL import Image

                frame = np.asarray(Image.fromarray(frame).resize((64, 64)))
            ax = axes[row, col]
            ax.imshow(frame, cmap="gray", vmin=0, vmax=255, interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(r["env_id"].replace("-v", "\n-v"), fontsize=8)
            if col == 0:
                ax.set_ylabel(label)
    fig.tight_layout()
    return fig
