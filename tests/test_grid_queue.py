"""The full-budget grid's queue: its order, what it leaves out, and workers that share it.

The workers here run a stand-in for training that returns a synthetic row at once, so
these tests check the queue's bookkeeping, not a run (``compare`` and ``train`` have
their own tests)."""

import shlex
import subprocess
import sys

import pytest

from ifo_kit.compare import cell_dir, grid_cells
from ifo_kit.research.grid_queue import RUN_ORDER, Step, queue, work
from ifo_kit.results import load_results
from ifo_kit.results.full_grid import cell_key
from ifo_kit.runs import run_folder_holder
from synthetic_tables import run as synthetic_row

IP = "InvertedPendulum-v5"
ORDER = (Step((IP,), ("bco",), (10,), (0, 1)), Step((IP,), ("tcn",), (10,), (0,)))


def _keys(cells_or_rows):
    return [cell_key(c) for c in cells_or_rows]


def _row_of(cell, score=0.5, steps=None):
    return synthetic_row(cell.env_id, cell.method, cell.n_demos, cell.seed, score,
                         steps=steps or cell.steps, control=cell.control or None)


def _fake_run(ran, fail=(), steps=None):
    def run(cell, runs_dir, profile):
        ran.append(cell_key(cell))
        if cell_key(cell) in fail:
            raise RuntimeError("the simulator blew up")
        return _row_of(cell, steps=steps)
    return run


def _quiet(_message):
    pass


def test_the_queue_is_the_order_once_each_without_what_is_done_and_asked_before_oracles():
    asked = grid_cells([IP], ["gaifo"], [10], [3], None, "full")
    order = (*ORDER, Step((IP,), ("bco",), (10,), (1, 2)),
             Step((IP,), ("gail",), (10,), (0,), after_asked=True))
    done = {(IP, "bco", 10, 0, "")}
    assert _keys(queue(order, done, asked)) == [
        (IP, "bco", 10, 1, ""), (IP, "tcn", 10, 0, ""), (IP, "bco", 10, 2, ""),
        (IP, "gaifo", 10, 3, ""), (IP, "gail", 10, 0, "")]


def test_a_cells_key_reads_no_control_the_same_however_a_table_spells_it():
    from types import SimpleNamespace

    keys = {cell_key(SimpleNamespace(env_id=IP, method="proprio", n_demos=10.0, seed=1.0,
                                     control=control))
            for control in (None, float("nan"), "")}
    assert keys == {(IP, "proprio", 10, 1, "")}


def test_a_step_of_controls_alone_runs_the_control_at_the_largest_demo_count():
    step = Step((IP,), (), (1, 10), (0,), ("constant-reward",))
    assert _keys(step.cells()) == [(IP, "proprio", 10, 0, "constant-reward")]


@pytest.mark.parametrize("step", RUN_ORDER, ids=lambda s: s.command()[:60])
def test_every_step_of_the_run_order_is_a_compare_command_for_its_cells(step):
    from ifo_kit.cli import build_parser
    from ifo_kit.cli.grid import _grid

    words = shlex.split(step.command().replace("\\\n", " "))
    assert words[0] == "full"
    args = build_parser().parse_args(["compare", "--profile", "full", *words[1:]])
    grid = _grid(args)
    cells = grid_cells(grid["domains"], grid["methods"], grid["demo_counts"],
                       grid["seeds"], grid["steps"], grid["profile"], grid["controls"])
    assert _keys(cells) == _keys(step.cells())


def test_a_worker_runs_the_queue_in_order_into_the_table_and_then_stops(tmp_path):
    table, ran = tmp_path / "grid.csv", []
    rows = work(tmp_path / "runs", table, counted=(), order=ORDER, run=_fake_run(ran),
                log=_quiet)
    expected = [(IP, "bco", 10, 0, ""), (IP, "bco", 10, 1, ""), (IP, "tcn", 10, 0, "")]
    assert ran == expected
    assert _keys(load_results(table).itertuples()) == expected
    assert len(rows) == 3
    # a second worker finds everything counted in the table and runs nothing
    messages = []
    assert work(tmp_path / "runs", table, counted=(), order=ORDER, run=_fake_run(ran),
                log=messages.append) == []
    assert len(ran) == 3
    assert messages == ["the queue is empty"]


