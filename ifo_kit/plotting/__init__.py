"""Plots people would rather look at than read: frame grids, inline video, curves, and the
paper's figures drawn from a results table. Every figure colours a method the same way
(``METHOD_COLORS``), hatches the oracles (they read privileged data), and draws the
survival level (the constant-reward control's score) where the table has it.

One module per kind of figure, every name importable from here: ``media`` (frames, GIFs,
inline video), ``style`` (colours, labels, levels, panel grids), ``curves`` (learning
curves, seeds and arms over env steps), ``comparison`` (the paper's figures),
``discriminator`` (what D did during training), ``viewpoint`` (the viewpoint study),
``lessons`` (the appendices' per-arm panels) and ``inline`` (notebook figures as palette
PNGs).
"""

from ifo_kit.plotting.comparison import (  # noqa: F401
    plot_aggregate, plot_learning_speed, plot_score_by_demos)
from ifo_kit.plotting.curves import learning_curve, plot_arm_curves, plot_seed_curves  # noqa: F401
from ifo_kit.plotting.discriminator import (  # noqa: F401
    plot_discriminator_curves, plot_reward_over_training, plot_score_against_d_statistics,
    plot_seed_d_curves)
from ifo_kit.plotting.inline import compact_inline_figures, palette_png  # noqa: F401
from ifo_kit.plotting.media import frame_grid, show_video, video_gif  # noqa: F401
from ifo_kit.plotting.style import (  # noqa: F401
    CEILING_LABEL, CEILING_STYLE, EXPERT_STYLE, METHOD_COLORS, METHOD_LABELS, ORACLE_HATCH,
    SURVIVAL_LABEL, SURVIVAL_STYLE, TARGET_STYLE, method_color)
from ifo_kit.plotting.viewpoint import (  # noqa: F401
    REMEDY_COLORS, plot_viewpoint_scores, plot_viewpoint_study)
