"""The paper's figures from a results table: score by number of demonstrations, learning
speed, and the aggregate over domains, each beside the survival level."""

from __future__ import annotations

import numpy as np

from ifo_kit.methods import COMPARISON_METHODS, ORACLE_METHODS
from ifo_kit.plotting.style import (CEILING_STYLE, EXPERT_STYLE, METHOD_LABELS, ORACLE_HATCH,
                                    SURVIVAL_STYLE, level_handles, method_color, panel_grid)
from ifo_kit.results import SURVIVAL_CONTROL, ceiling_runs, published_runs
from ifo_kit.results.records import demos_label

#: most entries a figure's legend holds; beyond it, reference lines are named in a note
MAX_LEGEND_ENTRIES = 8


def _most_seeded(counts) -> int:
    """The budget (index of ``counts``) with the most seeds or runs, the larger on a tie."""
    return int(max(counts.index, key=lambda steps: (counts[steps], steps)))


def _bar_style(method: str) -> dict:
    return {"facecolor": method_color(method), "edgecolor": "black", "linewidth": 0.4,
            "hatch": ORACLE_HATCH if method in ORACLE_METHODS else None}


def plot_score_by_demos(table, methods=COMPARISON_METHODS, domains=None,
                        budgets: dict | None = None, ncols: int = 3):
    """The paper's Figure 3: normalised score by number of demonstration videos, a panel
    per domain (``domains``, default the table's; one without runs says so) at one budget
    (``budgets[env_id]``, default the one with the most seeds), ``ncols`` to a row.

    Bars (``methods``, in order, each in its colour, oracles hatched) are means over seeds
    ± standard errors, the seed count above; dotted: the survival level, dash-dotted: the
    learner's ceiling (task-reward control), dashed: the expert, each where the table has
    it. One legend of at most ``MAX_LEGEND_ENTRIES`` entries (beyond, the note at the top
    names the expert's line). Returns the Figure.
    """
    from matplotlib.patches import Patch

    from ifo_kit.results import comparison_table

    frame = comparison_table(table)
    frame = frame[frame["method"].isin(methods)]
    domains = list(dict.fromkeys(frame["env_id"])) if domains is None else list(domains)
    chosen = {env_id: int(budgets[env_id]) if budgets and env_id in budgets
              else _most_seeded(rows.groupby("steps")["n_seeds"].sum())
              for env_id, rows in frame.groupby("env_id", sort=False)}
    fig, axes = panel_grid(len(domains), ncols, 4.2, 3.3, extra=0.8)
    drawn, survival_drawn, ceiling_drawn = set(), False, False
    ceilings = ceiling_runs(table).groupby(["env_id", "steps"])["normalized_score"].mean()
    # one bar width for the whole figure, so panels with fewer methods read the same
    width = 0.8 / max(frame.groupby(["env_id", "steps", "n_demos"]).size().max(), 1) \
        if len(frame) else 0.8
    for ax, env_id in zip(axes.flat, domains):
        steps = chosen.get(env_id)
        rows = frame[(frame["env_id"] == env_id) & (frame["steps"] == steps)]
        if rows.empty:
            ax.text(0.5, 0.5, "no runs", ha="center", va="center", transform=ax.transAxes)
            ax.set(title=env_id, xticks=[])
            continue
        present = [m for m in methods if m in set(rows["method"])]
        counts = sorted(rows["n_demos"].unique())
        for k, method in enumerate(present):
            cells = rows[rows["method"] == method].set_index("n_demos")
            for j, cell in ((j, cells.loc[n]) for j, n in enumerate(counts) if n in cells.index):
                x = j + (k - (len(present) - 1) / 2) * width
                ax.bar(x, cell["mean"], width, gid=method, **_bar_style(method))
                top = cell["mean"]
                if cell["n_seeds"] > 1:  # one seed has no standard error over seeds
                    ax.errorbar(x, top, yerr=cell["stderr"], color="black", capsize=2, lw=0.8)
                    top += cell["stderr"]
                ax.text(x, max(top, 0) + 0.02, str(int(cell["n_seeds"])), ha="center",
                        va="bottom", fontsize=6)
        drawn.update(present)
        if rows["survival_n"].iloc[0] > 0:
            ax.axhline(rows["survival"].iloc[0], gid="survival-level", **SURVIVAL_STYLE)
            survival_drawn = True
        if (env_id, steps) in ceilings.index:
            ax.axhline(ceilings[(env_id, steps)], gid="task-reward-ceiling", **CEILING_STYLE)
            ceiling_drawn = True
        ax.axhline(1.0, gid="expert-level", **EXPERT_STYLE)
        ax.set_xticks(np.arange(len(counts)), [str(n) for n in counts])
        ax.set(xlim=(-0.5, len(counts) - 0.5), title=f"{env_id} ({steps / 1000:g}k steps)",
               xlabel="demonstration videos", ylabel="normalised score")
    handles = [Patch(label=METHOD_LABELS.get(m, m), **_bar_style(m)) for m in methods
               if m in drawn] + level_handles(survival_drawn, False, ceiling_drawn, False)
    note = "numbers above bars: seeds; error bars: standard error over seeds"
    if len(handles) < MAX_LEGEND_ENTRIES:
        handles += level_handles(False, False)
    else:   # a full legend: the expert's line is named in the note instead
        note += "; dashed line: the expert (1.0)"
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=8,
               frameon=False)
    fig.text(0.99, 0.99, note, ha="right", va="top", fontsize=7, color="gray")
    fig.tight_layout(rect=(0, 0.1 if len(handles) > 4 else 0.06, 1, 0.97))
    return fig


