"""A tiny grid on embedded local Ray: two runs, a rerun that skips them, a failing run."""

import pytest

from ifo_kit.results import load_results
from ifo_kit.sweep import parse_seeds, sweep

ray = pytest.importorskip("ray")


def test_parse_seeds():
    assert parse_seeds(["0-2", "7"]) == [0, 1, 2, 7]
    assert parse_seeds(["3,5"]) == [3, 5]


def test_tiny_grid_resumes_and_records_failures(tmp_path):
    table, runs = str(tmp_path / "results.csv"), str(tmp_path / "runs")
    common = dict(methods=["proprio"], demo_counts=[1], steps=512, table=table,
                  runs_dir=runs, profile="quick", max_retries=1, progress=False, num_cpus=2)
    first = sweep(["InvertedPendulum-v5"], seeds=[0, 1], **common)
    assert first == {**first, "total": 2, "skipped": 0, "ok": 2, "failed": 0}
    rows = load_results(table)
    assert len(rows) == 2 and (rows["status"] == "ok").all()
    assert sorted(rows["seed"]) == [0, 1] and (rows["env_steps"] == 512).all()

    again = sweep(["InvertedPendulum-v5"], seeds=[0, 1], **common)
    assert again["skipped"] == 2 and again["ok"] == 0 and len(load_results(table)) == 2

    # A domain with no shipped expert fails in every attempt; the other cell still runs.
    mixed = sweep(["NoSuchEnv-v0", "InvertedPendulum-v5"], seeds=[2], **common)
    assert mixed["failed"] == 1 and mixed["ok"] == 1
    rows = load_results(table)
    failed = rows[rows["status"] == "failed"]
    assert len(failed) == 1 and "NoSuchEnv-v0" in failed.iloc[0]["error"]
    assert len(rows[rows["status"] == "ok"]) == 3
