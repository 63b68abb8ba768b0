"""The paper's three claims, each "held", "did not hold" or "undecidable" on a table:
(1) proprio beats the video-only baselines, (2) proprio learns faster than GAIfO on
InvertedPendulum (Figure 4), (3) more demonstration videos help.

A claim rests on ``Effect``s (Welch-t intervals over seeds), one per compared pair; it
holds when it wins in at least ``HOLD_SHARE`` of the pairs that are not ties at the
ceiling and loses in none (the paper's "outperforms the baselines in almost all
cases"). Claims are read one budget at a time (:func:`claims_by_budget`); no comparison
pools runs of different demo counts or budgets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ifo_kit.results.curves import first_reached
from ifo_kit.results.records import curve_of, demos_label
from ifo_kit.results.selection import published_runs
from ifo_kit.results.uncertainty import LOSS, TIE, UNDECIDED, WIN, Effect, compare_means

HELD, NOT_HELD = "held", "did not hold"
#: the share of compared pairs (ties at the ceiling left out) that must be strict wins
HOLD_SHARE = 0.8
OUTCOMES = (WIN, LOSS, TIE, UNDECIDED)


@dataclass(frozen=True)
class ClaimVerdict:
    """A claim tested on a results table: ``claim`` in words, its ``verdict``, the
    ``evidence`` (one ``Effect`` per comparison), the ``rule``, ``cells`` (per effect,
    ``env_id``, ``steps``, ``n_demos`` and ``baseline`` or ``fewer_demos``) and
    ``pending`` (pairs a seed plan expects that have no runs yet). Unpacks as
    ``(verdict, summary)``."""

    claim: str
    verdict: str
    evidence: tuple[Effect, ...]
    rule: str
    cells: tuple[dict, ...] = ()
    pending: int = 0

    @property
    def margin(self) -> dict[str, int]:
        """:func:`decision_margin` of the evidence and the pending pairs."""
        return decision_margin(self.evidence, self.pending)

    @property
    def counts(self) -> dict[str, int]:
        """Compared pairs per outcome (keys: :data:`OUTCOMES`)."""
        return {o: sum(e.outcome == o for e in self.evidence) for o in OUTCOMES}

    @property
    def standing(self) -> str:
        """Where an undecidable claim stands against its rule (:attr:`margin`), e.g. "To
        hold: 27 more wins of the 33 pairs still open (31 of them to land), with no loss;
        if 7 more end without a win, it did not hold (...)."; "" once it is decided."""
        if self.verdict != UNDECIDED:
            return ""
        m = self.margin
        to_land = f" ({self.pending} of them to land)" if self.pending else ""
        return (f"To hold: {m['more_wins']} more win{'s' if m['more_wins'] != 1 else ''} of "
                f"the {m['open']} pair{'s' if m['open'] != 1 else ''} still open{to_land}, with "
                f"no loss; if {m['spare'] + 1} more end{'s' if m['spare'] == 0 else ''} without "
                "a win, it did not hold (if no further pair is a tie at the ceiling).")

    @property
    def summary(self) -> str:
        """The rule, the outcome counts, where an undecidable claim stands, and one line
        per comparison."""
        counts = ", ".join(f"{n} {o}" for o, n in self.counts.items())
        lines = [f"{self.rule}; {counts}" if self.evidence else f"{self.rule}; no comparable runs"]
        lines += [self.standing] if self.standing and self.evidence else []
        return "\n".join(lines + [f"  {e.describe()}" for e in self.evidence])

    def __iter__(self):
        return iter((self.verdict, self.summary))


def verdict_of(effects, pending: int = 0) -> str:
    """Per-pair outcomes -> a verdict. Ties at the ceiling are left out; ``held`` when
    the wins reach ``HOLD_SHARE`` of the rest, none is a loss and no pair is pending;
    ``did not hold`` on a loss, or when even every pair still open as a win falls
    short; else ``undecidable``.

    Args:
        effects: one ``Effect`` per compared pair. An undecidable one with
            ``Effect.final`` set has every seed it will get, so it can no longer become
            a win: it counts as not won.
        pending: pairs the comparison plans that have no runs yet; each may still be a
            win or a loss.
    """
    effects = list(effects)
    if pending < 0:
        raise ValueError(f"pending must be >= 0, got {pending}")
    if not any(e.outcome != TIE for e in effects) and not pending:
        return UNDECIDED
    margin = decision_margin(effects, pending)
    if any(e.outcome == LOSS for e in effects) or margin["spare"] < 0:
        return NOT_HELD
    if margin["more_wins"] == 0 and not pending:
        return HELD
    return UNDECIDED


def decision_margin(effects, pending: int = 0) -> dict[str, int]:
    """How far :func:`verdict_of` is from "held" or "did not hold", counting every pair
    still open (an undecidable one not ``final``, or a ``pending`` one) as compared, i.e.
    if none of them becomes a tie at the ceiling.

    Returns:
        ``wins``; ``open``: pairs that may still be won; ``more_wins``: the wins still
        needed to hold (with no loss); ``spare``: how many open pairs may end not won
        with the claim still able to hold (negative once it cannot). One more than
        ``spare``, or one loss, and it did not hold.
    """
    compared = [e for e in effects if e.outcome != TIE]
    wins = sum(e.outcome == WIN for e in compared)
    still_open = sum(e.outcome == UNDECIDED and not e.final for e in compared) + pending
    needed = math.ceil(HOLD_SHARE * (len(compared) + pending))
    more = max(0, needed - wins)
    return {"wins": wins, "open": still_open, "more_wins": more,
            "spare": still_open - more}


