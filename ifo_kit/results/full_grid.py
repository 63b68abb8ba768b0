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

from ifo_kit.results.claims import (ClaimVerdict, budget_of, claim_beats_baselines,
                                    claim_learns_faster, claim_more_demos_help, verdict_of)
from ifo_kit.results.uncertainty import UNDECIDED
from ifo_kit.results.records import load_results
from ifo_kit.results.targets import FULL_BUDGET_TABLE

FULL_GRID_TABLE = Path(__file__).parent / "full_grid.csv"
LEARNING_SPEED_TABLE = Path(__file__).parent / "learning_speed.csv"

#: the domain and demo count of the paper's learning-speed figure
LEARNING_SPEED_ENV, LEARNING_SPEED_DEMOS = "InvertedPendulum-v5", 10
#: the complete grid: Figure 3's demo counts, Figure 4's seeds per method
FIGURE3_DEMOS, FIGURE4_SEEDS = (1, 10), 10
#: the seeds of a Figure-3 bar, and of one whose comparison is undecidable at that many
#: a side where the grid adds seeds 3-4 (:func:`planned_seeds`)
BAR_SEEDS, EXTENDED_SEEDS = 3, 5
LOCOMOTION = ("Hopper-v5", "Walker2d-v5", "HalfCheetah-v5")


def full_budget_runs(*tables):
    """The rows of ``tables`` (default ``FULL_BUDGET_TABLE`` and ``FULL_GRID_TABLE``) at
    their domain's full budget (``claims.budget_of``); a run in two tables keeps its
    latest row. Controls and variants stay in: ``published_runs`` drops them where a
    claim must not see them."""
    table = load_results(*(tables or (FULL_BUDGET_TABLE, FULL_GRID_TABLE)))
    full = [budget_of(env_id, steps) == "full"
            for env_id, steps in zip(table["env_id"], table["steps"])]
    return table[full]


def figure3_rows(runs=None):
    """The full-budget rows that count in Figure 3: published runs of the comparison
    methods and the constant-reward control's, of ``runs`` (default
    :func:`full_budget_runs`)."""
    import pandas as pd

    from ifo_kit.methods import COMPARISON_METHODS
    from ifo_kit.results.selection import published_runs, survival_runs

    runs = full_budget_runs() if runs is None else runs
    methods = published_runs(runs)
    return pd.concat([methods[methods["method"].isin(COMPARISON_METHODS)],
                      survival_runs(runs)], ignore_index=True)


def cell_key(run) -> tuple:
    """(env_id, method, n_demos, seed, control) of a grid cell or a results row: what
    Figure 3 counts a run of (its budget is the domain's full one). No control, whether
    ``None``, NaN or "", is ""."""
    control = run.control
    control = "" if control is None or control != control else str(control)
    return (run.env_id, run.method, int(run.n_demos), int(run.seed), control)


def learning_speed_runs(table=None):
    """Figure 4's runs: ``LEARNING_SPEED_TABLE`` (or ``table``), the paper's domain and
    demo count only, so a cell never pools demo counts."""
    table = load_results(LEARNING_SPEED_TABLE) if table is None else table
    return table[(table["env_id"] == LEARNING_SPEED_ENV)
                 & (table["n_demos"] == LEARNING_SPEED_DEMOS)]


def planned_seeds(env_id: str, method: str, demos_undecided=()) -> int:
    """The seeds the grid gives a Figure-3 bar of ``method`` on ``env_id`` (either demo
    count) whose comparison is undecidable at ``BAR_SEEDS`` a side: ``EXTENDED_SEEDS``
    for the method and GAIfO on ``LOCOMOTION`` domains, and for the method on a domain
    in ``demos_undecided`` (its "more demos" cell undecidable); else ``BAR_SEEDS``."""
    if method in ("proprio", "gaifo") and env_id in LOCOMOTION:
        return EXTENDED_SEEDS
    if method == "proprio" and env_id in set(demos_undecided):
        return EXTENDED_SEEDS
    return BAR_SEEDS


def _demos_undecided(demos: ClaimVerdict) -> set[str]:
    """The domains whose "more demos" cell is undecidable in ``demos``."""
    return {c["env_id"] for e, c in zip(demos.evidence, demos.cells) if e.outcome == UNDECIDED}


def demos_undecided_domains(runs=None) -> set[str]:
    """The domains whose "more demos" cell is undecidable at the full budget, in
    :func:`full_budget_runs` (or ``runs``): where :func:`planned_seeds` gives the
    method's bars ``EXTENDED_SEEDS``."""
    runs = full_budget_runs() if runs is None else runs
    return _demos_undecided(claim_more_demos_help(runs))


def seeds_to_add(runs=None) -> list[dict]:
    """The bars of Figure 3 that a comparison undecidable at ``BAR_SEEDS`` or more seeds
    a side gives more seeds (:func:`planned_seeds`) than they have: what the grid runs
    beyond seeds 0-2. Reads :func:`full_budget_runs` (or ``runs``).

    Returns:
        one dict per bar, in the paper's domain order: ``env_id``, ``method``,
        ``n_demos``, ``seeds`` (landed), ``planned`` and ``because`` (the labels of its
        undecidable comparisons).
    """
    from ifo_kit.domains import PAPER_DOMAINS

    runs = full_budget_runs() if runs is None else runs
    beats, demos = claim_beats_baselines(runs), claim_more_demos_help(runs)
    undecided = _demos_undecided(demos)
    pairs = [(e, [("proprio", c["n_demos"], e.n_a), (c["baseline"], c["n_demos"], e.n_b)],
              c["env_id"]) for e, c in zip(beats.evidence, beats.cells)]
    pairs += [(e, [("proprio", c["n_demos"], e.n_a), ("proprio", c["fewer_demos"], e.n_b)],
               c["env_id"]) for e, c in zip(demos.evidence, demos.cells)]
    bars: dict[tuple, dict] = {}
    for effect, sides, env_id in pairs:
        if effect.outcome != UNDECIDED or min(effect.n_a, effect.n_b) < BAR_SEEDS:
            continue
        for method, n_demos, seeds in sides:
            planned = planned_seeds(env_id, method, undecided)
            if seeds < planned:
                bar = bars.setdefault((env_id, method, n_demos), {
                    "env_id": env_id, "method": method, "n_demos": int(n_demos),
                    "seeds": int(seeds), "planned": planned, "because": []})
                bar["because"].append(effect.label)
    rank = {env: k for k, env in enumerate(PAPER_DOMAINS)}
    return sorted(bars.values(), key=lambda b: (rank.get(b["env_id"], len(rank)),
                                                b["method"], b["n_demos"]))


