"""Frames for the eye: a grid of stills, an animated GIF, a video inline in a notebook."""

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
    """The first ``max_frames`` of (T, H, W) uint8 ``frames`` as an inline video: an
    ``IPython.display.HTML`` img of ``W * upscale`` by ``H * upscale`` pixels (``upscale``
    an integer >= 1). The GIF holds the frames at their own size and the browser draws it
    larger, pixel for pixel, so the notebook's bytes do not grow with the size on screen."""
    from IPython.display import HTML

    if int(upscale) != upscale or upscale < 1:
        raise ValueError(f"upscale must be an integer >= 1, got {upscale}")
    frames = np.asarray(frames)[:max_frames]
    data = base64.b64encode(video_gif(frames, fps, upscale=1)).decode()
    height, width = frames.shape[1:]
    return HTML(f'<img src="data:image/gif;base64,{data}" width="{width * upscale}" '
                f'height="{height * upscale}" style="image-rendering: pixelated"/>')