def test_what_a_counted_table_holds_is_not_run_again(tmp_path):
    landed = tmp_path / "landed.csv"
    from ifo_kit.results import append_rows

    append_rows([_row_of(ORDER[0].cells()[0])], landed)
    ran = []
    work(tmp_path / "runs", tmp_path / "grid.csv", counted=(landed,), order=ORDER,
         run=_fake_run(ran), log=_quiet)
    assert ran == [(IP, "bco", 10, 1, ""), (IP, "tcn", 10, 0, "")]


def test_max_runs_stops_the_worker_and_the_next_goes_on(tmp_path):
    table, ran = tmp_path / "grid.csv", []
    work(tmp_path / "runs", table, counted=(), order=ORDER, run=_fake_run(ran),
         max_runs=1, log=_quiet)
    assert ran == [(IP, "bco", 10, 0, "")]
    work(tmp_path / "runs", table, counted=(), order=ORDER, run=_fake_run(ran), log=_quiet)
    assert ran == [(IP, "bco", 10, 0, ""), (IP, "bco", 10, 1, ""), (IP, "tcn", 10, 0, "")]


def test_a_cell_another_process_holds_is_passed_over_until_it_lets_go(tmp_path):
    runs = tmp_path / "runs"
    held = ORDER[0].cells()[0]
    folder = cell_dir(runs, *held)
    code = ("import time\nfrom ifo_kit.runs import hold_run_folder\n"
            f"with hold_run_folder({str(folder)!r}):\n"
            "    print('held', flush=True)\n    time.sleep(120)\n")
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        ran, messages = [], []
        work(runs, tmp_path / "grid.csv", counted=(), order=ORDER, run=_fake_run(ran),
             log=messages.append)
        assert ran == [(IP, "bco", 10, 1, ""), (IP, "tcn", 10, 0, "")]
        assert "1 cell(s) held by other workers" in messages[-1]
        assert run_folder_holder(folder).startswith(f"pid {holder.pid} ")
    finally:
        holder.kill()
        holder.wait()
    assert run_folder_holder(folder) is None   # the lock file stays, its holder is gone
    assert run_folder_holder(tmp_path / "nowhere") is None
    work(runs, tmp_path / "grid.csv", counted=(), order=ORDER, run=_fake_run(ran),
         log=_quiet)
    assert ran[-1] == cell_key(held)


def test_a_failed_run_is_recorded_apart_and_not_taken_again(tmp_path):
    runs, table, ran = tmp_path / "runs", tmp_path / "grid.csv", []
    broken = (IP, "bco", 10, 1, "")
    rows = work(runs, table, counted=(), order=ORDER, run=_fake_run(ran, fail={broken}),
                log=_quiet)
    assert ran == [(IP, "bco", 10, 0, ""), broken, (IP, "tcn", 10, 0, "")]
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert broken not in _keys(load_results(table).itertuples())
    failed = load_results(runs / "failed.csv")
    assert _keys(failed.itertuples()) == [broken]
    assert "RuntimeError: the simulator blew up" in failed["error"].iloc[0]
    folder = cell_dir(runs, *ORDER[0].cells()[1])
    assert "the simulator blew up" in (folder / "error.txt").read_text()


def test_a_row_the_tables_do_not_count_does_not_make_a_worker_loop(tmp_path):
    # a row at another budget lands but never counts in Figure 3: each cell runs once
    ran = []
    rows = work(tmp_path / "runs", tmp_path / "grid.csv", counted=(), order=ORDER,
                run=_fake_run(ran, steps=30_000), log=_quiet)
    assert len(rows) == len(ran) == 3
    assert len(set(ran)) == 3


