"""Figures of the appendix notebooks that no other plotting module draws: the kept
policies of several runs, evaluated again, one panel per arm with its seeds in it."""

from __future__ import annotations

import numpy as np

from ifo_kit.plotting.style import EXPERT_STYLE, SURVIVAL_LABEL, SURVIVAL_STYLE

#: line styles cycled over the seeds of one panel (colours cycle too, so any two seeds of
#: a panel differ in at least one of them)
SEED_LINESTYLES = ("-", "--", ":", "-.")


def seed_style(index: int) -> dict:
    """Colour and line style of the ``index``-th seed of a panel (tab10, four dash styles)."""
    return {"color": f"C{index % 10}", "ls": SEED_LINESTYLES[index % len(SEED_LINESTYLES)]}


def _steps_label(value, _position=None) -> str:
    return f"{value / 1e6:g}M" if value >= 1e6 else f"{value / 1e3:g}k"


def _decorate_panel(ax, name: str, n_seeds: int, survival: float | None,
                    target: float | None) -> None:
    """One arm's panel: the survival level and the target (where given), the expert's
    level, env steps on x, and a title naming the arm and its seed count."""
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    if survival is not None:
        ax.axhline(survival, gid="survival-level", **SURVIVAL_STYLE)
    if target is not None:
        ax.axhline(target, color="tab:green", ls="-.", lw=1, gid="target")
    ax.axhline(1.0, **EXPERT_STYLE)
    ax.xaxis.set_major_locator(MaxNLocator(4))
    ax.xaxis.set_major_formatter(FuncFormatter(_steps_label))
    ax.set_title(f"{name}\n({n_seeds} seed{'s' if n_seeds != 1 else ''})", fontsize=9)
    ax.set_xlabel("env steps")
    ax.grid(alpha=0.3)


def plot_reevaluated_arms(panels: dict, survival: dict | None = None,
                          target: dict | None = None, ncols: int = 3,
                          title: str = "Kept policies evaluated again on new episodes"):
    """One panel per arm: each seed's kept policies re-scored on new episodes (a line per
    seed, labelled with its seed at its end), the median over the arm's seeds (thick
    black) and the recorded 3-episode points (small grey dots).

    Args:
        panels: {panel title (words): re-evaluation table of one arm}, the table with
            columns ``seed``, ``env_steps``, ``point`` (the recorded curve point) and
            ``score`` (the re-evaluated score), as ``curve_policies.load_reevaluations``
            gives it.
        survival: {panel title: survival level} (dotted line), ``None`` where absent.
        target: {panel title: the domain's target score} (dash-dotted line).
        ncols: panels per row.
        title: the figure's title.

    Returns:
        The matplotlib Figure; one legend serves every panel (at most six entries).
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    if not panels:
        raise ValueError("no panels to draw")
    survival, target = survival or {}, target or {}
    ncols = max(1, min(ncols, len(panels)))
    nrows = int(np.ceil(len(panels) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.4 * ncols, 3.2 * nrows + 0.7),
                             squeeze=False, sharey=True)
    drew_survival = drew_target = False
    for ax, (name, table) in zip(axes.flat, panels.items()):
        seeds = sorted(table["seed"].unique())
        for k, seed in enumerate(seeds):
            run = table[table["seed"] == seed].sort_values("env_steps")
            ax.plot(run["env_steps"], run["point"], ".", color="0.6", ms=3, zorder=1)
            ax.plot(run["env_steps"], run["score"], lw=1.1, zorder=2, gid=f"seed-{seed}",
                    **seed_style(k))
            last = run.iloc[-1]
            ax.annotate(f"s{seed}", (last["env_steps"], last["score"]), xytext=(3, 0),
                        textcoords="offset points", fontsize=6, va="center",
                        color=seed_style(k)["color"])
        median = table.groupby("env_steps")["score"].median()
        ax.plot(median.index, median.values, color="black", lw=2.2, zorder=3, gid="median")
        drew_survival |= survival.get(name) is not None
        drew_target |= target.get(name) is not None
        _decorate_panel(ax, name, len(seeds), survival.get(name), target.get(name))
    for ax in axes[:, 0]:
        ax.set_ylabel("normalised score")
    for ax in list(axes.flat)[len(panels):]:
        ax.axis("off")
    handles = [Line2D([], [], color="C0", lw=1.1,
                      label="one seed, re-evaluated (colour and dash per seed, sN at its end)"),
               Line2D([], [], color="black", lw=2.2, label="median over the seeds"),
               Line2D([], [], color="0.6", marker=".", ls="", label="recorded 3-episode point")]
    if drew_survival:
        handles.append(Line2D([], [], label=SURVIVAL_LABEL, **SURVIVAL_STYLE))
    if drew_target:
        handles.append(Line2D([], [], color="tab:green", ls="-.", lw=1, label="target"))
    handles.append(Line2D([], [], label="expert (1.0)", **EXPERT_STYLE))
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.09 if nrows == 1 else 0.06, 1, 1))
    return fig


def plot_arm_seeds(arms: dict, survival: float | None = None, target: float | None = None,
                   ncols: int = 3, title: str = "", sharey: bool = True):
    """One panel per arm: each seed's recorded learning curve (normalised return of the
    3-episode evaluations during training, a colour and dash per seed, labelled sN at its
    end) and a dot at its final score.

    Args:
        arms: {panel title (words): results rows of one arm (``load_results``), a row per
            seed, each with its ``learning_curve``}.
        survival: the survival level on the same budget (dotted line), if any.
        target: the domain's target score (dash-dotted line), if any.
        ncols: panels per row.
        title: the figure's title; say what changes between the panels.

    Returns:
        The matplotlib Figure; one legend serves every panel (at most five entries).
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from ifo_kit.results import curve_array

    if not arms:
        raise ValueError("no arms to draw")
    ncols = max(1, min(ncols, len(arms)))
    nrows = int(np.ceil(len(arms) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.4 * ncols, 3.2 * nrows + 0.7),
                             squeeze=False, sharey=sharey)
    for ax, (name, rows) in zip(axes.flat, arms.items()):
        rows = rows.sort_values("seed")
        for k, (_, row) in enumerate(rows.iterrows()):
            style = seed_style(k)
            curve = curve_array(row)
            if len(curve):
                ax.plot(curve[:, 1], curve[:, 2], lw=1.0, gid=f"seed-{row['seed']}", **style)
            x = row["steps"]
            ax.plot(x, row["normalized_score"], "o", color=style["color"], mec="black",
                    mew=0.5, ms=5, zorder=3)
            ax.annotate(f"s{row['seed']}", (x, row["normalized_score"]), xytext=(4, 0),
                        textcoords="offset points", fontsize=6, va="center",
                        color=style["color"])
        _decorate_panel(ax, name, len(rows), survival, target)
    for ax in axes[:, 0]:
        ax.set_ylabel("normalised return")
    for ax in list(axes.flat)[len(arms):]:
        ax.axis("off")
    handles = [Line2D([], [], color="C0", lw=1.0,
                      label="one seed's 3-episode points (colour and dash per seed)"),
               Line2D([], [], color="C0", marker="o", mec="black", ls="",
                      label="its final policy (sN: seed N)")]
    if survival is not None:
        handles.append(Line2D([], [], label=SURVIVAL_LABEL, **SURVIVAL_STYLE))
    if target is not None:
        handles.append(Line2D([], [], color="tab:green", ls="-.", lw=1, label="target"))
    handles.append(Line2D([], [], label="expert (1.0)", **EXPERT_STYLE))
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.09 if nrows == 1 else 0.06, 1, 1))
    return fig
