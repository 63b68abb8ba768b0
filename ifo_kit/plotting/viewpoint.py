"""The viewpoint study's figures: D's reward margin and verdict for an expert filmed from
elsewhere, per remedy, and the scores of runs that used each remedy."""

from __future__ import annotations

import numpy as np

from ifo_kit.plotting.style import SURVIVAL_LABEL, SURVIVAL_STYLE

#: the bars of each remedy in the viewpoint figures (``ifo_kit.research.viewpoint.REMEDIES``)
REMEDY_COLORS = {"none": "tab:gray", "view_augment": "tab:cyan",
                 "random_imitator_camera": "tab:olive"}


def _seed_bars(ax, x, groups, width, **style) -> None:
    """Bars of the means of ``groups`` (Series of seeds) at ``x``, standard-error whiskers,
    and a dot per seed."""
    ax.bar(x, [g.mean() if len(g) else np.nan for g in groups], width, capsize=3,
           yerr=[g.sem() if len(g) > 1 else 0.0 for g in groups], **style)
    for xi, g in zip(x, groups):
        ax.plot(np.full(len(g), xi), g, "k.", ms=4)


def plot_viewpoint_study(study):
    """The viewpoint study (``research.viewpoint.run_study``): per camera change, D's
    reward margin (nats per step) and the fraction of the perfect imitator's stacks D
    calls expert, one bar per remedy (mean over seeds, SE whiskers, seeds as dots)."""
    import matplotlib.pyplot as plt

    views = list(dict.fromkeys(study["view"]))
    remedies = [r for r in REMEDY_COLORS if r in set(study["remedy"])]
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.6))
    width = 0.8 / max(len(remedies), 1)
    for ax, (column, label) in zip(axes, [
            ("reward_margin", "reward margin: perfect imitator - random\n(nats per step)"),
            ("called_expert", "perfect imitator's stacks\nD calls expert (fraction)")]):
        for j, remedy in enumerate(remedies):
            rows = study[study["remedy"] == remedy]
            _seed_bars(ax, np.arange(len(views)) + (j - (len(remedies) - 1) / 2) * width,
                       [rows.loc[rows["view"] == v, column].astype(float) for v in views],
                       width, color=REMEDY_COLORS[remedy], label=remedy,
                       gid=f"{column}-{remedy}")
        ax.axhline(0.0, color="black", lw=0.6)
        ax.set_xticks(range(len(views)), views)
        ax.set(ylabel=label, xlabel="how the expert was filmed")
    axes[1].set_ylim(0, 1.05)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="upper center", ncol=len(remedies),
               fontsize=8, frameon=False, title="remedy", title_fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.88))
    return fig


def plot_viewpoint_scores(rows, survival: float | None = None):
    """Normalised scores of runs on one domain and budget, one bar per ``arm`` (mean of
    its rows' ``normalized_score``, one per seed; seeds as dots), beside the survival
    level."""
    import matplotlib.pyplot as plt

    arms = list(dict.fromkeys(rows["arm"]))
    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    for k, arm in enumerate(arms):
        _seed_bars(ax, [k], [rows.loc[rows["arm"] == arm, "normalized_score"].astype(float)],
                   0.6, color="tab:cyan" if "augment" in arm else "tab:blue", gid=arm)
    if survival is not None:
        ax.axhline(survival, label=SURVIVAL_LABEL, **SURVIVAL_STYLE)
        ax.legend(fontsize=8)
    ax.set_xticks(range(len(arms)), arms, fontsize=8)
    ax.set(ylabel="normalised score (expert = 1)")
    fig.tight_layout()
    return fig