@pytest.mark.parametrize("tail_hours, expected", [
    (1.0, [(IP, "bco", 10, 0, ""), (IP, "bco", 10, 1, "")]),
    (2.5, [(IP, "bco", 10, 0, ""), (IP, "tcn", 10, 0, ""), (IP, "bco", 10, 1, "")]),
], ids=["queue-order", "all-tail"])
def test_a_time_budget_keeps_the_queue_order_until_its_last_hour(tail_hours, expected,
                                                                 tmp_path):
    """Estimates of 1 h, 5 h and 1 h against 2.5 h. With an hour's tail, 1.5 h are left
    after the first cell, so the 5-hour one is taken in the queue's order (it resumes in
    a later sitting). When the whole budget is the tail, it is passed over for the
    shorter one after it, then taken; after it the spent budget stops the worker."""
    hours = {(IP, "bco", 10, 0, ""): 1.0, (IP, "bco", 10, 1, ""): 5.0,
             (IP, "tcn", 10, 0, ""): 1.0}
    now, ran, messages = [0.0], [], []

    def run(cell, runs_dir, profile):
        now[0] += hours[cell_key(cell)] * 3600   # the run takes its estimate
        ran.append(cell_key(cell))
        return _row_of(cell)

    work(tmp_path / "runs", tmp_path / "grid.csv", counted=(), order=ORDER, hours=2.5,
         run=run, hours_of=lambda cell: hours[cell_key(cell)], clock=lambda: now[0],
         log=messages.append, tail_hours=tail_hours)
    assert ran == expected
    assert messages[-1] == "the time budget is spent"


def test_under_a_time_budget_a_cell_with_no_rate_comes_after_those_that_fit(tmp_path):
    ran = []
    work(tmp_path / "runs", tmp_path / "grid.csv", counted=(), order=ORDER, hours=10,
         run=_fake_run(ran), log=_quiet, tail_hours=10,
         hours_of=lambda cell: None if cell.seed == 0 and cell.method == "bco" else 1.0)
    assert ran == [(IP, "bco", 10, 1, ""), (IP, "tcn", 10, 0, ""), (IP, "bco", 10, 0, "")]


def test_the_run_in_progress_is_stopped_when_the_budget_ends_and_not_recorded(tmp_path):
    import time

    messages = []

    def slow(cell, runs_dir, profile):
        time.sleep(30)
        return _row_of(cell)

    start = time.monotonic()
    rows = work(tmp_path / "runs", tmp_path / "grid.csv", counted=(), order=ORDER,
                hours=1 / 3600, run=slow, hours_of=lambda cell: 1.0, log=messages.append)
    assert time.monotonic() - start < 10
    assert rows == []
    assert messages[-1].startswith(f"stopped {IP} bco, 10 demos, seed 0 at the end of the "
                                   "time budget")
    assert not (tmp_path / "grid.csv").exists()
    assert not (tmp_path / "runs" / "failed.csv").exists()


def _checkpoint_at(cell, runs, fraction):
    from ifo_kit.runs import save_checkpoint

    folder = cell_dir(runs, *cell)
    folder.mkdir(parents=True, exist_ok=True)
    save_checkpoint(folder / "checkpoint.pt", {"num_timesteps": int(fraction * cell.steps)})


def test_a_resumed_run_is_priced_by_the_part_its_checkpoint_has_not_reached(tmp_path):
    """Three 5-hour cells against 2 h. The first hour goes to the queue's first cell; in
    the last hour only the one whose checkpoint is at 80% (1 h left) fits, and the
    worker takes it though it is not next in the queue."""
    from ifo_kit.research.grid_queue import hours_left, resumed_fraction

    runs = tmp_path / "runs"
    first, second = ORDER[0].cells()
    resumed = ORDER[1].cells()[0]
    _checkpoint_at(resumed, runs, 0.8)
    assert resumed_fraction(first, runs) == 0.0
    assert resumed_fraction(resumed, runs) == pytest.approx(0.8)
    assert hours_left(resumed, runs, lambda cell: 5.0) == pytest.approx(1.0)
    assert hours_left(resumed, runs, lambda cell: None) is None
    now, ran = [0.0], []

    def run(cell, runs_dir, profile):
        now[0] += 3600
        ran.append(cell_key(cell))
        return _row_of(cell)

    work(runs, tmp_path / "grid.csv", counted=(), order=ORDER, hours=2.0, run=run,
         hours_of=lambda cell: 5.0, clock=lambda: now[0], log=_quiet)
    assert ran == [cell_key(first), cell_key(resumed)]   # not the second: it resumes later


