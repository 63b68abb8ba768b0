"""One look for every figure: a method's colour and label, the oracles' hatch, the lines
a score is read against (survival level, the learner's ceiling, target, expert), and the
panel grid and shared legend of the multi-panel figures."""

#: how a method is named in legends and axis labels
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
SURVIVAL_LABEL = "survival level (constant-reward control)"
#: the learner's ceiling: what the task-reward control earns on the env's own reward
CEILING_STYLE = {"color": "tab:olive", "ls": "-.", "lw": 1.4}
CEILING_LABEL = "learner's ceiling (task-reward control, not imitation)"
#: the expert (normalised score 1.0) and a target score
EXPERT_STYLE = {"color": "gray", "ls": "--", "lw": 0.8}
TARGET_STYLE = {"color": "tab:green", "ls": "-.", "lw": 1}


def method_color(method: str) -> str:
    """The method's fixed colour (grey for a name the kit does not know)."""
    return METHOD_COLORS.get(method, "tab:gray")


def draw_levels(ax, survival=None, target=None, target_label=None) -> None:
    """The levels a score is read against: the survival level (gid ``"survival-level"``)
    and the target (gid ``"target"``) where given, and the expert's 1.0."""
    if survival is not None:
        ax.axhline(survival, gid="survival-level", label=SURVIVAL_LABEL, **SURVIVAL_STYLE)
    if target is not None:
        ax.axhline(target, gid="target", label=target_label or f"target {target:g}",
                   **TARGET_STYLE)
    ax.axhline(1.0, gid="expert-level", **EXPERT_STYLE)


def level_handles(survival: bool, target: bool, ceiling: bool = False,
                  expert: bool = True) -> list:
    """Legend entries of the levels drawn (for a legend shared by several panels)."""
    from matplotlib.lines import Line2D

    entries = [(survival, SURVIVAL_LABEL, SURVIVAL_STYLE), (ceiling, CEILING_LABEL, CEILING_STYLE),
               (target, "target", TARGET_STYLE), (expert, "expert (1.0)", EXPERT_STYLE)]
    return [Line2D([], [], label=label, **style) for drawn, label, style in entries if drawn]


def panel_grid(n: int, ncols: int, width: float, height: float, extra: float = 0.0, **kw):
    """(Figure, axes (rows, cols)) of ``n`` panels of ``width`` x ``height`` inches,
    ``ncols`` to a row (``extra`` inches for a shared legend); unused panels are hidden."""
    import matplotlib.pyplot as plt

    ncols = max(1, min(ncols, n))
    nrows = max(1, -(-n // ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows + extra),
                             squeeze=False, **kw)
    for ax in axes.flat[n:]:
        ax.axis("off")
    return fig, axes


def legend_below(fig, handles, bottom: float, ncol: int = 3, top: float = 1.0):
    """One legend for the whole figure, under its panels; returns the figure."""
    fig.legend(handles=handles, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, bottom, 1, top))
    return fig


def steps_axis(ax, ylabel: str | None = None) -> None:
    """An env-steps x axis ticked "50k"/"1M" (six-digit labels run into each other), a
    grid, and ``ylabel``."""
    from matplotlib.ticker import FuncFormatter

    ax.xaxis.set_major_formatter(FuncFormatter(
        lambda x, _: f"{x / 1e6:g}M" if x >= 1e6 else f"{x / 1e3:g}k"))
    ax.set(xlabel="env steps", ylabel=ylabel)
    ax.grid(alpha=0.3)
