"""A tiny grid on embedded local Ray: two runs, a rerun that skips them, a failing run."""

import pytest

from ifo_kit.results import load_results
from ifo_kit.sweep import parse_seeds, sweep

ray = pytest.importorskip("ray")


def test_parse_seeds():
    assert parse_seeds(["0-2", "7"]) == [0, 1, 2, 7]
    assert parse_seeds(["3,5"]) == [3, 5]


@pytest.mark.slow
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
    from ifo_kit.compare import Cell, finished_cells
    from ifo_kit.results import append_record

    table = tmp_path / "results.csv"
    cell = Cell("InvertedPendulum-v5", "proprio", 1, 0, 512)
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
    assert finished_cells(table) == {cell, cell._replace(control="random-video")}


def test_a_run_with_method_options_is_its_own_cell_row_and_folder(tmp_path):
    from ifo_kit.compare import Cell, cell_dir, finished_cells, grid_variants
    from ifo_kit.results import append_record

    table = tmp_path / "results.csv"
    cell = Cell("InvertedPendulum-v5", "tcn", 10, 0, 512)
    record = {"env_id": cell.env_id, "method": "tcn", "n_demos": 10, "seed": 0,
              "normalized_score": 0.5, "config": {"method_options": {"tcn_steps": 100}}}
    append_record(record, table, steps_budget=512)
    variants = grid_variants({"tcn": {"tcn_steps": 100}, "bco": {}})
    assert variants == {"tcn": "tcn_steps=100", "bco": ""}
    assert load_results(table)["variant"].tolist() == ["tcn_steps=100"]
    assert cell not in finished_cells(table)  # not the default run
    assert finished_cells(table, variants) == {cell}
    assert cell not in finished_cells(table, grid_variants({"tcn": {"tcn_steps": 50}}))
    # its own folder, so it never reads back the default run's result.json
    assert cell_dir("runs", *cell, "tcn_steps=100") != cell_dir("runs", *cell)
    assert cell_dir("runs", *cell, "net_arch=64/64").parent == cell_dir("runs", *cell).parent
    with pytest.raises(ValueError, match="gaifo has no options"):
        grid_variants({"gaifo": {"tcn_steps": 100}})
    with pytest.raises(ValueError, match="unknown TCNOptions key"):
        grid_variants({"tcn": {"tcn_step": 100}})


def test_the_lesson_budget_is_per_domain_and_steps_override_it():
    from ifo_kit.compare import grid_cells

    cells = grid_cells(["InvertedPendulum-v5", "MountainCarContinuous-v0", "Hopper-v5"],
                       ["proprio"], [10], [0], None, "full", budget="lesson")
    assert [c.steps for c in cells] == [30_000, 100_000, 200_000]
    profile = grid_cells(["InvertedPendulum-v5"], ["proprio"], [10], [0], None, "full")
    assert profile[0].steps == 100_000  # the full profile's imitation budget
    fixed = grid_cells(["Hopper-v5"], ["proprio"], [10], [0], 4096, "full", budget="lesson")
    assert fixed[0].steps == 4096
    with pytest.raises(ValueError, match="unknown budget 'huge'"):
        grid_cells(["Hopper-v5"], ["proprio"], [10], [0], None, "full", budget="huge")


def test_controls_add_one_cell_per_domain_and_seed_with_the_largest_demo_count():
    from ifo_kit.compare import grid_cells

    cells = grid_cells(["Hopper-v5", "Walker2d-v5"], ["gaifo", "bco"], [1, 10], [0, 1],
                       None, "full", controls=["constant-reward"], budget="lesson")
    controls = [c for c in cells if c.control]
    assert len(cells) == 2 * 2 * 2 * 2 + 2 * 2
    assert {(c.env_id, c.seed) for c in controls} == {(d, s) for d in ("Hopper-v5", "Walker2d-v5")
                                                      for s in (0, 1)}
    assert all(c.method == "proprio" and c.n_demos == 10 and c.control == "constant-reward"
               for c in controls)
    alone = grid_cells(["Hopper-v5"], [], [10], [0, 1], None, "full",
                       controls=["constant-reward"], budget="lesson")
    assert [(c.method, c.control, c.seed) for c in alone] == [
        ("proprio", "constant-reward", 0), ("proprio", "constant-reward", 1)]
    with pytest.raises(ValueError, match="the grid is empty: no methods"):
        grid_cells(["Hopper-v5"], [], [10], [0], None, "full")
    with pytest.raises(ValueError, match="unknown control"):
        grid_cells(["Hopper-v5"], ["proprio"], [1], [0], None, "full", controls=["alive"])