def test_a_bco_checkpoint_is_priced_by_the_time_it_has_spent(tmp_path):
    """BCO's checkpoint counts rounds and epochs, not env steps (it spends those first,
    exploring): half an hour spent of a 2-hour run leaves 1.5 hours."""
    from ifo_kit.research.grid_queue import hours_left, resumed_fraction
    from ifo_kit.runs import save_checkpoint

    cell = ORDER[0].cells()[0]
    assert cell.method == "bco"
    folder = cell_dir(tmp_path, *cell)
    folder.mkdir(parents=True)
    save_checkpoint(folder / "checkpoint.pt", {
        "position": {"round": 0, "stage": "inverse_dynamics", "fit": {"epoch": 9}},
        "env_steps": cell.steps, "wall_seconds": 1800.0})
    assert resumed_fraction(cell, tmp_path, whole_hours=2.0) == pytest.approx(0.25)
    assert resumed_fraction(cell, tmp_path) == 0.0          # no whole run to divide by
    assert hours_left(cell, tmp_path, lambda c: 2.0) == pytest.approx(1.5)
    assert hours_left(cell, tmp_path, lambda c: 0.25) == 0.0   # past its estimate: 0 left


def test_a_resumed_run_says_how_its_part_was_measured(tmp_path):
    """A run measured by env steps never reads "past its estimate", even at 100%; one
    measured by the time it has spent (BCO) does once it has spent its estimate."""
    from ifo_kit.research.grid_queue import Resumed, resume_note, resumed_part
    from ifo_kit.runs import save_checkpoint

    steps_cell = next(c for c in ORDER[1].cells() if c.method != "bco")
    _checkpoint_at(steps_cell, tmp_path, 1.0)
    assert resumed_part(steps_cell, tmp_path) == Resumed(1.0, "env steps")
    assert resume_note(resumed_part(steps_cell, tmp_path)) == "resumes at 100%"

    bco_cell = ORDER[0].cells()[0]
    folder = cell_dir(tmp_path, *bco_cell)
    folder.mkdir(parents=True)
    save_checkpoint(folder / "checkpoint.pt", {"env_steps": bco_cell.steps,
                                               "wall_seconds": 3 * 3600.0})
    assert resumed_part(bco_cell, tmp_path, whole_hours=2.0) == Resumed(1.0, "time spent")
    assert resume_note(Resumed(1.0, "time spent")) == "resumes past its estimate"
    assert resume_note(Resumed(0.5, "time spent")) == "resumes at 50%"
    assert resumed_part(bco_cell, tmp_path) == Resumed(0.0, None)   # no whole run to divide


def test_an_unreadable_checkpoint_prices_the_run_whole(tmp_path):
    from ifo_kit.research.grid_queue import resumed_fraction

    cell = ORDER[0].cells()[0]
    folder = cell_dir(tmp_path, *cell)
    folder.mkdir(parents=True)
    (folder / "checkpoint.pt").write_bytes(b"half a file")
    assert resumed_fraction(cell, tmp_path) == 0.0


def test_the_dry_run_lists_the_cells_still_to_run(tmp_path, capsys):
    from ifo_kit.cli import main
    from ifo_kit.research.grid_queue import asked_cells, counted_cells
    from ifo_kit.results.full_grid import FULL_BUDGET_TABLE

    table = tmp_path / "grid.csv"
    assert main(["grid-worker", "--runs", str(tmp_path / "runs"), "--table", str(table),
                 "--dry-run"]) == 0
    tables = [FULL_BUDGET_TABLE]
    expected = queue(done=counted_cells(tables), asked=asked_cells(tables))
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].startswith(f"{len(expected)} cells still to run, about ")
    assert len(lines) == len(expected) + 1
    assert not (tmp_path / "runs").exists()


def test_the_dry_run_prices_a_resumed_cell_by_what_is_left_and_marks_the_too_long(
        tmp_path, capsys):
    from ifo_kit.cli import main
    from ifo_kit.research.grid_queue import asked_cells, cell_hours, counted_cells
    from ifo_kit.results.full_grid import FULL_BUDGET_TABLE

    tables = [FULL_BUDGET_TABLE]
    expected = queue(done=counted_cells(tables), asked=asked_cells(tables))
    runs = tmp_path / "runs"
    _checkpoint_at(expected[0], runs, 0.5)
    whole = cell_hours(tables)(expected[0])
    assert main(["grid-worker", "--runs", str(runs), "--table", str(tmp_path / "grid.csv"),
                 "--dry-run", "--hours", "0.001"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert "(resumes at 50%; longer than --hours)" in lines[0]
    assert f"{whole / 2:5.2f} h" in lines[0]
    assert "resumes" not in lines[1]
    assert lines[-1].endswith(f"; {len(expected)} longer than --hours 0.001, which a "
                              "worker passes over in the last hour of its budget for one "
                              "that fits")


def test_the_dry_run_says_a_bco_run_past_its_estimate_is_past_it(tmp_path, capsys,
                                                                  monkeypatch):
    """BCO is priced by the time it has spent: one past its whole estimate (here 3 of
    2 hours) has no percentage to resume at."""
    from ifo_kit.cli import main
    from ifo_kit.research import grid_queue
    from ifo_kit.results.full_grid import FULL_BUDGET_TABLE
    from ifo_kit.runs import save_checkpoint

    tables = [FULL_BUDGET_TABLE]
    expected = queue(done=grid_queue.counted_cells(tables),
                     asked=grid_queue.asked_cells(tables))
    k, cell = next((k, c) for k, c in enumerate(expected) if c.method == "bco")
    monkeypatch.setattr(grid_queue, "cell_pricer", lambda tables: lambda c: (2.0, "own"))
    folder = cell_dir(tmp_path / "runs", *cell)
    folder.mkdir(parents=True)
    save_checkpoint(folder / "checkpoint.pt", {
        "position": {"round": 1, "stage": "policy", "fit": {"epoch": 3}},
        "env_steps": cell.steps, "wall_seconds": 3 * 3600.0})
    assert main(["grid-worker", "--runs", str(tmp_path / "runs"), "--table",
                 str(tmp_path / "grid.csv"), "--dry-run"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert "(resumes past its estimate)" in lines[k] and " 0.00 h" in lines[k]
    assert "resumes" not in lines[k - 1] + lines[(k + 1) % len(expected)]


def test_the_command_line_passes_its_budget_and_counts_what_ran(tmp_path, capsys,
                                                                 monkeypatch):
    from ifo_kit.cli import main
    from ifo_kit.research import grid_queue

    asked = {}

    def fake_work(runs_dir, table, **options):
        asked.update(options, runs_dir=runs_dir, table=table)
        return [{"status": "ok"}, {"status": "failed"}]

    monkeypatch.setattr(grid_queue, "work", fake_work)
    assert main(["grid-worker", "--runs", str(tmp_path / "runs"), "--table",
                 str(tmp_path / "grid.csv"), "--hours", "0.5", "--max-runs", "2"]) == 1
    assert (asked["hours"], asked["max_runs"]) == (0.5, 2)
    assert str(asked["runs_dir"]) == str(tmp_path / "runs")
    out = capsys.readouterr().out
    assert out.strip().endswith(f"2 runs, 1 failed; rows in {tmp_path / 'grid.csv'}")


def test_a_budget_that_ends_inside_a_failing_cleanup_stops_the_run_not_fails_it(tmp_path):
    """The budget's alarm can land inside ``torch.save``, whose zip writer then raises a
    RuntimeError of its own: the worker stops there as at any other point, and records
    no failure."""
    from ifo_kit.research.grid_queue import TimeBudgetSpent

    def run(cell, where, profile):
        try:
            raise TimeBudgetSpent
        finally:
            raise RuntimeError("unexpected pos 2090 vs 2037")   # the writer's cleanup

    messages = []
    rows = work(tmp_path / "runs", tmp_path / "grid.csv", counted=(), order=ORDER,
                hours=1.0, run=run, hours_of=lambda cell: 0.5, log=messages.append)
    assert rows == [] and messages[-1].startswith("stopped"), messages
    assert not (tmp_path / "runs" / "failed.csv").exists()
