"""The comparison at the full budget: the tables behind the paper's Figures 3 and 4 where
the method is trained (``--profile full``), and the paper's claims read from them.

- ``FULL_GRID_TABLE``: the full-budget grid, one row per finished cell
  (``python -m ifo_kit compare --profile full``); the method's earlier full-budget runs
  (``FULL_BUDGET_TABLE``) count beside it.
- ``LEARNING_SPEED_TABLE``: Figure 4's runs on InvertedPendulum, the method and GAIfO with
  10 demos, 30k env steps with a learning-curve point every iteration. A run's first
  iterations do not depend on its budget, so these are the full-budget runs' first 59
  iterations, seen at every iteration instead of every ninth.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from ifo_kit.results.claims import (HELD, ClaimVerdict, budget_of, claim_beats_baselines,
                                    claim_learns_faster, claim_more_demos_help)
from ifo_kit.results.uncertainty import UNDECIDED
from ifo_kit.results.records import load_results
from ifo_kit.results.targets import FULL_BUDGET_TABLE

FULL_GRID_TABLE = Path(__file__).parent / "full_grid.csv"
LEARNING_SPEED_TABLE = Path(__file__).parent / "learning_speed.csv"

#: the domain and demo count of the paper's learning-speed figure
LEARNING_SPEED_ENV, LEARNING_SPEED_DEMOS = "InvertedPendulum-v5", 10
#: the complete grid: Figure 3's demo counts, Figure 4's seeds per method
FIGURE3_DEMOS, FIGURE4_SEEDS = (1, 10), 10


def full_budget_runs(*tables):
    """The rows of ``tables`` (default ``FULL_BUDGET_TABLE`` and ``FULL_GRID_TABLE``) at
    their domain's full budget (``claims.budget_of``); a run in two tables keeps its
    latest row. Controls and variants stay in: ``published_runs`` drops them where a
    claim must not see them."""
    table = load_results(*(tables or (FULL_BUDGET_TABLE, FULL_GRID_TABLE)))
    full = [budget_of(env_id, steps) == "full"
            for env_id, steps in zip(table["env_id"], table["steps"])]
    return table[full]


def learning_speed_runs(table=None):
    """Figure 4's runs: ``LEARNING_SPEED_TABLE`` (or ``table``), the paper's domain and
    demo count only, so a cell never pools demo counts."""
    table = load_results(LEARNING_SPEED_TABLE) if table is None else table
    return table[(table["env_id"] == LEARNING_SPEED_ENV)
                 & (table["n_demos"] == LEARNING_SPEED_DEMOS)]


def full_budget_claims(threshold: float = 0.95) -> dict[str, ClaimVerdict]:
    """The paper's three claims at the full budget, keyed as ``claims.paper_claims``:
    final scores from :func:`full_budget_runs`, learning speed (iterations to
    ``threshold``) from :func:`learning_speed_runs`. Until the grid is complete (every
    pair of Figure 3, ``FIGURE4_SEEDS`` seeds a method in Figure 4) a claim that would be
    held reads undecidable, since a cell still to land may be a loss."""
    from ifo_kit.domains import PAPER_DOMAINS
    from ifo_kit.methods import VIDEO_METHODS

    runs = full_budget_runs()
    beats = claim_beats_baselines(runs)
    faster = claim_learns_faster(learning_speed_runs(), LEARNING_SPEED_ENV, threshold)
    demos = claim_more_demos_help(runs)
    seeds = min((min(e.n_a, e.n_b) for e in faster.evidence), default=0)
    pairs = len(PAPER_DOMAINS) * (len(VIDEO_METHODS) - 1) * len(FIGURE3_DEMOS)
    return {beats.claim: _held_only_when_complete(beats, len(beats.cells), pairs,
                                                  "(domain, baseline, demos) pairs"),
            "proprio learns faster than GAIfO on InvertedPendulum": _held_only_when_complete(
                faster, seeds, FIGURE4_SEEDS, "seeds a method"),
            demos.claim: _held_only_when_complete(demos, len(demos.cells), len(PAPER_DOMAINS),
                                                  "domains")}


def _held_only_when_complete(verdict: ClaimVerdict, landed: int, planned: int,
                             unit: str) -> ClaimVerdict:
    """A claim "held" on part of its grid is undecidable: a cell still to land may be a
    loss. "did not hold" (a loss) stands."""
    rule = f"{verdict.rule}; held only once all {planned} {unit} have landed ({landed} so far)"
    if verdict.verdict == HELD and landed < planned:
        return replace(verdict, verdict=UNDECIDED, rule=rule)
    return replace(verdict, rule=rule)
