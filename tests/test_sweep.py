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


def test_parse_seeds_rejects_what_would_run_nothing_or_is_malformed():
    assert parse_seeds([4, "0-1", "1"]) == [4, 0, 1]  # repeated seeds kept once
    with pytest.raises(ValueError, match="empty seed range '5-2'"):
        parse_seeds(["5-2"])
    for bad in ("0-1-2", "-5", "x", "1.5"):
        with pytest.raises(ValueError, match=f"bad seed '{bad}'"):
            parse_seeds([bad])
    with pytest.raises(ValueError, match="no seeds"):
        parse_seeds([])


def test_an_empty_grid_is_an_error():
    from ifo_kit.compare import grid_cells

    with pytest.raises(ValueError, match="the grid is empty: no seeds"):
        grid_cells(["InvertedPendulum-v5"], ["proprio"], [1], [], 512, "quick")


def test_a_variant_or_control_row_does_not_mark_the_default_cell_done(tmp_path):
    from ifo_kit.compare import finished_cells
    from ifo_kit.results import append_record

    table = tmp_path / "results.csv"
    cell = ("InvertedPendulum-v5", "proprio", 1, 0, 512)
    record = {"env_id": cell[0], "method": cell[1], "n_demos": 1, "seed": 0,
              "normalized_score": 0.5, "config": {"disc": {}, "render_substeps": 1}}
    variant = {**record, "config": {"disc": {"reward_form": "logit"}, "render_substeps": 1}}
    control = {**record, "control": "random-video"}
    fixed = {**record, "fixed_horizon": True}
    for other in (variant, control, fixed):
        append_record(other, table, steps_budget=512)
    assert len(load_results(table)) == 3
    assert cell not in finished_cells(table)
    append_record(record, table, steps_budget=512)
    assert finished_cells(table) == {cell}
