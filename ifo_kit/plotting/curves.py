"""Scores over training: generic learning curves, each seed's run beside its domain's
levels, several arms on one axis of env steps, and a curve re-evaluated over many episodes."""

from __future__ import annotations

import numpy as np

from ifo_kit.plotting.style import (EXPERT_STYLE, METHOD_COLORS, SURVIVAL_LABEL,
                                    SURVIVAL_STYLE, TARGET_STYLE)
from ifo_kit.results import published_runs


def learning_curve(x, ys: dict, xlabel: str, ylabel: str, title: str | None = None,
                   stderr: dict | None = None, ax=None, colors: dict | None = None):
    """Draw one line per curve on shared x values, with an optional shaded band.

    Args:
        x: (T,) x values (iterations, env steps, epochs). A curve shorter than ``x`` is
            drawn over its first ``len(values)`` entries.
        ys: {label: (T,) values}, one line each. A label that names a method (``"gaifo"``)
            gets the method's fixed colour unless ``colors`` says otherwise.
        xlabel, ylabel, title: axis labels and optional title.
        stderr: {label: (T,) half-widths} of a shaded band around the same line, e.g. the
            standard error over seeds.
        ax: the Axes to draw on (a new 6 x 3.5 inch figure if None).
        colors: {label: matplotlib colour}, overriding the method colours.

    Returns:
        The Axes, with one legend entry per curve.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5))
    x = np.asarray(x)
    colors = {**{m: c for m, c in METHOD_COLORS.items() if m in ys}, **(colors or {})}
    for label, values in ys.items():
        values = np.asarray(values, dtype=float)
        (line,) = ax.plot(x[:len(values)], values, label=label, color=colors.get(label))
        if stderr and label in stderr:
            err = np.asarray(stderr[label], dtype=float)
            ax.fill_between(x[:len(values)], values - err, values + err, alpha=0.25,
                            color=line.get_color())
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    return ax


def draw_run(ax, row, color, *, gid: str, label: str | None = None, at: float | None = None,
              dot_gid: str | None = None, dot_label: str | None = None, lw: float = 1.0,
              ms: float = 5, alpha: float = 1.0) -> None:
    """One results row on a score axis: its learning curve (3-episode points at the full
    profile) as a line with ``gid``, and its final policy's score ± its SE over
    ``eval_episodes`` as a dot at ``at`` env steps (default: the row's own ``env_steps``)."""
    import pandas as pd

    from ifo_kit.results import curve_array

    curve = curve_array(row)
    ax.plot(curve[:, 1], curve[:, 2], color=color, lw=lw, alpha=alpha, gid=gid, label=label)
    if at is None:
        at = row["env_steps"] if pd.notna(row["env_steps"]) else row["steps"]
    ax.errorbar([at], [row["normalized_score"]], yerr=[row["normalized_score_stderr"]],
                fmt="o", color=color, ms=ms, mec="black", mew=0.6, gid=dot_gid, label=dot_label)


def draw_score_levels(ax, survival: float | None, target: float | None) -> None:
    """The levels a score is read against: the constant-reward control (gid
    ``"survival-level"``), the target (``"target"``) where given, and the expert's 1.0."""
    if survival is not None:
        ax.axhline(survival, gid="survival-level", label=SURVIVAL_LABEL, **SURVIVAL_STYLE)
    if target is not None:
        ax.axhline(target, gid="target", label=f"target {target:g}", **TARGET_STYLE)
    ax.axhline(1.0, **EXPERT_STYLE)


def plot_seed_curves(table, env_ids, steps: int = 1_000_000, method: str = "proprio"):
    """Every seed's own learning curve at one budget, one panel per domain, beside the
    constant-reward control's and the domain's target.

    A mean over seeds hides what a run does on the way: here each seed is its own line
    (the short evaluations during training, 3 episodes each at the full profile), ending
    in a dot with error bars at its final score (the last policy over ``eval_episodes``
    episodes, 100 at the full budget, ± its standard error over episodes). A dot far below its own line's peak is a run that gave back what it had
    learned, so the final policy summarises it poorly.

    Args:
        table: a results table (``load_results``); the method's published rows are used
            (no variants, no stale rows), and ``survival_runs`` for the control.
        env_ids: the domains, one panel each.
        steps: the budget the rows were run at (env steps).
        method: whose runs to draw.

    Returns:
        The matplotlib Figure. Each seed's line has gid ``"seed-S"``, the control's
        ``"survival-level"``, the target's ``"target"`` (drawn where the domain has one).

    Raises:
        ValueError: a domain has no finished run of ``method`` at ``steps``.
    """
    import matplotlib.pyplot as plt

    from ifo_kit.results import TARGETS, curve_array, survival_runs

    env_ids = list(env_ids)
    fig, axes = plt.subplots(1, len(env_ids), figsize=(4.6 * len(env_ids), 3.6),
                             squeeze=False)
    runs, controls = published_runs(table), survival_runs(table)
    for ax, env_id in zip(axes[0], env_ids):
        rows = runs[(runs["env_id"] == env_id) & (runs["method"] == method)
                    & (runs["steps"] == steps)].sort_values("seed")
        if not len(rows):
            raise ValueError(f"no finished {method} run of {env_id} at {steps} env steps")
        colors = plt.cm.Blues(np.linspace(0.45, 0.95, len(rows)))
        for color, (_, row) in zip(colors, rows.iterrows()):
            draw_run(ax, row, color, gid=f"seed-{row['seed']}", label=f"seed {row['seed']}",
                      at=steps, lw=1.1)
        control = controls[(controls["env_id"] == env_id) & (controls["steps"] == steps)]
        for k, (_, row) in enumerate(control.iterrows()):
            curve = curve_array(row)
            ax.plot(curve[:, 1], curve[:, 2], gid="survival-level",
                    label="constant-reward control" if k == 0 else None, **SURVIVAL_STYLE)
        target = TARGETS.get(env_id)
        if target is not None and target.steps == steps:
            ax.axhline(target.score, gid="target",
                       label=f"target (median of 3 seeds) {target.score:g}", **TARGET_STYLE)
        ax.axhline(1.0, **EXPERT_STYLE)
        ax.set(xlabel="env steps", ylabel="normalised return",
               title=f"{env_id}, {method} ({steps / 1e6:g}M)" if steps >= 1_000_000
               else f"{env_id}, {method} ({steps / 1000:g}k)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def plot_arm_curves(arms: dict, survival: float | None = None, target: float | None = None,
                    title: str | None = None, log_steps: bool = False):
    """Several arms' runs on one axis of env steps: each seed's learning curve and its
    final score, one colour per arm.

    For arms that ran different budgets (an off-policy learner at 100k beside PPO at 1M):
    on one x axis of env steps, what each reached *by the same step* reads off directly,
    which two tables of final scores at different budgets cannot show.

    Args:
        arms: label -> that arm's results rows (a DataFrame of ``load_results`` rows, one
            per seed); each row's ``learning_curve`` (3-episode points at the full
            profile) is a line, its final score (``normalized_score`` ± its SE over
            ``eval_episodes``) a dot at its ``env_steps``.
        survival: the constant-reward control's level, drawn as a line.
        target: the target score, drawn as a line.
        title: the Axes' title.
        log_steps: a logarithmic env-steps axis (budgets 10x apart).

    Returns:
        The matplotlib Figure (one Axes). Seed S of arm A has a line with gid
        ``"A/seed-S"`` and a dot with gid ``"A/final-S"``; the levels ``"survival-level"``
        and ``"target"``.

    Raises:
        ValueError: no arms, or an arm without rows.
    """
    import matplotlib.pyplot as plt

    if not arms:
        raise ValueError("plot_arm_curves needs at least one arm")
    fig, ax = plt.subplots(figsize=(7.5, 4.0))
    for k, (label, rows) in enumerate(arms.items()):
        if not len(rows):
            raise ValueError(f"arm {label!r} has no rows")
        color = plt.cm.tab10(k % 10)
        for n, (_, row) in enumerate(rows.sort_values("seed").iterrows()):
            first = n == 0           # one legend entry per arm, not per seed
            draw_run(ax, row, color, gid=f"{label}/seed-{row['seed']}",
                      label=f"{label}: {len(rows)} seed(s), 3-episode points" if first else None,
                      dot_gid=f"{label}/final-{row['seed']}",
                      dot_label=f"{label}: final policy" if first else None, ms=6, alpha=0.75)
    draw_score_levels(ax, survival, target)
    if log_steps:
        ax.set_xscale("log")
    ax.set(xlabel="env steps", ylabel="normalised return", title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def plot_curve_reevaluation(tables: dict, survival: float | dict | None = None,
                            columns: int = 4):
    """Each run's learning curve as recorded during training beside the same policies
    evaluated again over many episodes (``curve_policies.reevaluate_curve``), one panel
    per run.

    The recorded points (3 episodes each at the full profile) are dots; the new
    evaluation is a line with a ±1 SE band; the peak chosen on the recorded points is
    ringed. Where the dots jump and the line does not, the jumps were evaluation noise;
    where the line falls too, the run gave its policy back.

    Args:
        tables: panel title -> that run's ``reevaluate_curve`` table.
        survival: the constant-reward control's score on the same budget, drawn as a
            line: one level for every panel, or panel title -> its domain's level (a
            panel without one gets no line).
        columns: panels per row; more runs wrap onto further rows.

    Returns:
        The matplotlib Figure (one Axes per run, in ``tables``' order); in each panel the
        new evaluation's line has gid ``"reevaluated"``, the recorded points
        ``"recorded"``, the peak ``"peak"``, the survival level ``"survival-level"``.
    """
    import matplotlib.pyplot as plt

    from ifo_kit.results.curves import peak_against_final

    if not tables:
        raise ValueError("plot_curve_reevaluation needs at least one run's table")
    levels = survival if isinstance(survival, dict) else dict.fromkeys(tables, survival)
    n_columns = min(columns, len(tables))
    n_rows = -(-len(tables) // n_columns)
    # one y scale for every panel, so runs compare at a glance
    fig, axes = plt.subplots(n_rows, n_columns, figsize=(4.6 * n_columns, 3.6 * n_rows),
                             squeeze=False, sharey=True)
    for ax in axes.flat[len(tables):]:
        fig.delaxes(ax)
    for ax, (title, table) in zip(axes.flat, tables.items()):
        table = table.sort_values("env_steps")
        x, score, se = (table[c].to_numpy(float) for c in ("env_steps", "score",
                                                             "score_stderr"))
        episodes = int(table["episodes"].iloc[0])
        ax.plot(x, score, color="tab:blue", lw=1.4, gid="reevaluated",
                label=f"the same policies, {episodes} new episodes each")
        ax.fill_between(x, score - se, score + se, color="tab:blue", alpha=0.2)
        ax.plot(x, table["point"], "o", color="tab:gray", ms=3.5, gid="recorded",
                label="recorded during training")
        peak = peak_against_final(table)
        ax.plot([peak["peak_at"]], [peak["peak_score"]], "o", mfc="none", mec="tab:red",
                ms=10, mew=1.5, gid="peak", label="peak of the recorded points")
        if levels.get(title) is not None:
            ax.axhline(levels[title], gid="survival-level", label=SURVIVAL_LABEL,
                       **SURVIVAL_STYLE)
        ax.axhline(1.0, **EXPERT_STYLE)
        ax.set(xlabel="env steps", ylabel="normalised score", title=title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig
