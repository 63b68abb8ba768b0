"""Uncertainty over seeds (runs, never evaluation episodes): means with standard errors,
Welch-t effects, IQM and bootstrap, and a rank correlation with its permutation test.
(Why not ``rliable``: ``docs/implementation_notes.md``, results/uncertainty.py.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: fewest seeds a cell needs before the kit states an uncertainty for it
MIN_SEEDS = 3
#: confidence level of every interval the kit reports
CONFIDENCE = 0.95
#: a mean normalised score at or above ``1 - CEILING_TOLERANCE`` imitates the expert fully
CEILING_TOLERANCE = 0.02


def mean_and_stderr(values) -> tuple[float, float, int]:
    """Mean, standard error (``std(ddof=1) / sqrt(n)``, NaN below 2) and ``n`` of
    ``values``, NaNs dropped."""
    import numpy as np

    values = np.asarray(values, dtype=float)
    values = values[~np.isnan(values)]
    n = len(values)
    mean = float(values.mean()) if n else float("nan")
    stderr = float(values.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan")
    return mean, stderr, n


def _t_two_sided_coverage(t: float, df: int) -> float:
    """P(|T| <= t) for Student's t with integer ``df`` (Abramowitz & Stegun 26.7.3-4)."""
    theta = math.atan(t / math.sqrt(df))
    sin, cos2 = math.sin(theta), math.cos(theta) ** 2
    if df % 2 == 1:  # odd: 2/pi (theta + sin cos (1 + 2/3 cos^2 + 2*4/(3*5) cos^4 + ...))
        term, series = 1.0, 1.0 if df > 1 else 0.0
        for k in range(1, (df - 1) // 2):
            term *= cos2 * (2 * k) / (2 * k + 1)
            series += term
        return 2 / math.pi * (theta + sin * math.cos(theta) * series)
    term, series = 1.0, 1.0  # even: sin (1 + 1/2 cos^2 + 1*3/(2*4) cos^4 + ...)
    for k in range(1, df // 2):
        term *= cos2 * (2 * k - 1) / (2 * k)
        series += term
    return sin * series


def t_quantile(confidence: float, df: float) -> float:
    """``t`` with ``P(|T_df| <= t) = confidence`` (a fractional Welch ``df`` is rounded
    down, the conservative side)."""
    df = max(int(df + 1e-9), 1)  # the tolerance keeps a float 3.9999999 at 4
    lo, hi = 0.0, 1e7
    for _ in range(200):  # bisection: the coverage grows monotonically with t
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _t_two_sided_coverage(mid, df) < confidence else (lo, mid)
    return (lo + hi) / 2


def iqm(values) -> float:
    """Interquartile mean: the mean of the middle 50% (Agarwal et al. 2021)."""
    import numpy as np

    values = np.sort(np.asarray(values, dtype=float))
    n = len(values)
    if n == 0:
        return float("nan")
    lo, hi = int(np.floor(0.25 * n)), int(np.ceil(0.75 * n))
    return float(values[lo:hi].mean()) if hi > lo else float(values.mean())


def bootstrap_ci(values, statistic=iqm, n_resamples: int = 2000, confidence: float = 0.95,
                 seed: int = 0, strata=None) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of ``statistic``; with ``strata`` (one
    label per value, e.g. the domain) each resample draws within every stratum."""
    import numpy as np

    values = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    groups = [np.arange(len(values))] if strata is None else [
        np.flatnonzero(np.asarray(strata) == s) for s in dict.fromkeys(strata)]
    stats = []
    for _ in range(n_resamples):
        index = np.concatenate([rng.choice(g, size=len(g)) for g in groups])
        stats.append(statistic(values[index]))
    alpha = (1 - confidence) / 2
    return float(np.quantile(stats, alpha)), float(np.quantile(stats, 1 - alpha))


WIN, LOSS, UNDECIDED = "win", "loss", "undecidable"
#: both sides at the domain's ceiling: nothing left to tell them apart by
TIE = "tie at the ceiling"
#: how an undecidable pair that can no longer change is described
FINAL_NOTE = "final: its bars have every seed the grid gives them"


@dataclass(frozen=True)
class Effect:
    """One comparison: ``effect = mean(a) - mean(b)`` over seeds with a Welch-t interval.

    Attributes:
        label: what is compared.
        effect: mean(a) - mean(b), in the unit of the samples.
        ci_low, ci_high: the ``CONFIDENCE`` interval (NaN when none is stated).
        n_a, n_b: seeds on each side.
        outcome: ``"win"`` / ``"loss"`` (the interval above / below 0), ``"tie at the
            ceiling"`` or ``"undecidable"``.
        reason: why a tie or undecidable, "" otherwise.
        final: True where the pair's bars have every seed a plan gives them, so an
            undecidable outcome can no longer become a win or a loss (a comparison
            without a seed plan leaves it False).
    """

    label: str
    effect: float
    ci_low: float
    ci_high: float
    n_a: int
    n_b: int
    outcome: str
    reason: str = ""
    final: bool = False

    def describe(self) -> str:
        """One line: label, effect, interval, seeds, outcome (and why)."""
        interval = ("no CI" if math.isnan(self.ci_low) else
                    f"{CONFIDENCE:.0%} CI [{self.ci_low:+.3f}, {self.ci_high:+.3f}]")
        notes = "; ".join(n for n in (self.reason, FINAL_NOTE if self.final else "") if n)
        why = f" ({notes})" if notes else ""
        return (f"{self.label}: {self.effect:+.3f}, {interval}, n = {self.n_a} vs "
                f"{self.n_b} -> {self.outcome}{why}")


def compare_means(a, b, label: str, ceiling: float | None = None) -> Effect:
    """Is ``mean(a)`` above ``mean(b)`` beyond the uncertainty over seeds?

    Args:
        a, b: per-seed values of the two sides.
        ceiling: both means at or above ``ceiling - CEILING_TOLERANCE`` is a tie.

    Returns:
        An ``Effect``: a win, loss or tie only with ``MIN_SEEDS`` seeds a side; a win or
        loss where a Welch-t interval excludes 0.
    """
    import numpy as np

    mean_a, se_a, n_a = mean_and_stderr(a)
    mean_b, se_b, n_b = mean_and_stderr(b)
    effect = mean_a - mean_b

    def undecided(reason, low=float("nan"), high=float("nan")):
        return Effect(label, effect, low, high, n_a, n_b, UNDECIDED, reason)

    # a tie is a verdict too: one seed at the ceiling does not show the cell is there
    if min(n_a, n_b) < MIN_SEEDS:
        return undecided(f"fewer than {MIN_SEEDS} seeds on a side")
    if ceiling is not None and min(mean_a, mean_b) >= ceiling - CEILING_TOLERANCE:
        return Effect(label, effect, float("nan"), float("nan"), n_a, n_b, TIE,
                      f"both at the ceiling: means >= {ceiling - CEILING_TOLERANCE:.2f}")
    var_a, var_b = se_a ** 2, se_b ** 2
    if var_a + var_b == 0:  # every seed scored the same on both sides
        outcome = WIN if effect > 0 else LOSS if effect < 0 else UNDECIDED
        return Effect(label, effect, effect, effect, n_a, n_b, outcome,
                      "" if effect else "identical scores")
    # Welch-Satterthwaite degrees of freedom of the difference of two means
    df = (var_a + var_b) ** 2 / (var_a ** 2 / (n_a - 1) + var_b ** 2 / (n_b - 1))
    half = t_quantile(CONFIDENCE, df) * float(np.sqrt(var_a + var_b))
    low, high = effect - half, effect + half
    if low > 0:
        return Effect(label, effect, low, high, n_a, n_b, WIN)
    if high < 0:
        return Effect(label, effect, low, high, n_a, n_b, LOSS)
    return undecided("the CI contains 0", low, high)


def rank_correlation(x, y, n_permutations: int = 10_000, seed: int = 0) -> tuple[float, float]:
    """Spearman's rho of paired (n,) ``x`` and ``y`` (n >= 3, no NaN; ties get average
    ranks) and its two-sided permutation p-value: (rho in [-1, 1], p in (0, 1])."""
    import numpy as np
    import pandas as pd

    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.shape != y.shape or x.ndim != 1 or len(x) < 3:
        raise ValueError(f"need two (n,) arrays with n >= 3, got {x.shape} and {y.shape}")
    if np.isnan(x).any() or np.isnan(y).any():
        raise ValueError("rank_correlation got NaN; drop those runs first")
    rank_x = pd.Series(x).rank().to_numpy() - (len(x) + 1) / 2
    rank_y = pd.Series(y).rank().to_numpy() - (len(y) + 1) / 2
    norm = np.sqrt((rank_x ** 2).sum() * (rank_y ** 2).sum())
    if norm == 0:
        raise ValueError("rank_correlation needs values that are not all equal")
    rho = float(rank_x @ rank_y / norm)
    rng = np.random.default_rng(seed)
    shuffled = np.stack([rng.permutation(rank_y) for _ in range(n_permutations)])
    null = shuffled @ rank_x / norm
    p = (1 + np.sum(np.abs(null) >= abs(rho) - 1e-12)) / (1 + n_permutations)
    return rho, float(p)
