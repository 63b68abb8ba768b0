"""What the discriminator did during training: its accuracy on the imitator's stacks and
the learned reward's spread, per arm and seed by seed, and scores against both."""

from __future__ import annotations

from ifo_kit.plotting.curves import draw_run, draw_score_levels


def _thousands_of_steps(ax) -> None:
    """Env-steps ticks as "50k", not "50000": six-digit labels run into each other in a
    panel of a multi-panel figure."""
    import matplotlib.pyplot as plt

    ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda x, _: f"{x / 1000:g}k"))


def _finish_step_panels(fig, axes, ylabels, title: str | None):
    """Label and grid panels that share an axis of env steps; legend on the first."""
    for ax, ylabel in zip(axes, ylabels):
        ax.set(xlabel="env steps", ylabel=ylabel)
        _thousands_of_steps(ax)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_discriminator_curves(curves, arms: dict[str, str], window: int = 5):
    """D's accuracy on imitator stacks and the learned reward's spread per iteration, one
    line per arm (mean over its seeds at each iteration, drawn at their mean env steps, and
    smoothed over ``window`` iterations), from ``ifo_kit.research.study.collect_curves``.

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
        # by D update, not by env step: an off-policy run's D updates fall a few env steps
        # apart from seed to seed, and a mean per env step would be one seed's value each
        mean = runs.groupby("iteration")[[c for c, _ in panels] + ["env_steps"]].mean()
        seeds = runs["seed"].nunique()
        for ax, (column, _) in zip(axes, panels):
            smooth = mean[column].rolling(window, min_periods=1).mean()
            ax.plot(mean["env_steps"], smooth, color=f"C{k}", label=f"{label} ({seeds} seeds)",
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
        draw_run(axes[0], row, color, gid=f"score-{seed}", label=f"seed {seed}")
        for ax, column in zip(axes[1:], ("acc_imitator", "reward_std")):
            smooth = run[column].rolling(window, min_periods=1).mean()
            ax.plot(run["env_steps"], smooth, color=color, lw=1.0, gid=f"{column}-{seed}")
    draw_score_levels(axes[0], survival, target)
    axes[1].axhline(0.5, color="gray", lw=0.6, ls="--")   # chance: D cannot tell
    ylabels = ("normalised return\n(3-episode points; dot: final policy)",
               "D right on the imitator's stacks\n(fraction, during training)",
               "spread of the learned reward\n(std over the stacks D last trained on)")
    return _finish_step_panels(fig, axes, ylabels, title)


def plot_score_against_d_statistics(runs, arms: dict[str, str], n_permutations: int = 10_000):
    """Each run's final score against D's accuracy on imitator stacks and the reward's
    spread over its last quarter of training (``ifo_kit.research.study.run_statistics``), one colour
    per arm; each panel's title gives Spearman's rho over the drawn runs and its
    permutation p-value (``results.rank_correlation``).

    Args:
        runs: ``study.run_statistics`` frame.
        arms: label -> ``variant`` of the runs to draw.
    Returns:
        the matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    from ifo_kit.results.uncertainty import rank_correlation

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


def plot_reward_over_training(summary, title: str | None = None):
    """What the D kept at each curve point paid, one colour per seed: D_N's reward per
    step for the expert's new episodes (dashed) and for the learner of point N (solid),
    their ratio, and the learner's score on the same filmed episodes.

    A ratio far above 1 with the learner's reward near 0 is a D with no slope where the
    learner is: whatever the learner does earns almost nothing, whatever it changes.

    Args:
        summary: ``reward_probe.over_training_summary`` of one or more runs (columns
            ``seed``, ``env_steps``, ``learner_reward``, ``expert_reward``,
            ``expert_over_learner``, ``learner_score``), under the paper's -log D
            (rewards > 0, for the log axes).
        title: the figure's title.

    Returns:
        The matplotlib Figure (three Axes). Seed S's lines have gids ``"learner-S"``,
        ``"expert-S"``, ``"ratio-S"`` and ``"score-S"``.

    Raises:
        ValueError: no rows, or a reward <= 0 (the -logit form: plot the difference).
    """
    import matplotlib.pyplot as plt

    if not len(summary):
        raise ValueError("plot_reward_over_training needs at least one point")
    if (summary[["learner_reward", "expert_reward"]] <= 0).any(axis=None):
        raise ValueError("a reward <= 0 cannot go on a log axis: these D's pay -logit D, "
                         "read expert_minus_learner instead")
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.4), sharex=True)
    for k, (seed, run) in enumerate(summary.sort_values("env_steps").groupby("seed")):
        color = f"C{k}"
        axes[0].plot(run["env_steps"], run["learner_reward"], color=color, lw=1.2,
                     label=f"seed {seed}", gid=f"learner-{seed}")
        axes[0].plot(run["env_steps"], run["expert_reward"], color=color, lw=1.0, ls="--",
                     gid=f"expert-{seed}")
        axes[1].plot(run["env_steps"], run["expert_over_learner"], color=color, lw=1.2,
                     gid=f"ratio-{seed}")
        axes[2].plot(run["env_steps"], run["learner_score"], color=color, lw=1.2,
                     marker=".", gid=f"score-{seed}")
    axes[0].set_yscale("log")
    axes[1].set_yscale("log")
    axes[1].axhline(1.0, color="gray", lw=0.6, ls="--")   # D pays both alike
    ylabels = ("D_N's reward per step (-log D)\nsolid: learner at N, dashed: expert",
               "expert's reward / learner's\n(the same D_N)",
               "the learner's score at N\n(the filmed episodes)")
    return _finish_step_panels(fig, axes, ylabels, title)
