"""Scores over training: generic learning curves, each seed's run beside its domain's
levels, and several arms on one axis of env steps."""

from __future__ import annotations

import numpy as np

from ifo_kit.plotting.style import METHOD_COLORS, SURVIVAL_STYLE, draw_levels, panel_grid
from ifo_kit.results import published_runs


def learning_curve(x, ys: dict, xlabel: str, ylabel: str, title: str | None = None,
                   stderr: dict | None = None, ax=None, colors: dict | None = None):
    """One line per curve ``ys`` ({label: (T,) values}; a curve shorter than ``x`` over
    its first x values), a label naming a method in its colour unless ``colors`` says
    otherwise, with a band of half-width ``stderr[label]`` where given, on ``ax`` (default
    a new figure). Returns the Axes, with one legend entry per curve."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5))
    x = np.asarray(x)
    colors = {**METHOD_COLORS, **(colors or {})}
    for label, values in ys.items():
        values = np.asarray(values, dtype=float)
        (line,) = ax.plot(x[:len(values)], values, label=label, color=colors.get(label))
        if stderr and label in stderr:
            err = np.asarray(stderr[label], dtype=float)
            ax.fill_between(x[:len(values)], values - err, values + err, alpha=0.25,
                            color=line.get_color())
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
    ax.legend()
    return ax


def draw_run(ax, row, color, *, gid: str, label=None, at=None, dot_gid=None, dot_label=None,
             lw: float = 1.0, ms: float = 5, alpha: float = 1.0) -> None:
    """One results row: its learning curve as a line (``gid``), and its final score ± its
    SE over ``eval_episodes`` as a dot at ``at`` env steps (default the row's own)."""
    import pandas as pd

    from ifo_kit.results import curve_array

    curve = curve_array(row)
    ax.plot(curve[:, 1], curve[:, 2], color=color, lw=lw, alpha=alpha, gid=gid, label=label)
    if at is None:
        at = row["env_steps"] if pd.notna(row["env_steps"]) else row["steps"]
    ax.errorbar([at], [row["normalized_score"]], yerr=[row["normalized_score_stderr"]],
                fmt="o", color=color, ms=ms, mec="black", mew=0.6, gid=dot_gid, label=dot_label)


def plot_seed_curves(table, env_ids, steps: int = 1_000_000, method: str = "proprio"):
    """Every seed's learning curve at one budget (``published_runs``), a panel per domain,
    ending in a dot at its final score ± its SE (a dot far below its line's peak: a run
    that gave back what it learned), beside the constant-reward control's curves and the
    domain's target at ``steps``. Gids: ``"seed-S"``, ``"survival-level"``, ``"target"``.

    Raises:
        ValueError: a domain has no finished run of ``method`` at ``steps``.
    """
    import matplotlib.pyplot as plt

    from ifo_kit.results import TARGETS, curve_array, survival_runs

    env_ids = list(env_ids)
    fig, axes = panel_grid(len(env_ids), len(env_ids), 4.6, 3.6)
    runs, controls = published_runs(table), survival_runs(table)
    for ax, env_id in zip(axes[0], env_ids):
        rows = runs[(runs["env_id"] == env_id) & (runs["method"] == method)
                    & (runs["steps"] == steps)].sort_values("seed")
        if not len(rows):
            raise ValueError(f"no finished {method} run of {env_id} at {steps} env steps")
        for color, (_, row) in zip(plt.cm.Blues(np.linspace(0.45, 0.95, len(rows))),
                                   rows.iterrows()):
            draw_run(ax, row, color, gid=f"seed-{row['seed']}", label=f"seed {row['seed']}",
                     at=steps, lw=1.1)
        control = controls[(controls["env_id"] == env_id) & (controls["steps"] == steps)]
        for k, (_, row) in enumerate(control.iterrows()):
            curve = curve_array(row)
            ax.plot(curve[:, 1], curve[:, 2], gid="survival-level",
                    label="constant-reward control" if k == 0 else None, **SURVIVAL_STYLE)
        target = TARGETS.get(env_id)
        target = target if target is not None and target.steps == steps else None
        draw_levels(ax, target=target and target.score,
                    target_label=target and f"target (median of 3 seeds) {target.score:g}")
        budget = f"{steps / 1e6:g}M" if steps >= 1_000_000 else f"{steps / 1000:g}k"
        ax.set(xlabel="env steps", ylabel="normalised return",
               title=f"{env_id}, {method} ({budget})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def plot_arm_curves(arms: dict, survival: float | None = None, target: float | None = None,
                    title: str | None = None, log_steps: bool = False):
    """Several arms (label -> results rows, one per seed) on one axis of env steps
    (``log_steps``: logarithmic), a colour per arm: each seed's learning curve (gid
    ``"A/seed-S"``) and its final score's dot (``"A/final-S"``) at its own budget, so what
    arms of different budgets reached by the same step reads off directly; the levels
    ``"survival-level"`` and ``"target"``. ValueError for no arms or an arm without rows."""
    import matplotlib.pyplot as plt

    if not arms:
        raise ValueError("plot_arm_curves needs at least one arm")
    fig, ax = plt.subplots(figsize=(7.5, 4.0))
    for k, (label, rows) in enumerate(arms.items()):
        if not len(rows):
            raise ValueError(f"arm {label!r} has no rows")
        for n, (_, row) in enumerate(rows.sort_values("seed").iterrows()):
            first = n == 0           # one legend entry per arm, not per seed
            draw_run(ax, row, plt.cm.tab10(k % 10), gid=f"{label}/seed-{row['seed']}",
                     label=f"{label}: {len(rows)} seed(s), 3-episode points" if first else None,
                     dot_gid=f"{label}/final-{row['seed']}",
                     dot_label=f"{label}: final policy" if first else None, ms=6, alpha=0.75)
    draw_levels(ax, survival, target)
    if log_steps:
        ax.set_xscale("log")
    ax.set(xlabel="env steps", ylabel="normalised return", title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig
