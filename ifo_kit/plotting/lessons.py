"""Figures of the appendix notebooks: several arms, one panel each with its seeds in it
(their recorded curves, or their kept policies evaluated again)."""

from __future__ import annotations

from ifo_kit.plotting.style import draw_levels, legend_below, level_handles, panel_grid, steps_axis

#: line styles cycled over the seeds of one panel (colours cycle too, so any two seeds of
#: a panel differ in at least one of them)
SEED_LINESTYLES = ("-", "--", ":", "-.")


def seed_style(index: int) -> dict:
    """Colour and line style of the ``index``-th seed of a panel (tab10, four dash styles)."""
    return {"color": f"C{index % 10}", "ls": SEED_LINESTYLES[index % len(SEED_LINESTYLES)]}


def _arm_panels(arms: dict, draw, survival: dict, target: dict, ylabel: str, handles: list,
                ncols: int, title: str, sharey: bool = True):
    """One panel per arm (``draw(ax, rows)`` draws its seeds and returns how many), the
    levels per panel, and one legend: ``handles`` and the levels drawn."""
    from matplotlib.lines import Line2D
    from matplotlib.ticker import MaxNLocator

    fig, axes = panel_grid(len(arms), ncols, 4.4, 3.2, extra=0.7, sharey=sharey)
    for ax, (name, rows) in zip(axes.flat, arms.items()):
        n_seeds = draw(ax, rows)
        draw_levels(ax, survival.get(name), target.get(name))
        ax.xaxis.set_major_locator(MaxNLocator(4))
        steps_axis(ax)
        ax.set_title(f"{name}\n({n_seeds} seed{'s' if n_seeds != 1 else ''})", fontsize=9)
    for ax in axes[:, 0]:
        ax.set_ylabel(ylabel)
    handles = [Line2D([], [], **h) for h in handles] + level_handles(
        any(v is not None for v in survival.values()), any(v is not None for v in target.values()))
    if title:
        fig.suptitle(title)
    return legend_below(fig, handles, 0.09 if axes.shape[0] == 1 else 0.06)


def _label_end(ax, seed, x, y, color) -> None:
    ax.annotate(f"s{seed}", (x, y), xytext=(3, 0), textcoords="offset points", fontsize=6,
                va="center", color=color)


def plot_reevaluated_arms(panels: dict, survival: dict | None = None,
                          target: dict | None = None, ncols: int = 3,
                          title: str = "Kept policies evaluated again on new episodes"):
    """A panel per arm ({title: re-evaluation table with ``seed``, ``env_steps``,
    ``point``, ``score``}): each seed's kept policies re-scored on new episodes (a line,
    sN at its end), the median over seeds (thick black), the recorded 3-episode points
    (grey dots), and the levels ``survival`` and ``target`` ({title: level}); one legend."""
    if not panels:
        raise ValueError("no panels to draw")

    def draw(ax, table):
        seeds = sorted(table["seed"].unique())
        for k, seed in enumerate(seeds):
            run = table[table["seed"] == seed].sort_values("env_steps")
            ax.plot(run["env_steps"], run["point"], ".", color="0.6", ms=3, zorder=1)
            ax.plot(run["env_steps"], run["score"], lw=1.1, zorder=2, gid=f"seed-{seed}",
                    **seed_style(k))
            _label_end(ax, seed, run["env_steps"].iloc[-1], run["score"].iloc[-1],
                       seed_style(k)["color"])
        median = table.groupby("env_steps")["score"].median()
        ax.plot(median.index, median.values, color="black", lw=2.2, zorder=3, gid="median")
        return len(seeds)

    return _arm_panels(panels, draw, survival or {}, target or {}, "normalised score", [
        {"color": "C0", "lw": 1.1,
         "label": "one seed, re-evaluated (colour and dash per seed, sN at its end)"},
        {"color": "black", "lw": 2.2, "label": "median over the seeds"},
        {"color": "0.6", "marker": ".", "ls": "", "label": "recorded 3-episode point"}],
        ncols, title)


def plot_arm_seeds(arms: dict, survival: float | None = None, target: float | None = None,
                   ncols: int = 3, title: str = "", sharey: bool = True):
    """A panel per arm ({title: results rows, one per seed}): each seed's recorded
    learning curve (a colour and dash per seed, sN at its end) and its final score's dot,
    beside the levels ``survival`` and ``target`` of every panel; one legend. ``title``
    says what changes between the panels."""
    from ifo_kit.results import curve_array

    if not arms:
        raise ValueError("no arms to draw")

    def draw(ax, rows):
        for k, (_, row) in enumerate(rows.sort_values("seed").iterrows()):
            style, curve = seed_style(k), curve_array(row)
            if len(curve):
                ax.plot(curve[:, 1], curve[:, 2], lw=1.0, gid=f"seed-{row['seed']}", **style)
            ax.plot(row["steps"], row["normalized_score"], "o", color=style["color"],
                    mec="black", mew=0.5, ms=5, zorder=3)
            _label_end(ax, row["seed"], row["steps"], row["normalized_score"], style["color"])
        return len(rows)

    return _arm_panels(arms, draw, dict.fromkeys(arms, survival), dict.fromkeys(arms, target),
                       "normalised return", [
                           {"color": "C0", "lw": 1.0, "label": "one seed's 3-episode points "
                            "(colour and dash per seed)"},
                           {"color": "C0", "marker": "o", "mec": "black", "ls": "",
                            "label": "its final policy (sN: seed N)"}],
                       ncols, title, sharey)