def _mean_curve(rows, column: int):
    """(x, mean, stderr, runs) of the runs' learning curves on the union of their x values
    (each interpolated linearly), or None without a curve."""
    from ifo_kit.results import curve_array

    curves = [c for c in (curve_array(row) for _, row in rows.iterrows()) if len(c)]
    if not curves:
        return None
    grid = np.unique(np.concatenate([c[:, column] for c in curves]))
    values = np.stack([np.interp(grid, c[:, column], c[:, 2]) for c in curves])
    err = values.std(0, ddof=1) / np.sqrt(len(values)) if len(values) > 1 else 0 * grid
    return grid, values.mean(0), err, len(values)


def plot_learning_speed(table, env_id: str = "InvertedPendulum-v5",
                        methods=("proprio", "gaifo"), x: str = "iteration",
                        show_control: bool = True, steps: int | None = None,
                        n_demos: int | None = None):
    """The paper's learning-speed figure: normalised return during training against
    iterations (or ``x="env_steps"``), mean ± standard error over seeds per method, at
    one budget (default the one with the most runs) and one demo count (default the one
    with the most runs among those every method ran: demo counts are never pooled),
    with the constant-reward control's curve at that budget (dotted black) if
    ``show_control``. Returns the Figure."""
    import matplotlib.pyplot as plt

    from ifo_kit.results import survival_runs

    column = {"iteration": 0, "env_steps": 1}[x]
    fig, ax = plt.subplots(figsize=(6, 3.6))
    runs = published_runs(table)
    runs = runs[(runs["env_id"] == env_id) & runs["method"].isin(methods)]
    if steps is None and len(runs):
        steps = _most_seeded(runs.groupby("steps").size())
    runs = runs[runs["steps"] == steps]
    if n_demos is None and len(runs):
        counts = runs.groupby("n_demos").size()
        shared = set.intersection(*(set(rows["n_demos"]) for _, rows in runs.groupby("method")))
        n_demos = _most_seeded(counts[counts.index.isin(shared)] if shared else counts)
    runs = runs[runs["n_demos"] == n_demos]
    for method in methods:
        curve = _mean_curve(runs[runs["method"] == method], column)
        if curve is not None:
            grid, mean, err, n = curve
            ax.plot(grid, mean, color=method_color(method),
                    label=f"{METHOD_LABELS.get(method, method)} ({n} runs)")
            ax.fill_between(grid, mean - err, mean + err, alpha=0.25, color=method_color(method))
    control = survival_runs(table)
    control = control[(control["env_id"] == env_id) & (control["steps"] == steps)]
    curve = _mean_curve(control, column) if show_control else None
    if curve is not None:
        ax.plot(curve[0], curve[1], gid="survival-level",
                label=f"{SURVIVAL_CONTROL} control ({curve[3]} runs)", **SURVIVAL_STYLE)
    budget = f" ({steps / 1000:g}k steps, {demos_label(n_demos)})" if steps else ""
    ax.set(xlabel=x.replace("_", " "), ylabel="normalised return", title=env_id + budget)
    ax.axhline(1.0, **EXPERT_STYLE)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    return fig


def plot_aggregate(table, methods=COMPARISON_METHODS, n_demos: int | None = None,
                   n_resamples: int = 2000):
    """Interquartile mean of normalised scores per method with 95% stratified-bootstrap
    intervals (strata = domains) over the domains every method ran (``results.aggregate``;
    ValueError where none has ``MIN_SEEDS`` runs of each), and the constant-reward
    control's aggregate as a dotted line, its interval shaded. Returns (Figure,
    ``Aggregate``); ``Aggregate.to_frame()`` is the figure's table."""
    import matplotlib.pyplot as plt

    from ifo_kit.results import aggregate

    result = aggregate(table, methods, n_demos=n_demos, n_resamples=n_resamples)
    fig, ax = plt.subplots(figsize=(6.5, 1.2 + 0.5 * len(result.methods)))
    for k, method in enumerate(result.methods):
        centre, (lo, hi) = result.iqm[method], result.ci[method]
        ax.errorbar(centre, k, xerr=[[centre - lo], [hi - centre]], fmt="o", capsize=4,
                    color=method_color(method), gid=method)
        ax.text(hi + 0.03, k, f"n = {result.runs_per_stratum} runs x {len(result.domains)} "
                "domains", va="center", fontsize=8)
    ax.set_yticks(range(len(result.methods)), [METHOD_LABELS.get(m, m) for m in result.methods])
    ax.set(xlabel="IQM of normalised score (95% stratified bootstrap CI)",
           title=f"{len(result.domains)} domain(s), {result.runs_per_stratum} runs per domain "
                 f"and method, {result.n_demos} demos", ylim=(-0.7, len(result.methods) - 0.3))
    ax.title.set_fontsize(9)
    ax.invert_yaxis()  # the first method on top
    ax.axvline(1.0, **EXPERT_STYLE)
    if result.survival is not None:  # the reference every method is read against
        centre, (lo, hi) = result.survival
        ax.axvspan(lo, hi, color="gray", alpha=0.15, lw=0, gid="survival-ci")
        ax.axvline(centre, color="gray", ls=":", lw=1.5, gid="survival-level",
                   label=f"survival level (constant reward): {centre:.2f}")
        ax.legend(fontsize=7, loc="lower right")
    fig.text(0.01, 0.01, "domains: " + ", ".join(result.domains), fontsize=7, color="gray")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return fig, result
