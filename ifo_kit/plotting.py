"""Plots people would rather look at than read: frame grids, inline video, curves, and the
paper's figures drawn from a results table.

Every figure of the comparison colours a method the same way (``METHOD_COLORS``), hatches
the oracles (they read privileged data), draws the survival level (the constant-reward
control's score) where the table has it, and carries one legend for the whole figure.
"""

from __future__ import annotations

import base64
import io

import numpy as np

from ifo_kit.methods import COMPARISON_METHODS, PRIVILEGED_METHODS
from ifo_kit.results import SURVIVAL_CONTROL, published_runs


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
    """Inline video for a notebook: an animated GIF in an HTML img tag.

    The GIF holds the frames at their own size and the browser draws it ``upscale`` times
    larger, pixel for pixel (``image-rendering: pixelated``): the notebook's bytes do not
    grow with the size on screen, as they would with the upscale inside the GIF.

    Args:
        frames: (T, H, W) uint8 frames; the first ``max_frames`` are shown.
        fps: frames per second of playback.
        upscale: display size over frame size (integer, >= 1).
    Returns:
        an ``IPython.display.HTML`` of ``W * upscale`` by ``H * upscale`` pixels.
    """
    from IPython.display import HTML

    if int(upscale) != upscale or upscale < 1:
        raise ValueError(f"upscale must be an integer >= 1, got {upscale}")
    frames = np.asarray(frames)[:max_frames]
    data = base64.b64encode(video_gif(frames, fps, upscale=1)).decode()
    height, width = frames.shape[1:]
    return HTML(f'<img src="data:image/gif;base64,{data}" width="{width * upscale}" '
                f'height="{height * upscale}" style="image-rendering: pixelated"/>')


METHOD_LABELS = {"proprio": "proprio (paper)", "gaifo": "GAIfO", "bco": "BCO", "tcn": "TCN",
                 "gail": "GAIL (oracle: s, a)", "gaifo-state": "GAIfO-state (oracle: s, s')",
                 "proprio-sac": "proprio-sac (SAC)"}
#: one colour per method in every panel of every figure (matplotlib's tab10 colours)
METHOD_COLORS = {"proprio": "tab:blue", "gaifo": "tab:orange", "bco": "tab:green",
                 "tcn": "tab:red", "gail": "tab:purple", "gaifo-state": "tab:brown",
                 "proprio-sac": "tab:cyan"}
#: hatch of the oracles' bars: they read the expert's states (and GAIL its actions)
ORACLE_HATCH = "//"
#: the survival level: what the constant-reward control earns by staying alive
SURVIVAL_STYLE = {"color": "black", "ls": ":", "lw": 1.4}
#: the expert: normalised score 1.0
EXPERT_STYLE = {"color": "gray", "ls": "--", "lw": 0.8}
#: a target score
TARGET_STYLE = {"color": "tab:green", "ls": "-.", "lw": 1}
SURVIVAL_LABEL = "survival level (constant-reward control)"


