"""What the discriminator did during training: its accuracy on the imitator's stacks and
the learned reward's spread, per arm and seed by seed, and scores against both."""

from __future__ import annotations

from ifo_kit.plotting.curves import draw_run
from ifo_kit.plotting.style import draw_levels, steps_axis

#: the two statistics of D drawn over training, and their axis labels
D_PANELS = (("acc_imitator", "D right on the imitator's stacks\n(fraction, during training)"),
            ("reward_std", "spread of the learned reward\n(std over the rollout)"))


def _step_panels(n: int, ylabels, title: str | None = None, width: float = 13):
    """A row of ``n`` panels sharing an axis of env steps; returns (fig, axes, finish),
    ``finish()`` labelling them, putting the legend on the first, returning the figure."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, n, figsize=(width, 3.4), sharex=True)

    def finish(fontsize=7):
        for ax, ylabel in zip(axes, ylabels):
            steps_axis(ax, ylabel)
        axes[0].legend(fontsize=fontsize)
        if title:
            fig.suptitle(title)
        fig.tight_layout()
        return fig
    return fig, axes, finish


def plot_discriminator_curves(curves, arms: dict[str, str], window: int = 5):
    """D's accuracy on imitator stacks and the learned reward's spread per D update, one
    line per arm (label -> ``variant``): the mean over its seeds at each iteration, at their
    mean env steps, smoothed over ``window`` updates, from ``study.collect_curves``.

    Raises:
        ValueError: ``curves`` of more than one domain.
    """
    if "env_id" in curves and curves["env_id"].nunique() > 1:
        raise ValueError(f"plot one domain's study at a time; these curves hold "
                         f"{sorted(curves['env_id'].unique())}")
    fig, axes, finish = _step_panels(2, [label for _, label in D_PANELS], width=11)
    for k, (label, variant) in enumerate(arms.items()):
        runs = curves[curves["variant"] == variant]
        if runs.empty:
            continue
        # by D update, not by env step: an off-policy run's D updates fall a few env steps
        # apart from seed to seed, and a mean per env step would be one seed's value each
        mean = runs.groupby("iteration")[[c for c, _ in D_PANELS] + ["env_steps"]].mean()
        for ax, (column, _) in zip(axes, D_PANELS):
            ax.plot(mean["env_steps"], mean[column].rolling(window, min_periods=1).mean(),
                    color=f"C{k}", label=f"{label} ({runs['seed'].nunique()} seeds)",
                    gid=f"{column}-{variant}")
    axes[0].axhline(0.5, color="gray", lw=0.6, ls="--")  # chance: D cannot tell
    return finish(fontsize=8)


def plot_seed_d_curves(rows, curves, survival: float | None = None,
                       target: float | None = None, title: str | None = None, window: int = 5):
    """One arm's runs (``rows``, one per seed), a colour per seed: the learning curve and
    final score beside the levels, D's accuracy on the imitator's stacks and the learned
    reward's spread (``curves``: columns ``seed``, ``env_steps``, ``acc_imitator``,
    ``reward_std``), the last two smoothed over ``window`` D updates. Gids ``"score-S"``,
    ``"acc_imitator-S"``, ``"reward_std-S"``. ValueError: no rows, a seed without a curve."""
    if not len(rows):
        raise ValueError("plot_seed_d_curves needs at least one run")
    fig, axes, finish = _step_panels(3, ["normalised return\n(3-episode points; dot: final "
                                         "policy)", *(label for _, label in D_PANELS)], title)
    for k, (_, row) in enumerate(rows.sort_values("seed").iterrows()):
        seed = int(row["seed"])
        run = curves[curves["seed"] == seed].sort_values("env_steps")
        if run.empty:
            raise ValueError(f"seed {seed} has no D curve")
        draw_run(axes[0], row, f"C{k}", gid=f"score-{seed}", label=f"seed {seed}")
        for ax, (column, _) in zip(axes[1:], D_PANELS):
            ax.plot(run["env_steps"], run[column].rolling(window, min_periods=1).mean(),
                    color=f"C{k}", lw=1.0, gid=f"{column}-{seed}")
    draw_levels(axes[0], survival, target)
    axes[1].axhline(0.5, color="gray", lw=0.6, ls="--")   # chance: D cannot tell
    return finish()


def plot_score_against_d_statistics(runs, arms: dict[str, str], n_permutations: int = 10_000):
    """Each run's final score against D's accuracy on imitator stacks and the reward's
    spread over its last quarter of training (``study.run_statistics``), one colour per
    arm (label -> ``variant``); each panel's title gives Spearman's rho over the drawn
    runs and its permutation p-value."""
    import matplotlib.pyplot as plt

    from ifo_kit.results.uncertainty import rank_correlation

    drawn = runs[runs["variant"].isin(list(arms.values()))]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
    for ax, (column, xlabel) in zip(axes, D_PANELS):
        for k, (label, variant) in enumerate(arms.items()):
            mine = drawn[drawn["variant"] == variant]
            ax.scatter(mine[column], mine["normalized_score"], s=22, color=f"C{k}",
                       label=f"{label} ({len(mine)})", gid=f"{column}-{variant}")
        rho, p = rank_correlation(drawn[column], drawn["normalized_score"], n_permutations)
        ax.set(xlabel=xlabel.split("\n")[0] + ", last quarter",
               title=f"{len(drawn)} runs: Spearman rho {rho:+.2f}, p = {p:.2f}")
    axes[0].set_ylabel("normalised score")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_reward_over_training(summary, title: str | None = None):
    """What the D kept at each curve point paid (``reward_probe.over_training_summary``,
    under -log D), a colour per seed: D_N's reward per step for the expert's new episodes
    (dashed, gid ``"expert-S"``) and the learner of point N (solid, ``"learner-S"``), their
    ratio (``"ratio-S"``) and the learner's score (``"score-S"``). A ratio far above 1 with
    the learner's reward near 0 is a D with no slope where the learner is. ValueError: no
    rows, or a reward <= 0 (the -logit form cannot go on a log axis)."""
    if not len(summary):
        raise ValueError("plot_reward_over_training needs at least one point")
    if (summary[["learner_reward", "expert_reward"]] <= 0).any(axis=None):
        raise ValueError("a reward <= 0 cannot go on a log axis: these D's pay -logit D, "
                         "read expert_minus_learner instead")
    fig, axes, finish = _step_panels(3, (
        "D_N's reward per step (-log D)\nsolid: learner at N, dashed: expert",
        "expert's reward / learner's\n(the same D_N)",
        "the learner's score at N\n(the filmed episodes)"), title)
    for k, (seed, run) in enumerate(summary.sort_values("env_steps").groupby("seed")):
        for ax, column, gid, style in (
                (axes[0], "learner_reward", "learner", {"label": f"seed {seed}", "lw": 1.2}),
                (axes[0], "expert_reward", "expert", {"ls": "--"}),
                (axes[1], "expert_over_learner", "ratio", {"lw": 1.2}),
                (axes[2], "learner_score", "score", {"lw": 1.2, "marker": "."})):
            ax.plot(run["env_steps"], run[column], color=f"C{k}", gid=f"{gid}-{seed}",
                    **{"lw": 1.0, **style})
    axes[0].set_yscale("log")
    axes[1].set_yscale("log")
    axes[1].axhline(1.0, color="gray", lw=0.6, ls="--")   # D pays both alike
    return finish()