def settled_baseline_bars(runs=None) -> set[tuple[str, str, int]]:
    """The baselines' Figure-3 bars that :func:`seeds_to_add` can never ask more seeds
    of, as ``(env_id, method, n_demos)``, from :func:`full_budget_runs` (or ``runs``).

    A baseline's bar is in one comparison, the method's bar beside it on its domain and
    demo count. It is settled once that pair is decided (not undecidable) with at least
    ``BAR_SEEDS`` a side and the method's bar holds ``EXTENDED_SEEDS``, the most the grid
    plans for a bar: then neither side gains a seed, so the outcome cannot change."""
    runs = full_budget_runs() if runs is None else runs
    beats = claim_beats_baselines(runs)
    return {(c["env_id"], c["baseline"], int(c["n_demos"]))
            for e, c in zip(beats.evidence, beats.cells)
            if e.outcome != UNDECIDED and e.n_b >= BAR_SEEDS and e.n_a >= EXTENDED_SEEDS}


def full_budget_claims(threshold: float = 0.95, runs=None,
                       speed_runs=None) -> dict[str, ClaimVerdict]:
    """The paper's three claims at the full budget, keyed as ``claims.paper_claims``:
    final scores from :func:`full_budget_runs` (or ``runs``), learning speed (iterations
    to ``threshold``) from :func:`learning_speed_runs` (or ``speed_runs``).

    Read against the grid's plan (every pair of Figure 3 on ``PAPER_DOMAINS`` at
    ``FIGURE3_DEMOS``; Figure 4's one cell at ``FIGURE4_SEEDS`` seeds a method): a pair
    still to land may be a win or a loss, so a claim is held only once every planned
    pair has landed; an undecidable pair whose bars have their :func:`planned_seeds`
    is final and counts as not won, so a claim can fail to hold without a loss."""
    from ifo_kit.domains import PAPER_DOMAINS
    from ifo_kit.methods import VIDEO_METHODS

    runs = full_budget_runs() if runs is None else runs
    speed_runs = learning_speed_runs() if speed_runs is None else speed_runs
    beats = claim_beats_baselines(runs)
    faster = claim_learns_faster(speed_runs, LEARNING_SPEED_ENV, threshold)
    demos = claim_more_demos_help(runs)

    undecided = _demos_undecided(demos)

    def bars_complete(env_id, a, b):
        return lambda e: (e.n_a >= planned_seeds(env_id, a, undecided)
                          and e.n_b >= planned_seeds(env_id, b, undecided))

    planned_pairs = {(env, baseline, n) for env in PAPER_DOMAINS
                     for baseline in VIDEO_METHODS[1:] for n in FIGURE3_DEMOS}
    landed = {(c["env_id"], c["baseline"], c["n_demos"]) for c in beats.cells}
    pending = len(planned_pairs - landed)
    beats = _read_against_plan(
        beats, [bars_complete(c["env_id"], "proprio", c["baseline"]) for c in beats.cells],
        pending, f"held only once all {len(planned_pairs)} (domain, baseline, demos) pairs "
        f"have landed ({len(planned_pairs) - pending} so far)")
    seeds = min((min(e.n_a, e.n_b) for e in faster.evidence), default=0)
    faster = _read_against_plan(
        faster, [lambda e: min(e.n_a, e.n_b) >= FIGURE4_SEEDS] * len(faster.cells),
        max(0, 1 - len(faster.cells)),
        f"its cell is final at {FIGURE4_SEEDS} seeds a method ({seeds} so far)")
    pending = len(set(PAPER_DOMAINS) - {c["env_id"] for c in demos.cells})
    demos = _read_against_plan(
        demos, [bars_complete(c["env_id"], "proprio", "proprio") for c in demos.cells],
        pending, f"held only once all {len(PAPER_DOMAINS)} domains have landed "
        f"({len(PAPER_DOMAINS) - pending} so far)")
    return {beats.claim: beats,
            "proprio learns faster than GAIfO on InvertedPendulum": faster,
            demos.claim: demos}


def _read_against_plan(verdict: ClaimVerdict, complete, pending: int,
                       plan: str) -> ClaimVerdict:
    """``verdict`` read with ``pending`` planned pairs still to land and ``complete`` (one
    test per effect: do its bars have their planned seeds?) marking the undecidable
    pairs that are final; ``plan`` (how much has landed, in words) joins the rule."""
    evidence = tuple(replace(e, final=e.outcome == UNDECIDED and test(e))
                     for e, test in zip(verdict.evidence, complete))
    rule = (f"{verdict.rule}; {plan}; an undecidable pair whose bars have every seed the "
            "grid gives them is final and counts as not won")
    return replace(verdict, verdict=verdict_of(evidence, pending), evidence=evidence,
                   rule=rule, pending=pending)
