"""The paper's three claims, each "held", "did not hold" or "undecidable" on a table.

1. proprio beats the video-only baselines (GAIfO, BCO, TCN);
2. proprio learns faster than GAIfO on InvertedPendulum (the paper's Figure 4);
3. more demonstration videos help.

A claim rests on ``Effect``s (Welch-t intervals over seeds): only strict wins count, and a
comparison where both sides imitate the expert fully is undecidable.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ifo_kit.results.records import curve_of
from ifo_kit.results.selection import published_runs
from ifo_kit.results.uncertainty import LOSS, UNDECIDED, WIN, Effect, compare_means

HELD, NOT_HELD = "held", "did not hold"
#: the paper says "outperforms the baselines in almost all cases": the share of compared
#: cells that must be strict wins for a claim to hold
HOLD_SHARE = 0.8


@dataclass(frozen=True)
class ClaimVerdict:
    """A claim tested on a results table.

    Attributes:
        claim: the claim in words.
        verdict: ``"held"``, ``"did not hold"`` or ``"undecidable"``.
        evidence: the comparisons it rests on, one ``Effect`` each.
        rule: how the evidence was turned into the verdict.

    Unpacks as ``(verdict, summary)``, so
    ``for claim, (verdict, summary) in paper_claims(table).items(): print(...)`` works.
    """

    claim: str
    verdict: str
    evidence: tuple[Effect, ...]
    rule: str

    @property
    def counts(self) -> dict[str, int]:
        """Number of compared cells per outcome: {"win": .., "loss": .., "undecidable": ..}."""
        return {o: sum(e.outcome == o for e in self.evidence) for o in (WIN, LOSS, UNDECIDED)}

    @property
    def summary(self) -> str:
        """The rule, the outcome counts and one line per comparison."""
        counts = ", ".join(f"{n} {o}" for o, n in self.counts.items())
        lines = [f"{self.rule}; {counts}" if self.evidence else f"{self.rule}; no comparable runs"]
        return "\n".join(lines + [f"  {e.describe()}" for e in self.evidence])

    def __iter__(self):
        return iter((self.verdict, self.summary))


def verdict_of(effects) -> str:
    """Turn per-cell outcomes into a verdict on a claim over N cells.

    ``held`` when the wins alone reach ``HOLD_SHARE * N``; ``did not hold`` when even
    counting every undecidable cell as a win could not reach it (the losses decide);
    ``undecidable`` otherwise, and when there is no cell to compare.
    """
    outcomes = [e.outcome for e in effects]
    if not outcomes:
        return UNDECIDED
    needed = HOLD_SHARE * len(outcomes)
    wins, undecided = outcomes.count(WIN), outcomes.count(UNDECIDED)
    if wins >= needed:
        return HELD
    if wins + undecided < needed:
        return NOT_HELD
    return UNDECIDED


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
    score 1.0) are undecidable."""
    from ifo_kit.methods import VIDEO_METHODS

    table = published_runs(table)
    proprio = _scores_by_cell(table, "proprio")
    effects = []
    for baseline in VIDEO_METHODS[1:]:
        for key, scores in sorted(_scores_by_cell(table, baseline).items()):
            if key in proprio:
                env_id, steps, n = key
                effects.append(compare_means(
                    proprio[key], scores, f"{env_id}, {steps} steps, {n} demos: proprio - "
                    f"{baseline}", ceiling=1.0))
    return ClaimVerdict(
        "proprio beats the baselines", verdict_of(effects), tuple(effects),
        f"held if proprio wins strictly in >= {HOLD_SHARE:.0%} of (cell, baseline) pairs")


def first_reach(curve, threshold: float) -> tuple[float, bool]:
    """Iterations until a learning curve first reaches ``threshold``.

    Args:
        curve: ``[(iteration, env_steps, normalized_return), ...]`` as ``curve_of`` gives.

    Returns:
        (iteration, reached). A curve that never reaches it gives its last iteration and
        ``False``: a lower bound on the true count (censored).
    """
    for iteration, _, score in curve:
        if score >= threshold:
            return float(iteration), True
    return (float(curve[-1][0]) if curve else float("nan")), False


def claim_learns_faster(table, env_id: str = "InvertedPendulum-v5",
                        threshold: float = 0.95) -> ClaimVerdict:
    """Claim 2: proprio reaches ``threshold`` (normalised return of the evaluation during
    training) in fewer iterations than GAIfO on ``env_id`` (the paper's Figure 4 domain).
    Runs are pooled over the (budget, demos) cells where both methods ran.

    effect = mean(GAIfO's iterations) - mean(proprio's): positive means proprio is faster.
    A run that never reaches the threshold counts its last iteration (a lower bound), and
    a verdict never rests on such a bound in its own favour: a censored proprio run rules
    out a win, a censored GAIfO run rules out a loss.
    """
    table = published_runs(table)
    rows = table[table["env_id"] == env_id]
    cell = rows["steps"].astype(str) + "/" + rows["n_demos"].astype(str)  # (budget, demos)
    shared = set(cell[rows["method"] == "proprio"]) & set(cell[rows["method"] == "gaifo"])
    rule = f"held if proprio needs fewer iterations to {threshold:g} than GAIfO beyond the CI"
    claim = f"proprio learns faster than GAIfO on {env_id}"
    if not shared:
        return ClaimVerdict(claim, UNDECIDED, (), rule)
    reach = {method: [first_reach(curve_of(row), threshold) for _, row in
                      rows[(rows["method"] == method) & cell.isin(shared)].iterrows()]
             for method in ("proprio", "gaifo")}
    effect = compare_means([i for i, _ in reach["gaifo"]], [i for i, _ in reach["proprio"]],
                           f"{env_id}: iterations to {threshold:g}, GAIfO - proprio")
    censored = {m: sum(not ok for _, ok in reach[m]) for m in reach}
    favoured = {WIN: "proprio", LOSS: "gaifo"}.get(effect.outcome)
    if favoured and censored[favoured]:
        effect = replace(effect, outcome=UNDECIDED, reason=f"{censored[favoured]} {favoured} "
                         f"run(s) never reached {threshold:g}")
    return ClaimVerdict(claim, verdict_of([effect]), (effect,), rule)


def claim_more_demos_help(table) -> ClaimVerdict:
    """Claim 3: proprio's final score rises from its fewest to its most demonstration
    videos, per (domain, budget). A rise must be strict beyond the uncertainty; a domain
    where both ends imitate the expert fully (normalised score 1.0) is undecidable."""
    table = published_runs(table)
    effects = []
    rows = table[table["method"] == "proprio"]
    for (env_id, steps), cells in rows.groupby(["env_id", "steps"]):
        counts = sorted(cells["n_demos"].unique())
        if len(counts) < 2:
            continue
        scores = {n: cells[cells["n_demos"] == n]["normalized_score"] for n in counts}
        effects.append(compare_means(
            scores[counts[-1]], scores[counts[0]],
            f"{env_id}, {steps} steps: {counts[-1]} demos - {counts[0]} demos", ceiling=1.0))
    return ClaimVerdict(
        "more demos help", verdict_of(effects), tuple(effects),
        f"held if the score rises strictly in >= {HOLD_SHARE:.0%} of (domain, budget) cells")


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
