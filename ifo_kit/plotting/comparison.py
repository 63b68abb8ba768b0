"""The paper's figures from a results table: score by number of demonstrations, learning
speed, and the aggregate over domains, each beside the survival level."""

from __future__ import annotations

import numpy as np

from ifo_kit.methods import COMPARISON_METHODS, ORACLE_METHODS
from ifo_kit.plotting.style import (CEILING_LABEL, CEILING_STYLE, EXPERT_STYLE, METHOD_LABELS,
                                    ORACLE_HATCH, SURVIVAL_LABEL, SURVIVAL_STYLE, method_color)
from ifo_kit.results import SURVIVAL_CONTROL, ceiling_runs, published_runs


#: most entries a figure's legend holds; beyond it, reference lines are named in a note
MAX_LEGEND_ENTRIES = 8


def _budget_per_domain(frame, budgets: dict | None) -> dict:
    """{env_id: steps}: ``budgets[env_id]`` where given, else the budget with the most
    seeds in the table (the larger one on a tie)."""
    chosen = {}
    for env_id, rows in frame.groupby("env_id", sort=False):
        if budgets and env_id in budgets:
            chosen[env_id] = int(budgets[env_id])
            continue
        seeds = rows.groupby("steps")["n_seeds"].sum()
        chosen[env_id] = int(max(seeds.index, key=lambda steps: (seeds[steps], steps)))
    return chosen


def _method_handles(methods):
    from matplotlib.patches import Patch

    return [Patch(facecolor=method_color(m), edgecolor="black", linewidth=0.4,
                  hatch=ORACLE_HATCH if m in ORACLE_METHODS else None,
                  label=METHOD_LABELS.get(m, m)) for m in methods]


def _draw_cell_bars(ax, rows, methods, counts, width):
    """Bars of one panel: x = demo counts, one bar per method, seeds written above."""
    for k, method in enumerate(methods):
        cells = rows[rows["method"] == method].set_index("n_demos")
        for j, n in enumerate(counts):
            if n not in cells.index:
                continue
            cell = cells.loc[n]
            x = j + (k - (len(methods) - 1) / 2) * width
            (bar,) = ax.bar(x, cell["mean"], width, color=method_color(method),
                            edgecolor="black", linewidth=0.4,
                            hatch=ORACLE_HATCH if method in ORACLE_METHODS else None)
            bar.set_gid(method)
            top = cell["mean"]
            if cell["n_seeds"] > 1:  # one seed has no standard error over seeds
                ax.errorbar(x, cell["mean"], yerr=cell["stderr"], color="black", capsize=2,
                            lw=0.8)
                top += cell["stderr"]
            ax.text(x, max(top, 0) + 0.02, str(int(cell["n_seeds"])), ha="center",
                    va="bottom", fontsize=6)


