"""What a run did on its way to its final score: the peak of its learning curve beside the
score of its last policy.

A row's learning curve holds the short evaluations made during training (3 episodes each
at the full profile); its ``normalized_score`` is the last policy over many episodes (100
at the full budget). Where the peak is far above the final score the run gave back what
it had learned, and its last policy is a poor summary of it. The peak is the largest of
many noisy short evaluations, so it is biased upward: read it as "reached at least once",
never as a score. :func:`first_reached` asks the other question of a curve: how many env
steps (or iterations) until it first got somewhere. :func:`peak_against_final` reads a
curve whose kept policies were evaluated again on new episodes: the peak chosen on the
short evaluations, scored on the new ones, against the last kept policy.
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
        until: env steps; if given, only the curve's points at or before it count (the
            peak and the last point), e.g. to compare runs of different budgets or
            learners at the same number of env steps. ``final`` is still the row's score.

    Returns:
        A DataFrame with ``PEAK_COLUMNS``: the run (``control`` "" for the method itself,
        ``variant`` "" for its domain's defaults), ``peak`` (the largest normalised return of the
        curve) and ``peak_at`` (its env steps), ``last_point`` (the curve's last
        evaluation), ``final`` ± ``final_stderr`` (the row's normalised score and its
        standard error over episodes) and ``given_back`` = peak - final. A run without a
        curve (with ``until``: without a point by then) gets NaN in the curve's columns.
        ``given_back`` reads a biased maximum against a score; where the run's kept
        policies were evaluated again, ``ifo_kit.research.curve_policies.rescore_peaks``
        adds the same gap measured on new episodes.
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


#: the columns of a curve's points (``curve_of``) that :func:`first_reached` counts in
UNITS = {"iteration": 0, "env_steps": 1}


def first_reached(curve, level: float, unit: str = "env_steps") -> tuple[int | None, bool]:
    """When a learning curve first reaches ``level``, in env steps or in iterations.

    Args:
        curve: a results-table row (its ``learning_curve``); the points
            ``[(iteration, env_steps, normalized_return), ...]`` of ``curve_of``, or that
            array (``curve_array``); or a Series of normalised returns indexed by env
            steps, ascending (e.g. ``ifo_kit.research.curve_policies.median_curve``).
        level: a normalised return, e.g. 0.5 for "first walked halfway to the expert"; a
            point at ``level`` counts.
        unit: ``"env_steps"`` or ``"iteration"`` (a Series holds no iterations).

    Returns:
        (value, reached): the ``unit`` of the first point at or above ``level`` and
        ``True``; for a curve that never gets there, the ``unit`` of its last point and
        ``False``, a lower bound on the true count (censored); ``(None, False)`` for a
        curve without points. One point reaching ``level`` says "got there once", not
        "stayed there".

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
        table: one row per kept policy of a run, with ``env_steps``, ``point`` (its
            training-time evaluation, NaN where none was recorded), ``score`` and
            ``score_stderr`` (its normalised score over the new episodes), as
            ``ifo_kit.research.curve_policies.reevaluate_curve`` returns.

    Returns:
        dict: ``peak_at`` (env steps of the highest recorded point), ``peak_point`` (that
        point), ``peak_score`` ± ``peak_stderr`` (its policy over the new episodes),
        ``final_at``, ``final_score`` ± ``final_stderr`` (the last kept policy),
        ``given_back`` = peak_score - final_score with ``given_back_stderr`` (the two SEs
        in quadrature; the shared reset seeds make it conservative) and ``decided``:
        whether ``given_back`` is more than 1.96 of its SE from zero.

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
