"""Every run is data: one tidy table of result records, and the statistics on top of it.

``records`` (the table's rows, ``load_results``; the shipped tables), ``selection`` (which
rows count: stale, published, survival and ceiling runs), ``uncertainty`` (statistics over
seeds), ``claims`` (the paper's three claims), ``per_domain`` (the comparison per domain),
``aggregation`` (IQM over domains), ``curves`` (learning-curve peaks) and ``targets`` (the
method's full-budget targets). Everything public is importable from here.
"""

from ifo_kit.results.aggregation import Aggregate, aggregate
from ifo_kit.results.claims import (HELD, HOLD_SHARE, NOT_HELD, OUTCOMES, ClaimVerdict,
                                    budget_of, claim_beats_baselines, claim_learns_faster,
                                    claim_more_demos_help, claims_by_budget, claims_table,
                                    decision_margin, paper_claims, verdict_of)
from ifo_kit.results.curves import PEAK_COLUMNS, curve_peaks, first_reached, peak_against_final
from ifo_kit.results.per_domain import (COMPARISON_COLUMNS, comparison_markdown,
                                        comparison_table)
from ifo_kit.results.records import (COLUMNS, PROPRIO_SAC_TABLE, RUN_KEY, SHIPPED_TABLE,
                                     STUDY_TABLE, append_record, append_rows, camera_change,
                                     curve_array, curve_of, load_results, record_to_row,
                                     variant_of)
from ifo_kit.results.selection import (CEILING_CONTROL, SURVIVAL_CONTROL,
                                       SURVIVAL_POLICY_METHOD, ceiling_runs, published_runs,
                                       shipped_expert, stale_rows, survival_runs)
from ifo_kit.results.targets import (FULL_BUDGET_TABLE, TARGET_SEEDS, TARGETS, Target,
                                     full_budget_markdown, median_verdict, target_verdict)
from ifo_kit.results.uncertainty import (CEILING_TOLERANCE, CONFIDENCE, LOSS, MIN_SEEDS,
                                         TIE, UNDECIDED, WIN, Effect, bootstrap_ci, compare_means,
                                         iqm, mean_and_stderr, rank_correlation, t_quantile)

__all__ = [
    "COLUMNS", "PROPRIO_SAC_TABLE", "RUN_KEY", "SHIPPED_TABLE", "STUDY_TABLE", "append_record",
    "append_rows", "camera_change", "curve_array", "curve_of", "load_results", "record_to_row",
    "variant_of", "CEILING_CONTROL", "SURVIVAL_CONTROL", "SURVIVAL_POLICY_METHOD", "ceiling_runs",
    "published_runs", "shipped_expert", "stale_rows", "survival_runs", "CEILING_TOLERANCE",
    "CONFIDENCE", "LOSS", "MIN_SEEDS", "TIE", "UNDECIDED", "WIN", "Effect", "bootstrap_ci",
    "compare_means", "iqm", "mean_and_stderr", "rank_correlation", "t_quantile", "HELD",
    "HOLD_SHARE", "NOT_HELD", "OUTCOMES", "ClaimVerdict", "budget_of", "claim_beats_baselines",
    "claim_learns_faster", "claim_more_demos_help", "claims_by_budget", "claims_table",
    "decision_margin", "paper_claims", "verdict_of", "PEAK_COLUMNS", "curve_peaks",
    "first_reached", "peak_against_final", "COMPARISON_COLUMNS", "comparison_markdown",
    "comparison_table",
    "Aggregate", "aggregate", "FULL_BUDGET_TABLE", "TARGET_SEEDS", "TARGETS", "Target",
    "full_budget_markdown", "median_verdict", "target_verdict"
]