def test_a_control_cell_runs_the_control_and_its_row_says_so(tmp_path):
    """One grid, the method's cell and a constant-reward control's, 3 evaluation episodes."""
    from ifo_kit.compare import finished_cells, run_grid
    from ifo_kit.results import load_results

    table = tmp_path / "results.csv"
    rows = run_grid(["InvertedPendulum-v5"], ["proprio"], [1], [0], 512, str(table),
                    str(tmp_path / "runs"), "quick", progress=False,
                    controls=["constant-reward"], eval_episodes=3)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert [int(r["eval_episodes"]) for r in rows] == [3, 3]
    assert [r["control"] for r in rows] == ["", "constant-reward"]
    assert load_results(table)["control"].tolist() == ["", "constant-reward"]
    assert {c.control for c in finished_cells(table)} == {"", "constant-reward"}
    assert (tmp_path / "runs" / "InvertedPendulum-v5"
            / "constant-reward_proprio_demos1_seed0_steps512" / "result.json").exists()
    # rerun: both cells are done, nothing runs again
    assert run_grid(["InvertedPendulum-v5"], ["proprio"], [1], [0], 512, str(table),
                    str(tmp_path / "runs"), "quick", progress=False,
                    controls=["constant-reward"]) == []


def test_the_plan_counts_done_and_remaining_cells_per_domain_and_method(tmp_path):
    from ifo_kit.compare import grid_cells, grid_plan
    from ifo_kit.results import append_record

    table = tmp_path / "results.csv"
    record = {"env_id": "Hopper-v5", "method": "proprio", "n_demos": 10, "seed": 1,
              "normalized_score": 0.3, "config": {"disc": {}, "render_substeps": 1}}
    append_record(record, table, steps_budget=200_000)
    append_record({**record, "control": "constant-reward", "seed": 0}, table,
                  steps_budget=200_000)
    cells = grid_cells(["Hopper-v5"], ["proprio"], [1, 10], [0, 1], None, "full",
                       controls=["constant-reward"], budget="lesson")
    plan = grid_plan(cells, table).set_index("run")
    assert plan.loc["proprio", ["cells", "done", "todo"]].tolist() == [4, 1, 3]
    assert plan.loc["proprio", "to run (seed/demos)"] == "0/1d 1/1d 0/10d"
    assert plan.loc["constant-reward: proprio", ["cells", "done", "todo"]].tolist() == [2, 1, 1]
    assert plan.loc["constant-reward: proprio", "to run (seed/demos)"] == "1"


@pytest.mark.slow
def test_a_finer_curve_is_its_own_folder_and_leaves_the_run_unchanged(tmp_path):
    """Curve points are evaluated on their own envs and seeds: a run with 8 points and
    one with 2 learn the same policy, and agree on every point they share."""
    from ifo_kit.compare import run_cell

    runs = tmp_path / "runs"
    fine, coarse = (run_cell("InvertedPendulum-v5", "proprio", 2, 0, 4096, runs, "quick",
                             curve_points=points, eval_episodes=5) for points in (8, 2))
    assert len(fine["learning_curve"]) == 8 and len(coarse["learning_curve"]) == 2
    assert fine["return_mean"] == coarse["return_mean"]
    shared = {p["iteration"]: p["true_return"] for p in coarse["learning_curve"]}
    assert shared == {p["iteration"]: p["true_return"] for p in fine["learning_curve"]
                      if p["iteration"] in shared}
    assert sorted(d.name for d in (runs / "InvertedPendulum-v5").iterdir()) == [
        "proprio_demos2_seed0_steps4096_curve2", "proprio_demos2_seed0_steps4096_curve8"]
