"""The aggregate over domains: IQM with stratified bootstrap intervals (Agarwal et al. 2021)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ifo_kit.results.per_domain import domain_rank
from ifo_kit.results.selection import published_runs, survival_runs
from ifo_kit.results.uncertainty import CONFIDENCE, MIN_SEEDS, bootstrap_ci, iqm


@dataclass(frozen=True)
class Aggregate:
    """IQM of normalised scores per method over the same domains and runs per domain.

    Attributes:
        methods: the compared methods, in order.
        domains: the strata: the domains every method ran.
        n_demos: the demonstration count every aggregated run used.
        steps: {domain: the env-step budget aggregated there}.
        runs_per_stratum: runs (seeds) per domain, the same for every method.
        iqm: {method: interquartile mean}; ci: {method: (low, high)} (stratified bootstrap).
        excluded: why each left-out domain or run was left out.
        survival: (IQM, (low, high)) of the constant-reward control over the same domains,
            budgets and runs per domain, or ``None`` where a domain lacks those runs.
    """

    methods: tuple[str, ...]
    domains: tuple[str, ...]
    n_demos: int
    steps: dict
    runs_per_stratum: int
    iqm: dict
    ci: dict
    excluded: tuple[str, ...]
    survival: tuple[float, tuple[float, float]] | None = None

    #: the label of the survival level's row in :meth:`to_frame`
    SURVIVAL_LABEL: ClassVar[str] = "survival level (constant-reward control)"

    def to_frame(self):
        """One row per method (IQM, CI low, CI high, domains, runs per domain), then the
        survival level's row, when there is one."""
        import pandas as pd

        entries = [(m, self.iqm[m], self.ci[m]) for m in self.methods]
        if self.survival is not None:
            entries.append((self.SURVIVAL_LABEL, self.survival[0], self.survival[1]))
        return pd.DataFrame([{"method": m, "IQM": centre, "CI low": ci[0], "CI high": ci[1],
                              "domains": len(self.domains),
                              "runs per domain": self.runs_per_stratum}
                             for m, centre, ci in entries])


def _largest_shared_demos(rows, methods) -> int:
    shared = set.intersection(*(set(rows[rows["method"] == m]["n_demos"]) for m in methods))
    if not shared:
        raise ValueError(f"no demonstration count that all of {list(methods)} ran")
    return int(max(shared))


def aggregate(table, methods, n_demos: int | None = None, n_resamples: int = 2000,
              seed: int = 0, verbose: bool = True) -> Aggregate:
    """IQM with stratified bootstrap confidence intervals (Agarwal et al. 2021), computed
    only where the comparison is fair: published runs of ``methods`` at one demo count
    (default the largest every method ran); a domain enters only if every method ran it at
    one budget (the largest shared) with at least ``MIN_SEEDS`` runs (else it is excluded
    with the reason printed; ``ValueError`` if none is left); every domain contributes the
    same number of runs (the lowest seeds).

    Args:
        table: a results table (``load_results``).
        n_resamples, seed: bootstrap resamples and the generator's seed.
        verbose: print why domains or runs were left out.
    """
    rows = published_runs(table)
    rows = rows[rows["method"].isin(methods)]
    methods = tuple(methods)
    missing = [m for m in methods if m not in set(rows["method"])]
    if missing:
        raise ValueError(f"no published runs of {missing}: cannot compare {list(methods)}")
    n_demos = _largest_shared_demos(rows, methods) if n_demos is None else int(n_demos)
    domains = sorted(set(rows["env_id"]), key=domain_rank)
    rows = rows[rows["n_demos"] == n_demos]
    excluded, steps, counts = [], {}, {}
    for env_id in domains:
        here = rows[rows["env_id"] == env_id]
        budgets = set.intersection(*(set(here[here["method"] == m]["steps"]) for m in methods))
        if not budgets:
            ran = sorted(set(here["method"]))
            excluded.append(f"{env_id}: not every method ran it at {n_demos} demos at one "
                            f"budget (ran: {ran})")
            continue
        budget = max(budgets)
        if len(budgets) > 1:
            excluded.append(f"{env_id}: budgets {sorted(budgets - {budget})} left out; "
                            f"aggregating {budget} steps")
        count = {m: int(((here["method"] == m) & (here["steps"] == budget)).sum())
                 for m in methods}
        few = {m: c for m, c in count.items() if c < MIN_SEEDS}
        if few:
            excluded.append(f"{env_id}: fewer than {MIN_SEEDS} runs for {few}: not bootstrapped")
            continue
        steps[env_id], counts[env_id] = budget, count
    if not steps:
        raise ValueError("no domain where every method has >= {} runs at {} demos:\n  {}"
                         .format(MIN_SEEDS, n_demos, "\n  ".join(excluded)))
    per_stratum = min(min(c.values()) for c in counts.values())
    for env_id, count in counts.items():
        for method, c in count.items():
            if c > per_stratum:
                excluded.append(f"{env_id}: {method} uses its {per_stratum} lowest seeds of "
                                f"{c}, so every domain weighs the same")
    if verbose:
        for reason in excluded:
            print(f"aggregate: {reason}")
    centre, interval = {}, {}
    for method in methods:
        scores, strata = [], []
        for env_id, budget in steps.items():
            cell = rows[(rows["env_id"] == env_id) & (rows["steps"] == budget)
                        & (rows["method"] == method)].sort_values("seed").head(per_stratum)
            scores += list(cell["normalized_score"].astype(float))
            strata += [env_id] * per_stratum
        centre[method] = iqm(scores)
        interval[method] = bootstrap_ci(scores, n_resamples=n_resamples,
                                        confidence=CONFIDENCE, seed=seed, strata=strata)
    survival = None
    control = survival_runs(table)
    cells = {env_id: control[(control["env_id"] == env_id) & (control["steps"] == budget)]
             .sort_values("seed").head(per_stratum) for env_id, budget in steps.items()}
    short = [env_id for env_id, cell in cells.items() if len(cell) < per_stratum]
    if short:
        excluded.append(f"survival level not aggregated: fewer than {per_stratum} control "
                        f"runs at the aggregated budget in {short}")
        if verbose:
            print(f"aggregate: {excluded[-1]}")
    else:
        scores = [float(x) for cell in cells.values() for x in cell["normalized_score"]]
        strata = [env_id for env_id in cells for _ in range(per_stratum)]
        survival = (iqm(scores), bootstrap_ci(scores, n_resamples=n_resamples,
                                              confidence=CONFIDENCE, seed=seed, strata=strata))
    return Aggregate(methods, tuple(steps), n_demos, steps, per_stratum, centre, interval,
                     tuple(excluded), survival)
