"""Every run is data: one tidy table of result records, and the statistics on top of it.

The package's modules, each with one job:

- ``records``: the table's rows (``COLUMNS``), appended atomically, and ``load_results``.
  The kit's own measured comparison ships beside them as ``results/comparison.csv``
  (``SHIPPED_TABLE``), the off-policy route's runs as ``results/proprio_sac.csv``
  (``PROPRIO_SAC_TABLE``).
- ``selection``: which rows count: ``stale_rows`` (made with a replaced expert),
  ``published_runs`` (the methods as published), ``survival_runs`` (the constant-reward
  control, whose score is a domain's survival level) and ``ceiling_runs`` (the
  task-reward control: the learner on the env's own reward, the budget's ceiling).
- ``uncertainty``: statistics over seeds (runs), never over evaluation episodes:
  ``mean_and_stderr``, Welch-t ``compare_means``, ``iqm`` and ``bootstrap_ci``, and
  ``rank_correlation`` (Spearman's rho across runs with its permutation p-value).
- ``claims``: ``paper_claims``, the paper's three claims, each "held", "did not hold" or
  "undecidable", with the effects, intervals and seed counts behind the verdict.
- ``per_domain``: ``comparison_table`` / ``comparison_markdown``: per (domain, budget,
  method, demos) the mean score and its standard error beside the survival level and the
  margin over it.
- ``aggregation``: ``aggregate``, the interquartile mean with stratified bootstrap
  intervals over the domains every compared method ran, refusing strata with fewer than
  ``MIN_SEEDS`` runs.
- ``curves``: ``curve_peaks``, the peak of each run's learning curve beside its final
  score (what a run gave back on the way), and ``peak_against_final`` for a curve whose
  kept policies were evaluated again. Whether a peak was luck is answered by
  evaluating the run's kept policies again (``ifo_kit.research.curve_policies``); those
  re-evaluations ship as ``results/curve_reevaluation.csv`` (the off-policy runs' as
  ``results/curve_reevaluation_sac.csv``).
- ``targets``: ``TARGETS``, the method's targets at the full budget (the median over three
  seeds), their verdicts, and ``full_budget_markdown`` of ``results/full_budget.csv``.

Everything public is importable from ``ifo_kit.results`` itself.
"""

from ifo_kit.results.aggregation import Aggregate, aggregate
from ifo_kit.results.claims import (HELD, HOLD_SHARE, NOT_HELD, OUTCOMES, ClaimVerdict,
                                    budget_of, claim_beats_baselines, claim_learns_faster,
                                    claim_more_demos_help, claims_by_budget, claims_table,
                                    paper_claims, verdict_of)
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
    # records
    "COLUMNS", "PROPRIO_SAC_TABLE", "RUN_KEY", "SHIPPED_TABLE", "STUDY_TABLE", "append_record",
    "append_rows", "camera_change", "curve_array", "curve_of", "load_results", "record_to_row",
    "variant_of",
    # selection
    "CEILING_CONTROL", "SURVIVAL_CONTROL", "SURVIVAL_POLICY_METHOD", "ceiling_runs",
    "published_runs", "shipped_expert",
    "stale_rows", "survival_runs",
    # uncertainty
    "CEILING_TOLERANCE", "CONFIDENCE", "LOSS", "MIN_SEEDS", "TIE", "UNDECIDED", "WIN", "Effect",
    "bootstrap_ci", "compare_means", "iqm", "mean_and_stderr", "rank_correlation",
    "t_quantile",
    # claims
    "HELD", "HOLD_SHARE", "NOT_HELD", "OUTCOMES", "ClaimVerdict", "budget_of",
    "claim_beats_baselines", "claim_learns_faster", "claim_more_demos_help",
    "claims_by_budget", "claims_table", "paper_claims", "verdict_of",
    # curves
    "PEAK_COLUMNS", "curve_peaks", "first_reached", "peak_against_final",
    # per domain
    "COMPARISON_COLUMNS", "comparison_markdown", "comparison_table",
    # aggregation
    "Aggregate", "aggregate",
    # targets
    "FULL_BUDGET_TABLE", "TARGET_SEEDS", "TARGETS", "Target", "full_budget_markdown",
    "median_verdict", "target_verdict",
]