def method_color(method: str) -> str:
    """The method's fixed colour (grey for a name the kit does not know)."""
    return METHOD_COLORS.get(method, "tab:gray")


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
                  hatch=ORACLE_HATCH if m in PRIVILEGED_METHODS else None,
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
                            hatch=ORACLE_HATCH if method in PRIVILEGED_METHODS else None)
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
    table has it) and the dashed line the expert (1.0). One legend serves the figure.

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
    drawn, survival_drawn = set(), False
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
    handles.append(Line2D([], [], label="expert (1.0)", **EXPERT_STYLE))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=8,
               frameon=False)
    fig.text(0.99, 0.99, "numbers above bars: seeds; error bars: standard error over seeds",
             ha="right", va="top", fontsize=7, color="gray")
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
            _plot_run(ax, row, color, gid=f"seed-{row['seed']}", label=f"seed {row['seed']}",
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


def _plot_run(ax, row, color, *, gid: str, label: str | None = None, at: float | None = None,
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


def _score_levels(ax, survival: float | None, target: float | None) -> None:
    """The levels a score is read against: the constant-reward control (gid
    ``"survival-level"``), the target (``"target"``) where given, and the expert's 1.0."""
    if survival is not None:
        ax.axhline(survival, gid="survival-level", label=SURVIVAL_LABEL, **SURVIVAL_STYLE)
    if target is not None:
        ax.axhline(target, gid="target", label=f"target {target:g}", **TARGET_STYLE)
    ax.axhline(1.0, **EXPERT_STYLE)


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
            _plot_run(ax, row, color, gid=f"{label}/seed-{row['seed']}",
                      label=f"{label}: {len(rows)} seed(s), 3-episode points" if first else None,
                      dot_gid=f"{label}/final-{row['seed']}",
                      dot_label=f"{label}: final policy" if first else None, ms=6, alpha=0.75)
    _score_levels(ax, survival, target)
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

    from ifo_kit.curve_policies import peak_against_final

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


#: the bars of each remedy in the viewpoint figures (``ifo_kit.viewpoint.REMEDIES``)
REMEDY_COLORS = {"none": "tab:gray", "view_augment": "tab:cyan",
                 "random_imitator_camera": "tab:olive"}


def plot_viewpoint_study(study):
    """The viewpoint study (``ifo_kit.viewpoint.run_study``) as two bar panels per camera
    change: D's reward margin (nats per step) and the fraction of the perfect imitator's
    stacks D calls expert, one bar per remedy; bars are means over seeds with
    standard-error whiskers, dots the seeds.

    Returns:
        the matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    views = list(dict.fromkeys(study["view"]))
    remedies = [r for r in REMEDY_COLORS if r in set(study["remedy"])]
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.6))
    panels = [("reward_margin", "reward margin: perfect imitator - random\n(nats per step)"),
              ("called_expert", "perfect imitator's stacks\nD calls expert (fraction)")]
    width = 0.8 / max(len(remedies), 1)
    for ax, (column, label) in zip(axes, panels):
        for j, remedy in enumerate(remedies):
            rows = study[study["remedy"] == remedy]
            x = np.arange(len(views)) + (j - (len(remedies) - 1) / 2) * width
            groups = [rows.loc[rows["view"] == v, column].astype(float) for v in views]
            means = [g.mean() if len(g) else np.nan for g in groups]
            errors = [g.sem() if len(g) > 1 else 0.0 for g in groups]
            ax.bar(x, means, width, yerr=errors, capsize=3, color=REMEDY_COLORS[remedy],
                   label=remedy, gid=f"{column}-{remedy}")
            for xi, g in zip(x, groups):
                ax.plot(np.full(len(g), xi), g, "k.", ms=3)
        ax.axhline(0.0, color="black", lw=0.6)
        ax.set_xticks(range(len(views)), views)
        ax.set(ylabel=label, xlabel="how the expert was filmed")
    axes[1].set_ylim(0, 1.05)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(remedies), fontsize=8,
               frameon=False, title="remedy", title_fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.88))
    return fig


def plot_viewpoint_scores(rows, survival: float | None = None):
    """Normalised scores of imitation runs on the same domain and budget, one bar per arm
    (``rows``: columns ``arm`` and ``normalized_score``, one row per seed), seeds as dots,
    the survival level as a line.

    Returns:
        the matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    arms = list(dict.fromkeys(rows["arm"]))
    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    for k, arm in enumerate(arms):
        scores = rows.loc[rows["arm"] == arm, "normalized_score"].astype(float)
        ax.bar(k, scores.mean(), 0.6, yerr=scores.sem() if len(scores) > 1 else 0.0,
               capsize=4, color="tab:blue" if "augment" not in arm else "tab:cyan", gid=arm)
        ax.plot(np.full(len(scores), k), scores, "k.", ms=5)
    if survival is not None:
        ax.axhline(survival, label=SURVIVAL_LABEL, **SURVIVAL_STYLE)
        ax.legend(fontsize=8)
    ax.set_xticks(range(len(arms)), arms, fontsize=8)
    ax.set(ylabel="normalised score (expert = 1)")
    fig.tight_layout()
    return fig


def _thousands_of_steps(ax) -> None:
    """Env-steps ticks as "50k", not "50000": six-digit labels run into each other in a
    panel of a multi-panel figure."""
    import matplotlib.pyplot as plt

    ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda x, _: f"{x / 1000:g}k"))


