"""Plots people would rather look at than read: frame grids, inline video, curves."""

from __future__ import annotations

import base64
import io

import numpy as np


def frame_grid(frames, titles=None, ncols: int = 8, scale: float = 1.2, suptitle=None):
    """Show (N, H, W) uint8 frames as a grid; returns the matplotlib Figure."""
    import matplotlib.pyplot as plt

    frames = np.asarray(frames)
    nrows = int(np.ceil(len(frames) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(ncols * scale, nrows * scale * 1.1),
                             squeeze=False)
    for index, ax in enumerate(axes.flat):
        ax.axis("off")
        if index < len(frames):
            ax.imshow(frames[index], cmap="gray", vmin=0, vmax=255, interpolation="nearest")
            if titles is not None:
                ax.set_title(str(titles[index]), fontsize=7)
    if suptitle:
        fig.suptitle(suptitle)
    fig.tight_layout()
    return fig


def video_gif(frames, fps: int = 30, upscale: int = 4) -> bytes:
    """(T, H, W) uint8 frames -> animated GIF bytes, upscaled (nearest) for visibility."""
    from PIL import Image

    frames = np.asarray(frames)
    if frames.ndim != 3:
        raise ValueError(f"frames must be (T, H, W), got {frames.shape}")
    big = frames.repeat(upscale, axis=1).repeat(upscale, axis=2)
    images = [Image.fromarray(f, mode="L") for f in big]
    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:],
                   duration=max(int(1000 / fps), 20), loop=0)
    return buffer.getvalue()


def show_video(frames, fps: int = 30, upscale: int = 4, max_frames: int = 300):
    """Inline video for a notebook (an animated GIF in an HTML img tag)."""
    from IPython.display import HTML

    data = base64.b64encode(video_gif(np.asarray(frames)[:max_frames], fps, upscale)).decode()
    return HTML(f'<img src="data:image/gif;base64,{data}"/>')


def learning_curve(x, ys: dict, xlabel: str, ylabel: str, title: str | None = None,
                   stderr: dict | None = None, ax=None):
    """One line per entry of ``ys`` (label -> values over ``x``), optional shaded stderr."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5))
    for label, values in ys.items():
        values = np.asarray(values, dtype=float)
        ax.plot(x[:len(values)], values, label=label)
        if stderr and label in stderr:
            err = np.asarray(stderr[label], dtype=float)
            ax.fill_between(x[:len(values)], values - err, values + err, alpha=0.25)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    return ax
