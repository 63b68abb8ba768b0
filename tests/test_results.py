import multiprocessing as mp

import numpy as np
import pytest

from ifo_kit.results import (append_record, append_rows, bootstrap_ci, iqm, load_results,
                             record_to_row)

RECORD = {"env_id": "InvertedPendulum-v5", "method": "proprio", "n_demos": 5, "seed": 0,
          "profile": "quick", "control": None, "fixed_horizon": False,
          "normalized_score": 0.9, "normalized_score_stderr": 0.01, "return_mean": 900.0,
          "return_stderr": 10.0, "eval_episodes": 20, "env_steps": 1000, "wall_seconds": 3.0,
          "learning_curve": [{"iteration": 1, "env_steps": 512, "normalized_return": 0.5}]}


def test_append_and_load_round_trip(tmp_path):
    table = tmp_path / "t.csv"
    append_record(RECORD, table, steps_budget=1000)
    append_record({**RECORD, "seed": 1}, table, steps_budget=1000)
    df = load_results(table)
    assert list(df["seed"]) == [0, 1] and (df["status"] == "ok").all()
    assert df.loc[0, "learning_curve"] == "[[1, 512, 0.5]]"
    # one line end throughout, so a diff of a shipped table shows only the new rows
    assert b"\r" not in table.read_bytes() and table.read_bytes().count(b"\n") == 3


def _writer(args):
    path, worker = args
    for i in range(20):
        append_rows([record_to_row({**RECORD, "seed": worker * 100 + i})], path)


def test_concurrent_appends_never_lose_or_corrupt_rows(tmp_path):
    table = tmp_path / "t.csv"
    with mp.get_context("fork").Pool(4) as pool:
        pool.map(_writer, [(table, w) for w in range(4)])
    df = load_results(table)
    assert len(df) == 80 and sorted(df["seed"]) == sorted(w * 100 + i for w in range(4)
                                                          for i in range(20))


def test_iqm_ignores_the_tails():
    assert iqm([0, 1, 1, 1, 1, 1, 1, 100]) == pytest.approx(1.0)
    assert iqm([2.0]) == 2.0


def test_bootstrap_ci_brackets_the_statistic():
    values = np.random.default_rng(0).normal(1.0, 0.1, size=40)
    lo, hi = bootstrap_ci(values, n_resamples=500, strata=["a"] * 20 + ["b"] * 20)
    assert lo < iqm(values) < hi and hi - lo < 0.2


def test_a_run_recorded_twice_keeps_its_latest_row(tmp_path):
    table = tmp_path / "t.csv"
    append_record(RECORD, table, steps_budget=1000)
    append_record({**RECORD, "normalized_score": 0.5}, table, steps_budget=1000)
    assert len(load_results(table, deduplicate=False)) == 2
    rows = load_results(table)
    assert len(rows) == 1 and rows.loc[0, "normalized_score"] == 0.5


def test_a_variant_is_its_own_run_and_old_tables_gain_the_column(tmp_path):
    table = tmp_path / "t.csv"
    old_columns = "env_id,method,n_demos,seed,steps,profile,control,fixed_horizon,status"
    table.write_text(old_columns + "\nHopper-v5,proprio,5,0,1000,quick,,False,ok\n")
    variant = {**RECORD, "normalized_score": 0.2,
               "config": {"disc": {"reward_form": "logit"}, "render_substeps": 1}}
    append_record(RECORD, table, steps_budget=1000)
    append_record(variant, table, steps_budget=1000)
    df = load_results(table)
    assert len(df) == 3 and table.read_text().startswith("env_id,method")
    assert list(df["variant"]) == ["", "", "reward_form=logit"]
    assert df.loc[0, "env_id"] == "Hopper-v5"  # the old row survived the rewrite
