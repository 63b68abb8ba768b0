"""The comparison figures: fixed colours per method, one legend, survival lines, hatches."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402

from ifo_kit.domains import PAPER_DOMAINS  # noqa: E402
from ifo_kit.methods import COMPARISON_METHODS as METHODS  # noqa: E402
from ifo_kit.plotting import (METHOD_COLORS, ORACLE_HATCH, SURVIVAL_LABEL,  # noqa: E402
                              learning_curve, plot_aggregate, plot_learning_speed,
                              plot_score_by_demos, plot_seed_curves)
from synthetic_tables import make_table, run  # noqa: E402

HOPPER, CHEETAH = "Hopper-v5", "HalfCheetah-v5"


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


@pytest.fixture
def table(tmp_path):
    """Hopper: every method at 10 demos and a constant-reward control. HalfCheetah: only
    proprio and the two oracles, so per-panel colour cycling would shift their colours."""
    rows = []
    for k, method in enumerate(METHODS):
        rows += [run(HOPPER, method, 10, seed, 0.1 * k + 0.01 * seed) for seed in range(3)]
    rows += [run(HOPPER, "proprio", 10, seed, 0.29, control="constant-reward", reach=1)
             for seed in range(3)]
    for method in ("proprio", "gail", "gaifo-state"):
        rows += [run(CHEETAH, method, n, seed, 0.3) for n in (1, 10) for seed in range(3)]
    return make_table(tmp_path, rows)


def bars(ax):
    return [patch for patch in ax.patches if patch.get_gid() in METHOD_COLORS]


def test_each_method_keeps_its_colour_in_every_panel(table):
    fig = plot_score_by_demos(table)
    hopper, cheetah = fig.axes[:2]
    assert {b.get_gid() for b in bars(hopper)} == set(METHODS)
    assert {b.get_gid() for b in bars(cheetah)} == {"proprio", "gail", "gaifo-state"}
    for ax in (hopper, cheetah):
        for bar in bars(ax):
            assert bar.get_facecolor() == to_rgba(METHOD_COLORS[bar.get_gid()]), bar.get_gid()
            oracle = bar.get_gid() in ("gail", "gaifo-state")
            assert (bar.get_hatch() == ORACLE_HATCH) == oracle
    gail = [b for b in bars(cheetah) if b.get_gid() == "gail"]
    assert len(gail) == 2 and gail[0].get_facecolor() == to_rgba("tab:purple")


def test_one_shared_legend_names_each_method_once(table):
    fig = plot_score_by_demos(table)
    assert all(ax.get_legend() is None for ax in fig.axes)
    (legend,) = fig.legends
    labels = [t.get_text() for t in legend.get_texts()]
    assert len(labels) == len(set(labels)) == len(METHODS) + 2  # + survival + expert
    assert SURVIVAL_LABEL in labels and "GAIL (oracle: s, a)" in labels


def test_survival_level_is_drawn_where_the_table_has_it(table):
    fig = plot_score_by_demos(table)
    hopper, cheetah = fig.axes[:2]
    (line,) = [ln for ln in hopper.lines if ln.get_gid() == "survival-level"]
    assert np.allclose(line.get_ydata(), 0.29)
    assert not [ln for ln in cheetah.lines if ln.get_gid() == "survival-level"]


def test_the_learners_ceiling_is_drawn_where_the_task_reward_control_ran(tmp_path, table):
    from ifo_kit.plotting import CEILING_LABEL

    assert not [ln for ax in plot_score_by_demos(table).axes for ln in ax.lines
                if ln.get_gid() == "task-reward-ceiling"]
    rows = ([run(HOPPER, "proprio", 10, seed, 0.5) for seed in range(3)]
            + [run(HOPPER, "proprio", 10, seed, v, control="task-reward")
               for seed, v in enumerate((0.8, 0.9))]
            + [run(CHEETAH, "proprio", 10, 0, 0.3)]
            # another budget's ceiling is not this panel's
            + [run(CHEETAH, "proprio", 10, 0, 0.7, control="task-reward", steps=100_000)])
    fig = plot_score_by_demos(make_table(tmp_path / "ceiling", rows))
    hopper, cheetah = fig.axes[:2]
    (line,) = [ln for ln in hopper.lines if ln.get_gid() == "task-reward-ceiling"]
    assert np.allclose(line.get_ydata(), 0.85)
    assert not [ln for ln in cheetah.lines if ln.get_gid() == "task-reward-ceiling"]
    assert CEILING_LABEL in [t.get_text() for t in fig.legends[0].get_texts()]
    assert {b.get_gid() for b in bars(hopper)} == {"proprio"}   # the control is no bar


def test_all_six_domains_get_a_panel(table):
    fig = plot_score_by_demos(table, domains=PAPER_DOMAINS)
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert len(titles) == 6 and titles[3] == "Hopper-v5 (300k steps)"
    empty = fig.axes[0]  # MountainCar: no runs in this table
    assert not bars(empty) and "no runs" in [t.get_text() for t in empty.texts]


def test_learning_speed_uses_the_fixed_colours_and_shows_the_control(table):
    fig = plot_learning_speed(table, HOPPER, ("proprio", "gaifo"))
    ax = fig.axes[0]
    lines = {ln.get_label(): ln for ln in ax.lines}
    assert to_rgba(lines["proprio (paper) (3 runs)"].get_color()) == to_rgba("tab:blue")
    assert to_rgba(lines["GAIfO (3 runs)"].get_color()) == to_rgba("tab:orange")
    (control,) = [ln for ln in ax.lines if ln.get_gid() == "survival-level"]
    assert np.allclose(control.get_ydata(), 0.29)  # each control curve sits at 0.29


def test_learning_speed_never_pools_demo_counts(tmp_path):
    """The method at 1 and 10 demos, GAIfO at 10 only: the figure draws the 10-demo
    runs of each, the count both ran, unless told another."""
    ip = "InvertedPendulum-v5"
    rows = [run(ip, "proprio", n, seed, 1.0, reach=reach) for n, reach in ((1, 2), (10, 6))
            for seed in range(3)]
    rows += [run(ip, "gaifo", 10, seed, 1.0, reach=4) for seed in range(3)]
    table = make_table(tmp_path, rows)
    ax = plot_learning_speed(table, ip, ("proprio", "gaifo")).axes[0]
    lines = {ln.get_label(): ln for ln in ax.lines}
    assert set(lines) >= {"proprio (paper) (3 runs)", "GAIfO (3 runs)"}
    proprio = lines["proprio (paper) (3 runs)"]
    assert proprio.get_ydata()[4] == pytest.approx(0.2)       # the 10-demo runs jump at 6
    assert ax.get_title().endswith("10 demos)")
    ax = plot_learning_speed(table, ip, ("proprio",), n_demos=1).axes[0]
    (proprio,) = [ln for ln in ax.lines if ln.get_label().startswith("proprio")]
    assert proprio.get_ydata()[1] == pytest.approx(1.0) and ax.get_title().endswith("1 demo)")


def test_aggregate_figure_shows_runs_per_stratum(table, capsys):
    fig, result = plot_aggregate(table, methods=("proprio", "gail", "gaifo-state"),
                                 n_resamples=100)
    assert result.domains == (HOPPER, CHEETAH) and result.runs_per_stratum == 3
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert texts == ["n = 3 runs x 2 domains"] * 3
    assert "3 runs per domain" in fig.axes[0].get_title()
    # HalfCheetah has no control runs here, so no survival level is drawn
    assert result.survival is None
    assert not [ln for ln in fig.axes[0].lines if ln.get_gid() == "survival-level"]
    plt.close(fig)
    hopper = table[table["env_id"] == HOPPER]
    fig, result = plot_aggregate(hopper, methods=("proprio", "gail"), n_resamples=100)
    (level,) = [ln for ln in fig.axes[0].lines if ln.get_gid() == "survival-level"]
    assert np.allclose(level.get_xdata(), 0.29) and result.survival[0] == pytest.approx(0.29)
    plt.close(fig)
    with pytest.raises(ValueError, match="fewer than 3 runs"):
        plot_aggregate(table.iloc[[0, 3, 6]], methods=("proprio",), n_resamples=10)


def test_learning_curve_lines_bands_and_colours():
    x = np.arange(5)
    ax = learning_curve(x, {"gaifo": np.linspace(0, 1, 5), "mine": np.ones(3)}, "epoch",
                        "loss", title="t", stderr={"gaifo": np.full(5, 0.1)},
                        colors={"mine": "black"})
    gaifo, mine = ax.lines
    assert to_rgba(gaifo.get_color()) == to_rgba(METHOD_COLORS["gaifo"])
    assert to_rgba(mine.get_color()) == to_rgba("black") and len(mine.get_xdata()) == 3
    (band,) = ax.collections  # one shaded band, for the curve that has a stderr
    vertices = band.get_paths()[0].vertices
    assert (vertices[:, 1].min(), vertices[:, 1].max()) == pytest.approx((-0.1, 1.1))
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["gaifo", "mine"]
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_title()) == ("epoch", "loss", "t")


def test_viewpoint_and_discriminator_figures_draw_every_condition():
    import matplotlib.pyplot as plt
    import pandas as pd

    from ifo_kit.plotting import (plot_discriminator_curves, plot_viewpoint_scores,
                                  plot_viewpoint_study)

    remedies = ("none", "view_augment")
    study = pd.DataFrame([{"view": v, "remedy": r, "seed": s, "called_expert": 0.5,
                           "reward_margin": 1.0 + s} for v in ("matched", "all")
                          for r in remedies for s in (0, 1)])
    fig = plot_viewpoint_study(study)
    bars = {p.get_gid() for ax in fig.axes for p in ax.patches}
    assert bars == {f"{c}-{r}" for c in ("reward_margin", "called_expert") for r in remedies}
    heights = [p.get_height() for p in fig.axes[0].patches]
    assert heights == [1.5] * 4  # mean over the two seeds
    plt.close(fig)
    scores = pd.DataFrame({"arm": ["matched", "matched", "moved"],
                           "normalized_score": [0.4, 0.6, 0.3]})
    fig = plot_viewpoint_scores(scores, survival=0.29)
    ax = fig.axes[0]
    assert [p.get_height() for p in ax.patches] == pytest.approx([0.5, 0.3])
    assert any(line.get_ydata()[0] == 0.29 for line in ax.lines if line.get_linestyle() == ":")
    plt.close(fig)
    curves = pd.DataFrame([{"variant": v, "seed": 0, "env_steps": 2048 * i, "iteration": i,
                            "acc_imitator": 0.9, "reward_std": 0.1} for v in ("", "gp")
                           for i in range(1, 5)])
    fig = plot_discriminator_curves(curves, {"default": "", "GP": "gp", "absent": "x"})
    assert {line.get_gid() for line in fig.axes[1].lines} == {"reward_std-", "reward_std-gp"}
    plt.close(fig)
    # two seeds whose D updates land a few env steps apart (off-policy runs): one point per
    # update, the seeds' mean, at their mean env steps
    offset = pd.DataFrame([{"variant": "", "seed": s, "env_steps": 1000 * i + 10 * s,
                            "iteration": i, "acc_imitator": 0.6 + 0.2 * s, "reward_std": 1.0}
                           for s in (0, 1) for i in range(1, 5)])
    fig = plot_discriminator_curves(offset, {"default": ""}, window=1)
    line = next(l for l in fig.axes[0].lines if l.get_gid() == "acc_imitator-")
    assert list(line.get_xdata()) == [1005, 2005, 3005, 4005]
    assert list(line.get_ydata()) == pytest.approx([0.7] * 4)
    plt.close(fig)
    two_domains = pd.concat([curves.assign(env_id="Hopper-v5"),
                             curves.assign(env_id="HalfCheetah-v5")])
    with pytest.raises(ValueError, match="one domain"):
        plot_discriminator_curves(two_domains, {"default": ""})


def test_score_against_d_statistics_draws_each_arm_and_names_the_correlation():
    import matplotlib.pyplot as plt
    import pandas as pd

    from ifo_kit.plotting import plot_score_against_d_statistics

    runs = pd.DataFrame({"variant": ["", "", "", "gp", "gp", "other"], "seed": [0, 1, 2, 0, 1, 0],
                         "normalized_score": [0.1, 0.2, 0.3, 0.4, 0.5, 0.9],
                         "acc_imitator": [0.9, 0.8, 0.7, 0.6, 0.5, 0.1],
                         "reward_std": [0.1, 0.2, 0.3, 0.4, 0.5, 0.0]})
    fig = plot_score_against_d_statistics(runs, {"default": "", "GP": "gp"}, n_permutations=200)
    left, right = fig.axes
    assert {c.get_gid() for c in left.collections} == {"acc_imitator-", "acc_imitator-gp"}
    assert sum(len(c.get_offsets()) for c in right.collections) == 5  # "other" is not drawn
    assert "5 runs" in left.get_title() and "rho -1.00" in left.get_title()
    assert "rho +1.00" in right.get_title()
    plt.close(fig)


def test_seed_curves_draw_each_seed_its_final_score_control_and_target(tmp_path):
    rows = [run(HOPPER, "proprio", 10, seed, 0.5 + 0.1 * seed, steps=10_240, reach=4)
            for seed in range(3)]
    rows.append(run(HOPPER, "proprio", 10, 0, 0.9, steps=10_240, reach=1,
                    variant="random_shift=4"))             # a variant: not the method's
    rows.append(run(HOPPER, "proprio", 10, 0, 0.28, steps=10_240, reach=1,
                    control="constant-reward"))
    rows.append(run(CHEETAH, "proprio", 10, 0, 0.3, steps=10_240, reach=2))
    table = make_table(tmp_path, rows)
    fig = plot_seed_curves(table, [HOPPER, CHEETAH], steps=10_240)
    hopper, cheetah = fig.axes
    seeds = {ln.get_gid(): ln for ln in hopper.lines if (ln.get_gid() or "").startswith("seed")}
    assert sorted(seeds) == ["seed-0", "seed-1", "seed-2"]
    # each seed's curve jumps from 0.2 to its own score, never to the variant's 0.9
    assert [seeds[f"seed-{s}"].get_ydata()[-1] for s in range(3)] == pytest.approx([0.5, 0.6, 0.7])
    # the final score is a dot at the budget, one per seed
    dots = [ln for ln in hopper.lines if ln.get_marker() == "o"]
    assert sorted(float(d.get_ydata()[0]) for d in dots) == pytest.approx([0.5, 0.6, 0.7])
    assert all(float(d.get_xdata()[0]) == 10_240 for d in dots)
    (control,) = [ln for ln in hopper.lines if ln.get_gid() == "survival-level"]
    assert np.allclose(control.get_ydata(), 0.28)
    # the target is drawn only where the domain's target is set for this budget
    assert not [ln for ln in hopper.lines if ln.get_gid() == "target"]
    assert not [ln for ln in cheetah.lines if ln.get_gid() == "survival-level"]
    with pytest.raises(ValueError, match="no finished proprio run of Walker2d-v5"):
        plot_seed_curves(table, ["Walker2d-v5"], steps=10_240)


def test_seed_curves_draw_the_target_at_its_budget(tmp_path):
    table = make_table(tmp_path, [run(HOPPER, "proprio", 10, 0, 0.6, steps=1_000_000)])
    (ax,) = plot_seed_curves(table, [HOPPER]).axes
    (target,) = [ln for ln in ax.lines if ln.get_gid() == "target"]
    assert np.allclose(target.get_ydata(), 0.9)


def test_arm_curves_draw_every_seed_of_every_arm_at_its_own_budget(tmp_path):
    from ifo_kit.plotting import plot_arm_curves

    long = make_table(tmp_path / "ppo", [run(CHEETAH, "proprio", 10, seed, 0.2 + 0.1 * seed,
                                             steps=20_480, reach=5, last=20)
                                         for seed in range(3)])
    short = make_table(tmp_path / "sac", [run(CHEETAH, "proprio-sac", 10, seed, 0.4,
                                              steps=5_120, reach=2, last=5)
                                          for seed in range(2)])
    fig = plot_arm_curves({"PPO": long, "SAC": short}, survival=0.042, target=0.7,
                          log_steps=True)
    (ax,) = fig.axes
    lines = {ln.get_gid(): ln for ln in ax.lines if ln.get_gid()}
    assert {g for g in lines if "/seed-" in g} == {"PPO/seed-0", "PPO/seed-1", "PPO/seed-2",
                                                   "SAC/seed-0", "SAC/seed-1"}
    # each curve ends where its own run ended, at its own score
    assert lines["SAC/seed-1"].get_xdata()[-1] == 5 * 1024
    assert lines["PPO/seed-2"].get_xdata()[-1] == 20 * 1024
    assert lines["PPO/seed-2"].get_ydata()[-1] == pytest.approx(0.4)
    # the final scores are dots at each run's budget
    finals = [ln for ln in ax.lines if ln.get_marker() == "o"]
    assert sorted((float(d.get_xdata()[0]), round(float(d.get_ydata()[0]), 6))
                  for d in finals) == [(5_120, 0.4), (5_120, 0.4), (20_480, 0.2),
                                       (20_480, 0.3), (20_480, 0.4)]
    # one colour per arm
    assert lines["PPO/seed-0"].get_color() == lines["PPO/seed-2"].get_color()
    assert lines["PPO/seed-0"].get_color() != lines["SAC/seed-0"].get_color()
    assert np.allclose(lines["survival-level"].get_ydata(), 0.042)
    assert np.allclose(lines["target"].get_ydata(), 0.7)
    assert ax.get_xscale() == "log"
    with pytest.raises(ValueError, match="at least one arm"):
        plot_arm_curves({})
    with pytest.raises(ValueError, match="'SAC' has no rows"):
        plot_arm_curves({"SAC": short.iloc[:0]})


def test_show_video_embeds_the_frames_at_their_own_size_and_lets_the_browser_scale():
    import base64
    import io
    import re

    from PIL import Image

    from ifo_kit.plotting import show_video, video_gif

    frames = np.random.default_rng(0).integers(0, 255, (12, 64, 96), dtype=np.uint8)
    html = show_video(frames, fps=10, upscale=3, max_frames=8).data
    assert 'width="288"' in html and 'height="192"' in html and "pixelated" in html
    data = base64.b64decode(re.search(r"base64,([^\"]+)", html).group(1))
    gif = Image.open(io.BytesIO(data))
    assert gif.size == (96, 64) and gif.n_frames == 8   # native size, cut to max_frames
    # what the upscale would have cost inside the GIF (3.4x on these frames)
    assert len(video_gif(frames[:8], fps=10, upscale=3)) > 2 * len(data)
    with pytest.raises(ValueError, match="upscale must be an integer"):
        show_video(frames, upscale=1.5)


def test_seed_d_curves_give_each_seed_its_score_and_its_d_in_one_colour(tmp_path):
    import pandas as pd

    from ifo_kit.plotting import plot_seed_d_curves

    rows = make_table(tmp_path / "sac", [run(CHEETAH, "proprio-sac", 10, seed, 0.3 + 0.5 * seed,
                                             steps=5_120, reach=2, last=5)
                                         for seed in range(2)])
    # seed 1's D loses its grip as that seed nears the expert; seed 0's stays sure
    curves = pd.DataFrame([{"seed": s, "env_steps": 1000 * i, "acc_imitator": 1.0 - 0.1 * s * i,
                            "reward_std": 0.5} for s in (0, 1) for i in range(1, 6)])
    fig = plot_seed_d_curves(rows, curves, survival=0.04, target=0.7, window=1)
    assert len(fig.axes) == 3                       # score, D's accuracy, reward spread
    lines = {ln.get_gid(): ln for ax in fig.axes for ln in ax.lines if ln.get_gid()}
    assert {g for g in lines if g[-1].isdigit()} == {
        f"{c}-{s}" for c in ("score", "acc_imitator", "reward_std") for s in (0, 1)}
    assert lines["acc_imitator-1"].get_ydata() == pytest.approx([0.9, 0.8, 0.7, 0.6, 0.5])
    assert lines["acc_imitator-0"].get_ydata() == pytest.approx([1.0] * 5)
    assert lines["score-1"].get_ydata()[-1] == pytest.approx(0.8)
    for s in (0, 1):   # a seed keeps its colour across the three panels
        assert len({lines[f"{c}-{s}"].get_color()
                    for c in ("score", "acc_imitator", "reward_std")}) == 1
    assert lines["score-0"].get_color() != lines["score-1"].get_color()
    assert np.allclose(lines["survival-level"].get_ydata(), 0.04)
    assert np.allclose(lines["target"].get_ydata(), 0.7)
    smoothed = plot_seed_d_curves(rows, curves, window=5)   # a trailing mean over D updates
    (acc,) = [ln for ln in smoothed.axes[1].lines if ln.get_gid() == "acc_imitator-1"]
    assert acc.get_ydata()[-1] == pytest.approx(0.7)
    with pytest.raises(ValueError, match="seed 1 has no D curve"):
        plot_seed_d_curves(rows, curves[curves["seed"] == 0])
    with pytest.raises(ValueError, match="at least one run"):
        plot_seed_d_curves(rows.iloc[:0], curves)


def test_reward_over_training_draws_each_seed_and_refuses_a_reward_a_log_axis_cannot_show():
    import matplotlib.pyplot as plt
    import pandas as pd

    from ifo_kit.plotting import plot_reward_over_training

    summary = pd.DataFrame([{"run": f"r{s}", "seed": s, "env_steps": 1000 * i,
                             "learner_reward": 0.1 * i, "expert_reward": 2.0,
                             "expert_over_learner": 20.0 / i, "learner_score": 0.1 * i}
                            for s in (3, 1) for i in (2, 1, 3)])
    fig = plot_reward_over_training(summary, title="t")
    gids = {line.get_gid() for ax in fig.axes for line in ax.lines}
    assert gids >= {f"{kind}-{s}" for kind in ("learner", "expert", "ratio", "score")
                    for s in (1, 3)}
    ratio = next(l for l in fig.axes[1].lines if l.get_gid() == "ratio-1")
    assert list(ratio.get_xdata()) == [1000, 2000, 3000]          # in steps order
    assert list(ratio.get_ydata()) == pytest.approx([20.0, 10.0, 20.0 / 3])
    assert fig.axes[0].get_yscale() == "log" and fig._suptitle.get_text() == "t"
    plt.close(fig)
    with pytest.raises(ValueError, match="expert_minus_learner"):
        plot_reward_over_training(summary.assign(learner_reward=-0.5))
    with pytest.raises(ValueError, match="at least one point"):
        plot_reward_over_training(summary.iloc[:0])