def plot_score_by_demos(table, methods=COMPARISON_METHODS, domains=None,
                        budgets: dict | None = None, ncols: int = 3):
    """The paper's Figure 3: normalised score by number of demonstration videos, one panel
    per domain.

    Bars are means over seeds, error bars standard errors over seeds (none for a single
    seed); the number above a bar is its seed count. Each method has its fixed colour
    (``METHOD_COLORS``) in every panel, oracles are hatched, the dotted line is the
    domain's survival level (the constant-reward control at the same budget, where the
    table has it), the dash-dotted line the learner's ceiling (the task-reward control:
    the same PPO on the env's own reward, where the table has it) and the dashed line the
    expert (1.0). One legend serves the figure, with at most ``MAX_LEGEND_ENTRIES``
    entries: where the methods and both controls fill it, the note at the top names the
    expert's line instead.

    Args:
        table: a results table (``load_results``).
        methods: the methods to draw, in bar order.
        domains: the panels, in order; default the table's domains in the paper's order.
            A domain without runs gets an empty panel that says so (pass
            ``ifo_kit.domains.PAPER_DOMAINS`` for all six).
        budgets: {env_id: env steps} to draw; default per domain the budget with the
            most seeds.
        ncols: panels per row.

    Returns:
        The matplotlib Figure.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from ifo_kit.results import comparison_table

    frame = comparison_table(table)
    frame = frame[frame["method"].isin(methods)]
    domains = list(dict.fromkeys(frame["env_id"])) if domains is None else list(domains)
    chosen = _budget_per_domain(frame, budgets)
    ncols = max(min(ncols, len(domains)), 1)
    nrows = max(int(np.ceil(len(domains) / ncols)), 1)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.3 * nrows + 0.8),
                             squeeze=False)
    drawn, survival_drawn, ceiling_drawn = set(), False, False
    ceilings = ceiling_runs(table).groupby(["env_id", "steps"])["normalized_score"].mean()
    # one bar width for the whole figure, so panels with fewer methods read the same
    width = 0.8 / max(frame.groupby(["env_id", "steps", "n_demos"]).size().max(), 1) \
        if len(frame) else 0.8
    for ax, env_id in zip(axes.flat, domains):
        rows = frame[(frame["env_id"] == env_id) & (frame["steps"] == chosen.get(env_id))]
        if rows.empty:
            ax.text(0.5, 0.5, "no runs", ha="center", va="center", transform=ax.transAxes)
            ax.set(title=env_id, xticks=[])
            continue
        present = [m for m in methods if m in set(rows["method"])]
        counts = sorted(rows["n_demos"].unique())
        _draw_cell_bars(ax, rows, present, counts, width)
        drawn.update(present)
        if rows["survival_n"].iloc[0] > 0:
            ax.axhline(rows["survival"].iloc[0], gid="survival-level", **SURVIVAL_STYLE)
            survival_drawn = True
        if (env_id, chosen.get(env_id)) in ceilings.index:
            ax.axhline(ceilings[(env_id, chosen[env_id])], gid="task-reward-ceiling",
                       **CEILING_STYLE)
            ceiling_drawn = True
        ax.axhline(1.0, gid="expert-level", **EXPERT_STYLE)
        ax.set_xticks(np.arange(len(counts)), [str(n) for n in counts])
        ax.set_xlim(-0.5, len(counts) - 0.5)
        ax.set(title=f"{env_id} ({chosen[env_id] / 1000:g}k steps)",
               xlabel="demonstration videos", ylabel="normalised score")
    for ax in list(axes.flat)[len(domains):]:
        ax.axis("off")
    handles = _method_handles([m for m in methods if m in drawn])
    if survival_drawn:
        handles.append(Line2D([], [], label=SURVIVAL_LABEL, **SURVIVAL_STYLE))
    if ceiling_drawn:
        handles.append(Line2D([], [], label=CEILING_LABEL, **CEILING_STYLE))
    note = "numbers above bars: seeds; error bars: standard error over seeds"
    if len(handles) < MAX_LEGEND_ENTRIES:
        handles.append(Line2D([], [], label="expert (1.0)", **EXPERT_STYLE))
    else:   # a full legend: the expert's line is named in the note instead
        note += "; dashed line: the expert (1.0)"
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=8,
               frameon=False)
    fig.text(0.99, 0.99, note, ha="right", va="top", fontsize=7, color="gray")
    fig.tight_layout(rect=(0, 0.1 if len(handles) > 4 else 0.06, 1, 0.97))
    return fig


def _mean_curve(rows, column: int):
    """Mean and standard error over runs of their learning curves, on the union of their
    x values (each curve linearly interpolated). Returns (x, mean, stderr, runs)."""
    from ifo_kit.results import curve_array

    curves = [curve_array(row) for _, row in rows.iterrows()]
    curves = [c for c in curves if len(c)]
    if not curves:
        return None
    grid = np.unique(np.concatenate([c[:, column] for c in curves]))
    values = np.stack([np.interp(grid, c[:, column], c[:, 2]) for c in curves])
    mean = values.mean(0)
    err = values.std(0, ddof=1) / np.sqrt(len(values)) if len(values) > 1 else 0 * mean
    return grid, mean, err, len(values)


def plot_learning_speed(table, env_id: str = "InvertedPendulum-v5",
                        methods=("proprio", "gaifo"), x: str = "iteration",
                        show_control: bool = True, steps: int | None = None):
    """The paper's learning-speed figure: normalised return of the evaluation during
    training against iterations (or env steps), mean and standard error over runs (seeds
    and demo counts pooled) per method, in the methods' fixed colours, at one budget
    (``steps``; default the budget with the most runs of these methods on ``env_id``).

    With ``show_control``, the constant-reward control's curve on the same domain is drawn
    too (dotted black): a method that rises no faster than it learned to survive, not
    to imitate.

    Returns:
        The matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    from ifo_kit.results import survival_runs

    column = {"iteration": 0, "env_steps": 1}[x]
    fig, ax = plt.subplots(figsize=(6, 3.6))
    runs = published_runs(table)
    runs = runs[(runs["env_id"] == env_id) & runs["method"].isin(methods)]
    if steps is None and len(runs):
        counts = runs.groupby("steps").size()
        steps = int(max(counts.index, key=lambda budget: (counts[budget], budget)))
    runs = runs[runs["steps"] == steps]
    for method in methods:
        curve = _mean_curve(runs[(runs["env_id"] == env_id) & (runs["method"] == method)],
                            column)
        if curve is None:
            continue
        grid, mean, err, n = curve
        ax.plot(grid, mean, color=method_color(method),
                label=f"{METHOD_LABELS.get(method, method)} ({n} runs)")
        ax.fill_between(grid, mean - err, mean + err, alpha=0.25, color=method_color(method))
    control = survival_runs(table)
    control = control[(control["env_id"] == env_id) & (control["steps"] == steps)]
    curve = _mean_curve(control, column) if show_control else None
    if curve is not None:
        grid, mean, err, n = curve
        ax.plot(grid, mean, gid="survival-level", label=f"{SURVIVAL_CONTROL} control ({n} runs)",
                **SURVIVAL_STYLE)
    budget = f" ({steps / 1000:g}k steps)" if steps else ""
    ax.set(xlabel=x.replace("_", " "), ylabel="normalised return", title=env_id + budget)
    ax.axhline(1.0, **EXPERT_STYLE)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    return fig


def plot_aggregate(table, methods=COMPARISON_METHODS, n_demos: int | None = None,
                   n_resamples: int = 2000):
    """Interquartile mean of normalised scores per method with 95% stratified-bootstrap
    intervals (strata = domains), over the domains every method ran, with the runs per
    domain shown (``ifo_kit.results.aggregate`` says which domains and runs enter, and
    prints why others do not), and the same aggregate of the constant-reward control as a
    dotted line with its interval shaded (the survival level; absent where the control
    lacks runs).

    Raises:
        ValueError: no domain has at least ``MIN_SEEDS`` runs of every method.

    Returns:
        (Figure, ``Aggregate``); ``Aggregate.to_frame()`` is the table of the figure.
    """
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
    ax.set_yticks(range(len(result.methods)),
                  [METHOD_LABELS.get(m, m) for m in result.methods])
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
