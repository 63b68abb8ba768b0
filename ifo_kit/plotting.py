"""Plots people would rather look at than read: frame grids, inline video, curves."""

from __future__ import annotations

import base64
import io

import numpy as np

from ifo_kit.methods import METHODS, PRIVILEGED_METHODS
from ifo_kit.results import published_runs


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


METHOD_LABELS = {"proprio": "proprio (paper)", "gaifo": "GAIfO", "bco": "BCO", "tcn": "TCN",
                 "gail": "GAIL (oracle: s, a)", "gaifo-state": "GAIfO-state (oracle: s, s')"}




def plot_score_by_demos(table, methods=METHODS):
    """The paper's performance figure: normalised score by number of demonstration videos,
    one panel per domain, bars = mean over seeds, error bars = standard error over seeds
    (over evaluation episodes when there is one seed). Oracle references (privileged
    data) are hatched."""
    import matplotlib.pyplot as plt

    table = published_runs(table)
    domains = list(dict.fromkeys(table["env_id"]))
    fig, axes = plt.subplots(1, max(len(domains), 1), figsize=(4.2 * max(len(domains), 1), 3.4),
                             squeeze=False)
    for ax, env_id in zip(axes[0], domains):
        rows = table[table["env_id"] == env_id]
        counts = sorted(rows["n_demos"].unique())
        present = [m for m in methods if m in set(rows["method"])]
        width = 0.8 / max(len(present), 1)
        for k, method in enumerate(present):
            means, errors = [], []
            for n in counts:
                cell = rows[(rows["method"] == method) & (rows["n_demos"] == n)]
                scores = cell["normalized_score"].to_numpy(dtype=float)
                means.append(scores.mean() if len(scores) else np.nan)
                if len(scores) > 1:
                    errors.append(scores.std(ddof=1) / np.sqrt(len(scores)))
                else:
                    errors.append(cell["normalized_score_stderr"].to_numpy(dtype=float).mean()
                                  if len(cell) else np.nan)
            x = np.arange(len(counts)) + (k - (len(present) - 1) / 2) * width
            ax.bar(x, means, width, yerr=errors, capsize=2, label=METHOD_LABELS.get(method, method),
                   hatch="//" if method in PRIVILEGED_METHODS else None)
        ax.set_xticks(np.arange(len(counts)), [str(n) for n in counts])
        ax.set(title=env_id, xlabel="demonstration videos", ylabel="normalised score")
        ax.axhline(1.0, ls="--", c="gray", lw=0.8)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_learning_speed(table, env_id: str = "InvertedPendulum-v5",
                        methods=("proprio", "gaifo"), x: str = "iteration"):
    """The paper's learning-speed figure: normalised return against iterations, mean and
    standard error over seeds (and demo counts) per method."""
    import matplotlib.pyplot as plt

    from ifo_kit.results import curve_of

    table = published_runs(table)
    fig, ax = plt.subplots(figsize=(6, 3.6))
    column = {"iteration": 0, "env_steps": 1}[x]
    for method in methods:
        rows = table[(table["env_id"] == env_id) & (table["method"] == method)]
        curves = [np.array(curve_of(row)) for _, row in rows.iterrows()]
        curves = [c for c in curves if len(c)]
        if not curves:
            continue
        grid = np.unique(np.concatenate([c[:, column] for c in curves]))
        values = np.stack([np.interp(grid, c[:, column], c[:, 2]) for c in curves])
        mean = values.mean(0)
        err = values.std(0, ddof=1) / np.sqrt(len(values)) if len(values) > 1 else 0 * mean
        ax.plot(grid, mean, label=f"{METHOD_LABELS.get(method, method)} ({len(values)} runs)")
        ax.fill_between(grid, mean - err, mean + err, alpha=0.25)
    ax.set(xlabel=x.replace("_", " "), ylabel="normalised return", title=env_id)
    ax.axhline(1.0, ls="--", c="gray", lw=0.8)
    ax.legend(fontsize=8)
    return fig


def plot_aggregate(table, methods=METHODS, n_resamples=2000):
    """Interquartile mean of normalised scores over all (domain, demos, seed) runs per
    method, with 95% stratified-bootstrap confidence intervals (strata = domains)."""
    import matplotlib.pyplot as plt

    from ifo_kit.results import bootstrap_ci, iqm

    table = published_runs(table)
    present = [m for m in methods if m in set(table["method"])]
    stats = []
    for method in present:
        rows = table[table["method"] == method]
        scores = rows["normalized_score"].to_numpy(dtype=float)
        lo, hi = bootstrap_ci(scores, n_resamples=n_resamples, strata=list(rows["env_id"]))
        stats.append((method, iqm(scores), lo, hi, len(scores)))
    fig, ax = plt.subplots(figsize=(6, 0.6 + 0.5 * len(stats)))
    for k, (method, centre, lo, hi, n) in enumerate(stats):
        ax.errorbar(centre, k, xerr=[[centre - lo], [hi - centre]], fmt="o", capsize=4)
        ax.text(hi + 0.02, k, f"n={n}", va="center", fontsize=8)
    ax.set_yticks(range(len(stats)), [METHOD_LABELS.get(s[0], s[0]) for s in stats])
    ax.set(xlabel="IQM of normalised score (95% bootstrap CI)")
    ax.axvline(1.0, ls="--", c="gray", lw=0.8)
    fig.tight_layout()
    return fig, stats
