"""The paper's three claims, each "held", "did not hold" or "undecidable" on a table.

1. proprio beats the video-only baselines (GAIfO, BCO, TCN);
2. proprio learns faster than GAIfO on InvertedPendulum (the paper's Figure 4);
3. more demonstration videos help.

A claim rests on ``Effect``s (Welch-t intervals over seeds), one per compared pair: a
strict win, a strict loss, a tie at the ceiling (both sides imitate the expert fully:
the domain cannot tell them apart) or undecidable. The rule matches the paper's wording,
"outperforms the baselines in almost all cases": a claim holds when it wins in at least
``HOLD_SHARE`` of the pairs that are not ties at the ceiling and loses in none.

A claim is read at one budget at a time (:func:`claims_by_budget`): the lesson budget,
where the method has not learned yet on the locomotion domains, and the full budget can
disagree, and that difference is itself a result. No comparison pools runs of different
demo counts or budgets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ifo_kit.results.curves import first_reached
from ifo_kit.results.records import curve_of
from ifo_kit.results.selection import published_runs
from ifo_kit.results.uncertainty import LOSS, TIE, UNDECIDED, WIN, Effect, compare_means

HELD, NOT_HELD = "held", "did not hold"
#: the paper says "outperforms the baselines in almost all cases": the share of compared
#: pairs (ties at the ceiling left out) that must be strict wins for a claim to hold
HOLD_SHARE = 0.8
#: every outcome a compared pair can have
OUTCOMES = (WIN, LOSS, TIE, UNDECIDED)


@dataclass(frozen=True)
class ClaimVerdict:
    """A claim tested on a results table.

    Attributes:
        claim: the claim in words.
        verdict: ``"held"``, ``"did not hold"`` or ``"undecidable"``.
        evidence: the comparisons it rests on, one ``Effect`` each.
        rule: how the evidence was turned into the verdict.
        cells: one dict per ``evidence`` entry naming what was compared (``env_id``,
            ``steps``, ``n_demos`` and ``baseline`` or ``fewer_demos``).

    Unpacks as ``(verdict, summary)``, so
    ``for claim, (verdict, summary) in paper_claims(table).items(): print(...)`` works.
    """

    claim: str
    verdict: str
    evidence: tuple[Effect, ...]
    rule: str
    cells: tuple[dict, ...] = ()

    @property
    def counts(self) -> dict[str, int]:
        """Number of compared pairs per outcome (keys: :data:`OUTCOMES`)."""
        return {o: sum(e.outcome == o for e in self.evidence) for o in OUTCOMES}

    @property
    def summary(self) -> str:
        """The rule, the outcome counts and one line per comparison."""
        counts = ", ".join(f"{n} {o}" for o, n in self.counts.items())
        lines = [f"{self.rule}; {counts}" if self.evidence else f"{self.rule}; no comparable runs"]
        return "\n".join(lines + [f"  {e.describe()}" for e in self.evidence])

    def __iter__(self):
        return iter((self.verdict, self.summary))


def verdict_of(effects) -> str:
    """Turn per-pair outcomes into a verdict on a claim.

    Ties at the ceiling are left out; of the N pairs left, ``held`` when the wins reach
    ``HOLD_SHARE * N`` and no pair is a loss; ``did not hold`` when a pair is a loss, or
    when even counting every undecidable pair as a win could not reach the share;
    ``undecidable`` otherwise, and when no pair is left.
    """
    outcomes = [e.outcome for e in effects if e.outcome != TIE]
    if not outcomes:
        return UNDECIDED
    needed = HOLD_SHARE * len(outcomes)
    wins, undecided = outcomes.count(WIN), outcomes.count(UNDECIDED)
    if LOSS in outcomes or wins + undecided < needed:
        return NOT_HELD
    if wins >= needed:
        return HELD
    return UNDECIDED


RULE = (f"held if proprio wins in >= {HOLD_SHARE:.0%} of the pairs that are not ties at "
        "the ceiling and loses in none")


def _scores_by_cell(table, method: str) -> dict:
    """{(env_id, steps, n_demos): per-seed normalised scores} of one method."""
    rows = table[table["method"] == method]
    return {key: cell["normalized_score"].to_numpy(dtype=float)
            for key, cell in rows.groupby(["env_id", "steps", "n_demos"])}


def claim_beats_baselines(table) -> ClaimVerdict:
    """Claim 1: proprio's final score is above each video-only baseline's (GAIfO, BCO, TCN),
    compared in every (domain, budget, demos) cell where both ran. Oracles (GAIL,
    GAIfO-state) are not the paper's baselines: they read privileged data. A win must be
    strict beyond the uncertainty; cells where both imitate the expert fully (normalised
    score 1.0) are ties at the ceiling."""
    from ifo_kit.methods import VIDEO_METHODS

    table = published_runs(table)
    proprio = _scores_by_cell(table, "proprio")
    effects, cells = [], []
    for baseline in VIDEO_METHODS[1:]:
        for key, scores in sorted(_scores_by_cell(table, baseline).items()):
            if key in proprio:
                env_id, steps, n = key
                effects.append(compare_means(
                    proprio[key], scores, f"{env_id}, {steps} steps, {n} demos: proprio - "
                    f"{baseline}", ceiling=1.0))
                cells.append({"env_id": env_id, "steps": int(steps), "n_demos": int(n),
                              "baseline": baseline})
    return ClaimVerdict("proprio beats the baselines", verdict_of(effects), tuple(effects),
                        RULE.replace("the pairs", "the (cell, baseline) pairs"), tuple(cells))


def claim_learns_faster(table, env_id: str = "InvertedPendulum-v5",
                        threshold: float = 0.95) -> ClaimVerdict:
    """Claim 2: proprio reaches ``threshold`` (normalised return of the evaluation during
    training) in fewer iterations than GAIfO on ``env_id`` (the paper's Figure 4 domain),
    compared in each (budget, demos) cell where both methods ran, never pooled over cells.

    effect = mean(GAIfO's iterations) - mean(proprio's): positive means proprio is faster.
    A run that never reaches the threshold counts its last iteration (a lower bound), and
    a verdict never rests on such a bound in its own favour: a censored proprio run rules
    out a win, a censored GAIfO run rules out a loss.
    """
    table = published_runs(table)
    rows = table[table["env_id"] == env_id]
    claim = f"proprio learns faster than GAIfO on {env_id}"
    rule = (f"iterations to {threshold:g}, per (budget, demos) cell: "
            + RULE.replace("the pairs", "the cells"))
    effects, cells = [], []
    for (steps, n_demos), cell in rows.groupby(["steps", "n_demos"]):
        if not {"proprio", "gaifo"} <= set(cell["method"]):
            continue
        reach = {method: [first_reached(curve_of(row), threshold, unit="iteration")
                          for _, row in cell[cell["method"] == method].iterrows()]
                 for method in ("proprio", "gaifo")}
        iterations = {m: [math.nan if i is None else float(i) for i, _ in reach[m]]
                      for m in reach}   # a run without a curve: NaN
        effect = compare_means(iterations["gaifo"], iterations["proprio"],
                               f"{env_id}, {steps} steps, {n_demos} demos: iterations to "
                               f"{threshold:g}, GAIfO - proprio")
        censored = {m: sum(not ok for _, ok in reach[m]) for m in reach}
        favoured = {WIN: "proprio", LOSS: "gaifo"}.get(effect.outcome)
        if favoured and censored[favoured]:
            effect = replace(effect, outcome=UNDECIDED, reason=f"{censored[favoured]} "
                             f"{favoured} run(s) never reached {threshold:g}")
        effects.append(effect)
        cells.append({"env_id": env_id, "steps": int(steps), "n_demos": int(n_demos),
                      "baseline": "gaifo"})
    return ClaimVerdict(claim, verdict_of(effects), tuple(effects), rule, tuple(cells))


def claim_more_demos_help(table) -> ClaimVerdict:
    """Claim 3: proprio's final score rises from its fewest to its most demonstration
    videos, per (domain, budget). A rise must be strict beyond the uncertainty; a domain
    where both ends imitate the expert fully (normalised score 1.0) is a tie at the
    ceiling."""
    table = published_runs(table)
    effects, cells = [], []
    rows = table[table["method"] == "proprio"]
    for (env_id, steps), group in rows.groupby(["env_id", "steps"]):
        counts = sorted(group["n_demos"].unique())
        if len(counts) < 2:
            continue
        scores = {n: group[group["n_demos"] == n]["normalized_score"] for n in counts}
        effects.append(compare_means(
            scores[counts[-1]], scores[counts[0]],
            f"{env_id}, {steps} steps: {counts[-1]} demos - {counts[0]} demos", ceiling=1.0))
        cells.append({"env_id": env_id, "steps": int(steps), "n_demos": int(counts[-1]),
                      "fewer_demos": int(counts[0])})
    return ClaimVerdict("more demos help", verdict_of(effects), tuple(effects),
                        RULE.replace("proprio wins", "the score rises").replace(
                            "the pairs", "the (domain, budget) cells").replace(
                            "loses in none", "falls in none"), tuple(cells))


def paper_claims(table, threshold: float = 0.95) -> dict[str, ClaimVerdict]:
    """Test the paper's three claims on a results table (published runs only: no controls,
    no variants).

    Returns:
        {claim: ClaimVerdict} for "proprio beats the baselines", "proprio learns faster
        than GAIfO on InvertedPendulum" and "more demos help". Each verdict is "held",
        "did not hold" or "undecidable", with the effects, intervals and seed counts
        behind it (``verdict.evidence``; ``verdict.summary`` prints them).
    """
    learns_faster = claim_learns_faster(table, "InvertedPendulum-v5", threshold)
    return {"proprio beats the baselines": claim_beats_baselines(table),
            "proprio learns faster than GAIfO on InvertedPendulum": learns_faster,
            "more demos help": claim_more_demos_help(table)}


def budget_of(env_id: str, steps: int) -> str | None:
    """"lesson" or "full" when ``steps`` is the domain's lesson or full imitation budget,
    else ``None`` (a run at another budget belongs to neither reading)."""
    from ifo_kit.domains import get_spec

    spec = get_spec(env_id)
    if int(steps) == spec.lesson_steps:
        return "lesson"
    if int(steps) == spec.steps("imitation", "full"):
        return "full"
    return None


def claims_by_budget(table, threshold: float = 0.95) -> dict[str, dict[str, ClaimVerdict]]:
    """:func:`paper_claims` read at each budget apart: {"lesson": ..., "full": ...}, from
    the rows whose ``steps`` is that budget of their domain (:func:`budget_of`)."""
    budgets = [budget_of(env_id, steps) for env_id, steps in zip(table["env_id"],
                                                                  table["steps"])]
    return {budget: paper_claims(table[[b == budget for b in budgets]], threshold)
            for budget in ("lesson", "full")}


def claims_table(verdicts: dict[str, ClaimVerdict]):
    """One row per compared pair of every claim: claim, env_id, steps, n_demos, the
    other side (a baseline, or the fewest demos), effect, CI, seeds and outcome."""
    import pandas as pd

    rows = []
    for claim in verdicts.values():
        for effect, cell in zip(claim.evidence, claim.cells):
            other = cell.get("baseline") or f"{cell['fewer_demos']} demos"
            rows.append({"claim": claim.claim, "env_id": cell["env_id"],
                         "steps": cell["steps"], "n_demos": cell["n_demos"],
                         "against": other, "effect": effect.effect,
                         "ci_low": effect.ci_low, "ci_high": effect.ci_high,
                         "n_proprio": effect.n_a, "n_other": effect.n_b,
                         "outcome": effect.outcome, "why": effect.reason,
                         "claim_verdict": claim.verdict})
    return pd.DataFrame(rows, columns=["claim", "env_id", "steps", "n_demos", "against",
                                       "effect", "ci_low", "ci_high", "n_proprio",
                                       "n_other", "outcome", "why", "claim_verdict"])
