"""Plots people would rather look at than read: frame grids, inline video, curves, and the
paper's figures drawn from a results table.

Every figure of the comparison colours a method the same way (``METHOD_COLORS``), hatches
the oracles (they read privileged data), draws the survival level (the constant-reward
control's score) where the table has it, and carries one legend for the whole figure.

One module per kind of figure, every name importable from here:

- ``media``: frame grids, GIFs, video shown inline;
- ``style``: the colours, labels and line styles every figure shares;
- ``curves``: learning curves, seeds and arms over env steps, a curve re-evaluated;
- ``comparison``: the paper's figures (score by demos, learning speed, aggregate);
- ``discriminator``: D's accuracy and the reward's spread during training, and what the
  D kept at each curve point paid the expert and the learner;
- ``viewpoint``: the viewpoint study;
- ``inline``: figures shown in a notebook as palette PNGs (a third of the bytes).
"""

from ifo_kit.plotting.comparison import plot_aggregate, plot_learning_speed, plot_score_by_demos
from ifo_kit.plotting.curves import (learning_curve, plot_arm_curves, plot_curve_reevaluation,
                                     plot_seed_curves)
from ifo_kit.plotting.discriminator import (plot_discriminator_curves,
                                            plot_reward_over_training,
                                            plot_score_against_d_statistics,
                                            plot_seed_d_curves)
from ifo_kit.plotting.inline import compact_inline_figures, palette_png
from ifo_kit.plotting.media import frame_grid, show_video, video_gif
from ifo_kit.plotting.style import (CEILING_LABEL, CEILING_STYLE, EXPERT_STYLE, METHOD_COLORS,
                                    METHOD_LABELS, ORACLE_HATCH, SURVIVAL_LABEL,
                                    SURVIVAL_STYLE, TARGET_STYLE, method_color)
from ifo_kit.plotting.viewpoint import (REMEDY_COLORS, plot_viewpoint_scores,
                                        plot_viewpoint_study)

__all__ = [
    "CEILING_LABEL", "CEILING_STYLE", "EXPERT_STYLE", "METHOD_COLORS", "METHOD_LABELS",
    "ORACLE_HATCH", "REMEDY_COLORS", "SURVIVAL_LABEL", "SURVIVAL_STYLE", "TARGET_STYLE",
    "compact_inline_figures", "frame_grid", "learning_curve", "method_color", "palette_png",
    "plot_aggregate", "plot_arm_curves", "plot_curve_reevaluation",
    "plot_discriminator_curves", "plot_learning_speed", "plot_reward_over_training",
    "plot_score_against_d_statistics",
    "plot_score_by_demos", "plot_seed_curves", "plot_seed_d_curves",
    "plot_viewpoint_scores", "plot_viewpoint_study", "show_video", "video_gif",
]