RULE = (f"held if proprio wins in >= {HOLD_SHARE:.0%} of the pairs that are not ties at "
        "the ceiling and loses in none")


def _scores_by_cell(table, method: str) -> dict:
    """{(env_id, steps, n_demos): per-seed normalised scores} of one method."""
    rows = table[table["method"] == method]
    return {key: cell["normalized_score"].to_numpy(dtype=float)
            for key, cell in rows.groupby(["env_id", "steps", "n_demos"])}


def claim_beats_baselines(table) -> ClaimVerdict:
    """Claim 1: proprio's final score beats each video-only baseline's (GAIfO, BCO, TCN)
    in every (domain, budget, demos) cell where both ran; both at 1.0 is a tie."""
    from ifo_kit.methods import VIDEO_METHODS

    table = published_runs(table)
    proprio = _scores_by_cell(table, "proprio")
    effects, cells = [], []
    for baseline in VIDEO_METHODS[1:]:
        for key, scores in sorted(_scores_by_cell(table, baseline).items()):
            if key in proprio:
                env_id, steps, n = key
                effects.append(compare_means(
                    proprio[key], scores, f"{env_id}, {steps} steps, {demos_label(n)}: proprio - "
                    f"{baseline}", ceiling=1.0))
                cells.append({"env_id": env_id, "steps": int(steps), "n_demos": int(n),
                              "baseline": baseline})
    return ClaimVerdict("proprio beats the baselines", verdict_of(effects), tuple(effects),
                        RULE.replace("the pairs", "the (cell, baseline) pairs"), tuple(cells))


def claim_learns_faster(table, env_id: str = "InvertedPendulum-v5",
                        threshold: float = 0.95) -> ClaimVerdict:
    """Claim 2: proprio reaches ``threshold`` (curve normalised return) in fewer
    iterations than GAIfO on ``env_id``, per (budget, demos) cell; effect = GAIfO's mean
    iterations - proprio's. A run that never reaches it counts its last iteration, and a
    verdict never rests on such a bound in its own favour."""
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
                      for m in reach}
        effect = compare_means(iterations["gaifo"], iterations["proprio"],
                               f"{env_id}, {steps} steps, {demos_label(n_demos)}: iterations to "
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
    """Claim 3: proprio's final score rises from its fewest to its most demos, per
    (domain, budget); both at 1.0 is a tie."""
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
            f"{env_id}, {steps} steps: {demos_label(counts[-1])} - {demos_label(counts[0])}",
            ceiling=1.0))
        cells.append({"env_id": env_id, "steps": int(steps), "n_demos": int(counts[-1]),
                      "fewer_demos": int(counts[0])})
    return ClaimVerdict("more demos help", verdict_of(effects), tuple(effects),
                        RULE.replace("proprio wins", "the score rises").replace(
                            "the pairs", "the (domain, budget) cells").replace(
                            "loses in none", "falls in none"), tuple(cells))


def paper_claims(table, threshold: float = 0.95) -> dict[str, ClaimVerdict]:
    """The paper's three claims on the published runs of ``table``: {claim: ClaimVerdict}
    (``verdict.summary`` prints the evidence)."""
    learns_faster = claim_learns_faster(table, "InvertedPendulum-v5", threshold)
    return {"proprio beats the baselines": claim_beats_baselines(table),
            "proprio learns faster than GAIfO on InvertedPendulum": learns_faster,
            "more demos help": claim_more_demos_help(table)}


def budget_of(env_id: str, steps: int) -> str | None:
    """"lesson" or "full" when ``steps`` is that imitation budget of the domain, else None."""
    from ifo_kit.domains import get_spec

    spec = get_spec(env_id)
    if int(steps) == spec.lesson_steps:
        return "lesson"
    if int(steps) == spec.steps("imitation", "full"):
        return "full"
    return None


def claims_by_budget(table, threshold: float = 0.95) -> dict[str, dict[str, ClaimVerdict]]:
    """:func:`paper_claims` at each budget apart: {"lesson": ..., "full": ...}."""
    budgets = [budget_of(env_id, steps) for env_id, steps in zip(table["env_id"],
                                                                  table["steps"])]
    return {budget: paper_claims(table[[b == budget for b in budgets]], threshold)
            for budget in ("lesson", "full")}


def claims_table(verdicts: dict[str, ClaimVerdict]):
    """One row per compared pair of every claim (effect, CI, seeds, outcome, and whether
    an undecidable pair is final)."""
    import pandas as pd

    rows = []
    for claim in verdicts.values():
        for effect, cell in zip(claim.evidence, claim.cells):
            other = cell.get("baseline") or demos_label(cell["fewer_demos"])
            rows.append({"claim": claim.claim, "env_id": cell["env_id"],
                         "steps": cell["steps"], "n_demos": cell["n_demos"],
                         "against": other, "effect": effect.effect,
                         "ci_low": effect.ci_low, "ci_high": effect.ci_high,
                         "n_proprio": effect.n_a, "n_other": effect.n_b,
                         "outcome": effect.outcome, "why": effect.reason,
                         "final": effect.final, "claim_verdict": claim.verdict})
    return pd.DataFrame(rows, columns=["claim", "env_id", "steps", "n_demos", "against",
                                       "effect", "ci_low", "ci_high", "n_proprio",
                                       "n_other", "outcome", "why", "final", "claim_verdict"])
