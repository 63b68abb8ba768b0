"""What a run did on its way to its final score: the peak of its learning curve (short
evaluations during training) beside the score of its last policy (many episodes). The
peak is the largest of many noisy evaluations, biased upward: read it as "reached at
least once", never as a score. :func:`first_reached` counts steps until a curve first
got somewhere; :func:`peak_against_final` reads a curve whose kept policies were
evaluated again on new episodes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from ifo_kit.results.records import curve_array

#: the columns of ``curve_peaks``
PEAK_COLUMNS = ("env_id", "method", "control", "variant", "seed", "steps", "peak", "peak_at",
                "last_point", "final", "final_stderr", "given_back")


def curve_peaks(rows, until: int | None = None) -> pd.DataFrame:
    """One line per run: the peak of its learning curve and its final score.

    Args:
        rows: results-table rows (``load_results``), each with a ``learning_curve``.
        until: env steps; if given, only the curve's points at or before it count
            (``final`` is still the row's score).

    Returns:
        A DataFrame with ``PEAK_COLUMNS``: ``peak`` (the largest normalised return of the
        curve) at ``peak_at`` env steps, ``last_point``, ``final`` ± ``final_stderr`` (the
        row's score) and ``given_back`` = peak - final; NaN in the curve's columns for a
        run without a curve (or a point by ``until``).
    """
    lines = []
    for _, row in rows.iterrows():
        curve = curve_array(row)
        if until is not None:
            curve = curve[curve[:, 1] <= until]
        if len(curve):
            best = int(np.argmax(curve[:, 2]))
            peak, peak_at, last = curve[best, 2], int(curve[best, 1]), curve[-1, 2]
        else:
            peak, peak_at, last = np.nan, pd.NA, np.nan
        final = float(row["normalized_score"])
        lines.append({"env_id": row["env_id"], "method": row["method"],
                      "control": row.get("control", ""), "variant": row.get("variant", ""),
                      "seed": row["seed"],
                      "steps": row["steps"], "peak": peak, "peak_at": peak_at,
                      "last_point": last, "final": final,
                      "final_stderr": float(row["normalized_score_stderr"]),
                      "given_back": peak - final})
    return pd.DataFrame(lines, columns=list(PEAK_COLUMNS))


#: the columns of a curve's points that :func:`first_reached` counts in
UNITS = {"iteration": 0, "env_steps": 1}


def first_reached(curve, level: float, unit: str = "env_steps") -> tuple[int | None, bool]:
    """When a learning curve first reaches ``level`` (a normalised return; a point at it
    counts), in env steps or iterations.

    Args:
        curve: a results-table row, its ``curve_of`` points or ``curve_array``, or a
            Series of normalised returns indexed by ascending env steps.
        unit: ``"env_steps"`` or ``"iteration"`` (not of a Series).

    Returns:
        (value, reached): the first point at or above ``level`` and ``True``; else the
        last point and ``False`` (a lower bound); ``(None, False)`` without points.

    Raises:
        ValueError: ``unit`` is neither, or ``"iteration"`` of a Series.
    """
    if unit not in UNITS:
        raise ValueError(f"unit must be one of {sorted(UNITS)}, got {unit!r}")
    if isinstance(curve, pd.Series) and "learning_curve" not in curve.index:
        if unit != "env_steps":
            raise ValueError("a Series of scores by env steps holds no iterations")
        at, scores = curve.index.to_numpy(), curve.to_numpy(dtype=float)
    else:
        points = (curve_array(curve) if isinstance(curve, (pd.Series, Mapping))
                  else np.asarray(curve, dtype=float).reshape(-1, 3))
        at, scores = points[:, UNITS[unit]], points[:, 2]
    if not len(at):
        return None, False
    reached = np.flatnonzero(scores >= level)
    return (int(at[reached[0]]), True) if len(reached) else (int(at[-1]), False)


def peak_against_final(table: pd.DataFrame) -> dict:
    """The curve's peak, chosen on the training-time points and scored on the new
    episodes, against the last kept policy.

    Args:
        table: one row per kept policy, with ``env_steps``, ``point`` (its training-time
            evaluation, NaN if none), ``score`` and ``score_stderr`` (over the new
            episodes), as ``ifo_kit.research.curve_policies.reevaluate_curve`` returns.

    Returns:
        dict: ``peak_at``, ``peak_point``, ``peak_score`` ± ``peak_stderr``,
        ``final_at``, ``final_score`` ± ``final_stderr``, ``given_back`` = peak_score -
        final_score ± ``given_back_stderr`` (SEs in quadrature) and ``decided`` (more
        than 1.96 SE from zero).

    Raises:
        ValueError: no kept policy has a recorded point.
    """
    recorded = table.dropna(subset=["point"])
    if recorded.empty:
        raise ValueError("no kept policy has a learning-curve point to choose the peak by")
    peak = recorded.loc[recorded["point"].idxmax()]
    final = table.loc[table["env_steps"].idxmax()]
    given_back = float(peak["score"] - final["score"])
    stderr = math.hypot(float(peak["score_stderr"]), float(final["score_stderr"]))
    return {"peak_at": int(peak["env_steps"]), "peak_point": float(peak["point"]),
            "peak_score": float(peak["score"]), "peak_stderr": float(peak["score_stderr"]),
            "final_at": int(final["env_steps"]), "final_score": float(final["score"]),
            "final_stderr": float(final["score_stderr"]), "given_back": given_back,
            "given_back_stderr": stderr,
            "decided": bool(abs(given_back) > 1.96 * stderr) if stderr > 0
            else given_back != 0.0}