def plot_discriminator_curves(curves, arms: dict[str, str], window: int = 5):
    """D's accuracy on imitator stacks and the learned reward's spread per iteration, one
    line per arm (mean over its seeds, smoothed over ``window`` iterations), from
    ``ifo_kit.study.collect_curves``.

    Args:
        arms: label -> ``variant`` of the runs to draw, e.g. ``{"default": ""}``.
    Returns:
        the matplotlib Figure.
    Raises:
        ValueError: ``curves`` of more than one domain (``study.shipped_study`` gives one).
    """
    import matplotlib.pyplot as plt

    if "env_id" in curves and curves["env_id"].nunique() > 1:
        raise ValueError(f"plot one domain's study at a time; these curves hold "
                         f"{sorted(curves['env_id'].unique())}")
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.3), sharex=True)
    panels = [("acc_imitator", "D right on the imitator's stacks\n(fraction, during training)"),
              ("reward_std", "spread of the learned reward\n(std over the rollout)")]
    for k, (label, variant) in enumerate(arms.items()):
        runs = curves[curves["variant"] == variant]
        if runs.empty:
            continue
        mean = runs.groupby("env_steps")[[c for c, _ in panels]].mean()
        seeds = runs["seed"].nunique()
        for ax, (column, _) in zip(axes, panels):
            smooth = mean[column].rolling(window, min_periods=1).mean()
            ax.plot(mean.index, smooth, color=f"C{k}", label=f"{label} ({seeds} seeds)",
                    gid=f"{column}-{variant}")
    for ax, (_, ylabel) in zip(axes, panels):
        ax.set(xlabel="env steps", ylabel=ylabel)
        _thousands_of_steps(ax)
    axes[0].axhline(0.5, color="gray", lw=0.6, ls="--")  # chance: D cannot tell
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_seed_d_curves(rows, curves, survival: float | None = None,
                       target: float | None = None, title: str | None = None, window: int = 5):
    """One arm's runs seed by seed: the score on the way, beside what D did meanwhile.

    Three panels on one axis of env steps, one colour per seed: the learning curve
    (3-episode points, and the final policy's score ± its SE as a dot), D's accuracy on the
    imitator's stacks while it trained on them, and the spread of the learned reward; the
    last two smoothed over ``window`` D updates. Seeds apart, not their mean: whether D
    gives ground *where* a seed nears the expert is a question about each run.

    Args:
        rows: results rows of the arm, one per seed (``study.shipped_sac_curves``).
        curves: D's statistics per update of the same runs (columns ``seed``,
            ``env_steps``, ``acc_imitator``, ``reward_std``).
        survival, target: levels drawn on the score panel (normalised score).
        title: the figure's title.

    Returns:
        The matplotlib Figure (three Axes). Seed S's lines have gids ``"score-S"``,
        ``"acc_imitator-S"`` and ``"reward_std-S"``.

    Raises:
        ValueError: no rows, or a row's seed without a curve.
    """
    import matplotlib.pyplot as plt

    if not len(rows):
        raise ValueError("plot_seed_d_curves needs at least one run")
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.4), sharex=True)
    for k, (_, row) in enumerate(rows.sort_values("seed").iterrows()):
        seed, color = int(row["seed"]), f"C{k}"
        run = curves[curves["seed"] == seed].sort_values("env_steps")
        if run.empty:
            raise ValueError(f"seed {seed} has no D curve")
        _plot_run(axes[0], row, color, gid=f"score-{seed}", label=f"seed {seed}")
        for ax, column in zip(axes[1:], ("acc_imitator", "reward_std")):
            smooth = run[column].rolling(window, min_periods=1).mean()
            ax.plot(run["env_steps"], smooth, color=color, lw=1.0, gid=f"{column}-{seed}")
    _score_levels(axes[0], survival, target)
    axes[1].axhline(0.5, color="gray", lw=0.6, ls="--")   # chance: D cannot tell
    ylabels = ("normalised return\n(3-episode points; dot: final policy)",
               "D right on the imitator's stacks\n(fraction, during training)",
               "spread of the learned reward\n(std over the stacks D last trained on)")
    for ax, ylabel in zip(axes, ylabels):
        ax.set(xlabel="env steps", ylabel=ylabel)
        _thousands_of_steps(ax)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_score_against_d_statistics(runs, arms: dict[str, str], n_permutations: int = 10_000):
    """Each run's final score against D's accuracy on imitator stacks and the reward's
    spread over its last quarter of training (``ifo_kit.study.run_statistics``), one colour
    per arm; each panel's title gives Spearman's rho over the drawn runs and its
    permutation p-value (``study.rank_correlation``).

    Args:
        runs: ``study.run_statistics`` frame.
        arms: label -> ``variant`` of the runs to draw.
    Returns:
        the matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    from ifo_kit.study import rank_correlation

    drawn = runs[runs["variant"].isin(list(arms.values()))]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
    panels = [("acc_imitator", "D right on the imitator's stacks, last quarter"),
              ("reward_std", "spread of the learned reward, last quarter")]
    for ax, (column, xlabel) in zip(axes, panels):
        for k, (label, variant) in enumerate(arms.items()):
            mine = drawn[drawn["variant"] == variant]
            ax.scatter(mine[column], mine["normalized_score"], s=22, color=f"C{k}",
                       label=f"{label} ({len(mine)})", gid=f"{column}-{variant}")
        rho, p = rank_correlation(drawn[column], drawn["normalized_score"], n_permutations)
        ax.set(xlabel=xlabel, title=f"{len(drawn)} runs: Spearman rho {rho:+.2f}, p = {p:.2f}")
    axes[0].set_ylabel("normalised score")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig
