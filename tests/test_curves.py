"""curve_peaks: a run's learning-curve peak beside its final score; first_reached: when
its curve first got somewhere."""

import numpy as np
import pandas as pd
import pytest

from ifo_kit.results import PEAK_COLUMNS, curve_peaks, first_reached, record_to_row


def row(curve, final, seed=0):
    points = [{"iteration": k + 1, "env_steps": 1000 * (k + 1), "normalized_return": v}
              for k, v in enumerate(curve)]
    return record_to_row({"env_id": "Hopper-v5", "method": "proprio", "n_demos": 10,
                          "seed": seed, "profile": "full", "normalized_score": final,
                          "normalized_score_stderr": 0.02, "learning_curve": points},
                         steps_budget=1000 * max(len(curve), 1))


def test_peak_is_the_curves_best_point_and_given_back_is_peak_minus_final():
    rows = pd.DataFrame([row([0.1, 0.8, 0.3, 0.4], final=0.35),
                         row([0.2, 0.5, 0.9], final=0.9, seed=1)])
    peaks = curve_peaks(rows)
    assert list(peaks.columns) == list(PEAK_COLUMNS)
    first, second = peaks.iloc[0], peaks.iloc[1]
    assert (first["peak"], first["peak_at"], first["last_point"]) == (0.8, 2000, 0.4)
    assert first["given_back"] == pytest.approx(0.45)
    assert first["final_stderr"] == pytest.approx(0.02)
    # a run that ends at its best gives nothing back
    assert (second["peak_at"], second["given_back"]) == (3000, pytest.approx(0.0))


def test_a_run_without_a_curve_has_no_peak():
    peaks = curve_peaks(pd.DataFrame([row([], final=0.3)]))
    assert np.isnan(peaks.iloc[0]["peak"]) and np.isnan(peaks.iloc[0]["given_back"])
    assert peaks.iloc[0]["final"] == pytest.approx(0.3)


def test_a_rows_curve_as_an_array_has_three_columns_even_when_empty():
    from ifo_kit.results import curve_array

    curve = curve_array(row([0.1, 0.8], final=0.5))
    assert curve.shape == (2, 3) and curve.dtype == float
    np.testing.assert_array_equal(curve[:, 1], [1000, 2000])
    assert curve_array(row([], final=0.5)).shape == (0, 3)


def test_until_keeps_only_the_points_at_or_before_it():
    rows = pd.DataFrame([row([0.1, 0.8, 0.3, 0.9], final=0.35)])
    early = curve_peaks(rows, until=3000).iloc[0]
    assert (early["peak"], early["peak_at"], early["last_point"]) == (0.8, 2000, 0.3)
    assert early["final"] == pytest.approx(0.35)    # the row's score, whatever ``until``
    assert curve_peaks(rows, until=4000).iloc[0]["peak"] == 0.9
    # no point by then: no peak
    assert np.isnan(curve_peaks(rows, until=999).iloc[0]["peak"])


def test_first_reached_is_the_env_steps_of_the_first_point_at_or_above_the_level():
    run = row([0.1, 0.5, 0.3, 0.9], final=0.35)
    assert first_reached(run, 0.5) == (2000, True)          # at or above: 0.5 itself counts
    assert first_reached(run, 0.6) == (4000, True)          # the first, not the best, point
    assert first_reached(run, 0.95) == (4000, False)        # never: the last point, censored
    assert first_reached(row([], final=0.3), 0.0) == (None, False)   # no curve: nothing


def test_first_reached_counts_iterations_of_points_and_env_steps_of_a_series():
    from ifo_kit.results import curve_of

    points = curve_of(row([0.1, 0.5, 0.3, 0.9], final=0.35))
    assert first_reached(points, 0.5, unit="iteration") == (2, True)
    assert first_reached(points, 0.95, unit="iteration") == (4, False)
    assert first_reached(points, 0.6) == (4000, True)
    assert first_reached([], 0.5, unit="iteration") == (None, False)
    median = pd.Series([0.2, 0.3, 0.91], index=[100, 200, 300])
    assert first_reached(median, 0.9) == (300, True)
    assert first_reached(median, 0.95) == (300, False)
    with pytest.raises(ValueError, match="iterations"):
        first_reached(median, 0.9, unit="iteration")
    with pytest.raises(ValueError, match="unit"):
        first_reached(points, 0.9, unit="seconds")
