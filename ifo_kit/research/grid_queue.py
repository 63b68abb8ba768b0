"""The full-budget grid as one queue: its run order, the cells still to run, and a worker
that runs them one at a time into the committed table.

Several workers (one per core) walk the same queue: :data:`RUN_ORDER`, with the seeds
that ``results.full_grid.seeds_to_add`` asks for beyond it. Each worker takes the first
cell that the committed tables do not count yet (``results.full_grid.figure3_rows``) and
that no other worker holds (its run folder's lock), runs it, appends its row to the
table, and looks again. A worker appends a cell's row before it lets the folder go. So two workers
never run one cell, or record it twice.

What is done is read from the committed table, not from the run folders. A lost run
folder therefore loses only the run that was in progress in it. A killed worker's cell
resumes exactly where it stopped when a worker next takes it (the run's checkpoint).
"""

from __future__ import annotations

import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from ifo_kit.compare import Cell, cell_dir, failed_row, grid_cells, run_cell
from ifo_kit.results import append_rows, record_to_row
from ifo_kit.results.records import demos_label
from ifo_kit.results.full_grid import (FULL_BUDGET_TABLE, FULL_GRID_TABLE, cell_key,
                                       figure3_rows, full_budget_runs, seeds_to_add)

#: how near the end of its time budget (hours) a worker takes first the cells that finish
#: within what is left; before it, the queue's order rules, the decisive cells first
TAIL_HOURS = 1.0

IP, MC = "InvertedPendulum-v5", "MountainCarContinuous-v0"
IDP, HOPPER = "InvertedDoublePendulum-v5", "Hopper-v5"
WALKER, CHEETAH = "Walker2d-v5", "HalfCheetah-v5"
ALL = (MC, IP, IDP, HOPPER, WALKER, CHEETAH)
BASELINES, ORACLES = ("gaifo", "bco", "tcn"), ("gail", "gaifo-state")
SEEDS = (0, 1, 2)
MORE_SEEDS = (3, 4)


@dataclass(frozen=True)
class Step:
    """One line of the run order: the grid ``compare`` runs for these options.

    ``methods=()`` with ``controls`` is a step of controls alone; a control's run uses
    the largest of ``demos`` (``compare.grid_cells``). ``why`` is the comment shown above
    the line in the run order. A step ``after_asked`` runs after the seeds that
    ``seeds_to_add`` asks for (:func:`queue`), the others before them.
    """
    envs: tuple[str, ...]
    methods: tuple[str, ...]
    demos: tuple[int, ...]
    seeds: tuple[int, ...]
    controls: tuple[str, ...] = ()
    why: str = ""
    after_asked: bool = False

    def cells(self, profile: str = "full") -> list[Cell]:
        """Its cells at the profile's budget, in ``compare``'s order."""
        return grid_cells(self.envs, self.methods, self.demos, self.seeds, None, profile,
                          self.controls)

    def command(self, width: int = 90) -> str:
        """The step as a ``full`` command (``full`` = ``python -m ifo_kit compare
        --profile full``), its lines continued with a backslash past ``width``."""
        seeds = (f"{self.seeds[0]}-{self.seeds[-1]}" if len(self.seeds) > 1
                 and list(self.seeds) == list(range(self.seeds[0], self.seeds[-1] + 1))
                 else " ".join(map(str, self.seeds)))
        groups = [["full"], ["--env", *self.envs], ["--methods", *self.methods],
                  ["--demos", *map(str, self.demos)]]
        if self.controls:
            groups.append(["--controls", *self.controls])
        groups.append(["--seeds", seeds])
        lines, line = [], ""
        for group in groups:   # break before an option, inside one only if it is too long
            text = " ".join(group)
            if line.strip() not in ("", "full") and len(line) + 1 + len(text) > width - 2:
                lines.append(line + " \\")
                line = "   "
            for word in group:
                if line.strip() and len(line) + 1 + len(word) > width - 2:
                    lines.append(line + " \\")
                    line = "   "
                line = f"{line} {word}" if line else word
        return "\n".join(lines + [line])


#: the grid's plan, in the order it runs (the landed steps kept, to show the whole plan)
RUN_ORDER: tuple[Step, ...] = (
    Step(ALL, ("proprio",), (10,), SEEDS, why="the method with 10 demos: its earlier "
         "full-budget runs (full_budget.csv) and Figure 4's first seeds"),
    Step((IP,), ("gaifo",), (10,), SEEDS, why="Figure 4's first seeds of GAIfO"),
    Step((IP,), ("bco", "tcn"), (10,), SEEDS, ("constant-reward",)),
    Step((IP,), ORACLES, (10,), SEEDS),
    Step((IP, MC, IDP, HOPPER, CHEETAH), ("proprio",), (1,), SEEDS,
         why='"more demos help" first: the method with 1 demo decides it'),
    Step((WALKER,), ("proprio",), (1,), (0, 1)),
    Step((HOPPER,), ("gaifo", "tcn"), (10,), (0,),
         why="one seed of two baselines on Hopper: what a locomotion run of each costs"),
    Step((HOPPER, MC), ("proprio",), (1, 10), MORE_SEEDS,
         why='seeds 3-4 of the method where 3 a side left "more demos help" undecided'),
    Step((MC,), BASELINES, (10, 1), SEEDS,
         why="the cheap baselines first: MountainCar's pairs are final once a baseline has "
         "its 3 seeds (the method has 5 there)"),
    Step((IP,), BASELINES, (1,), SEEDS),
    Step(ALL, (), (10,), SEEDS, ("constant-reward",),
         why="the survival line of every panel, to 3 seeds"),
    Step((HOPPER, CHEETAH, WALKER, IDP), ("bco", "tcn", "gaifo"), (10,), SEEDS,
         why="the baselines at 1M with 10 demos (BCO, the cheapest, first), on the domains "
         "where the method is above its survival level first"),
    Step((WALKER,), ("proprio",), (1,), (2,), why="Walker2d's third 1-demo seed"),
    Step((CHEETAH, IDP), ("proprio",), (1, 10), MORE_SEEDS,
         why="the method's seeds 3-4 that its undecidable cells ask for"),
    Step((HOPPER, CHEETAH, WALKER, IDP), ("bco", "tcn", "gaifo"), (1,), SEEDS,
         why="the baselines at 1M with 1 demo"),
    Step(ALL, ORACLES, (10, 1), SEEDS, after_asked=True,
         why="the oracles last, since no claim reads them: GAIL and state-only GAIfO"),
)


def counted_cells(tables: Iterable = (FULL_BUDGET_TABLE, FULL_GRID_TABLE)) -> set[tuple]:
    """The cells (``results.full_grid.cell_key``) that the Figure-3 rows of ``tables``
    count."""
    tables = [t for t in tables if Path(t).exists()]
    if not tables:
        return set()
    return {cell_key(r) for r in figure3_rows(full_budget_runs(*tables)).itertuples()}


def asked_cells(tables: Iterable = (FULL_BUDGET_TABLE, FULL_GRID_TABLE),
                profile: str = "full") -> list[Cell]:
    """The cells of the seeds that ``seeds_to_add`` asks for in ``tables`` (the bars
    whose comparison is undecidable at 3 seeds a side)."""
    tables = [t for t in tables if Path(t).exists()]
    if not tables:
        return []
    cells = []
    for bar in seeds_to_add(full_budget_runs(*tables)):
        cells += grid_cells([bar["env_id"]], [bar["method"]], [bar["n_demos"]],
                            list(range(bar["seeds"], bar["planned"])), None, profile)
    return cells


def queue(order: Iterable[Step] = RUN_ORDER, done: set | None = None,
          asked: Iterable[Cell] = (), profile: str = "full") -> list[Cell]:
    """The cells still to run, in order: the steps of ``order``, ``asked`` (the seeds
    ``seeds_to_add`` asks for) before the first step ``after_asked``; each cell once,
    leaving out those in ``done`` (``results.full_grid.cell_key``s)."""
    done = set(done or ())
    order, asked = list(order), list(asked)
    first = [s for s in order if not s.after_asked]
    last = [s for s in order if s.after_asked]
    seen, cells = set(), []
    for cell in ([c for step in first for c in step.cells(profile)] + asked
                 + [c for step in last for c in step.cells(profile)]):
        key = cell_key(cell)
        if key not in done and key not in seen:
            seen.add(key)
            cells.append(cell)
    return cells


def train_cell(cell: Cell, runs_dir, profile: str = "full", progress: bool = False) -> dict:
    """Run (or resume, or read back) one cell in ``runs_dir``; returns its table row."""
    record = run_cell(*cell[:5], runs_dir, profile, progress=progress, control=cell.control)
    return record_to_row(record, cell.steps)


def cell_pricer(tables: Iterable = (FULL_BUDGET_TABLE, FULL_GRID_TABLE)) -> Callable:
    """``cell -> (CPU hours of one whole run, "own" | "extrapolated" | None)``, as the
    grid page's cost table estimates it from the Figure-3 rows of ``tables``
    (:func:`run_rates`, :func:`estimated_hours`)."""
    tables = [t for t in tables if Path(t).exists()]
    mean, ratio = run_rates(figure3_rows(full_budget_runs(*tables))) if tables else ({}, {})

    def price(cell: Cell) -> tuple[float | None, str | None]:
        return estimated_hours(cell.env_id, cell.control or cell.method, mean, ratio)
    return price


def cell_hours(tables: Iterable = (FULL_BUDGET_TABLE, FULL_GRID_TABLE)) -> Callable:
    """``cell -> CPU hours`` of one whole run of the cell (``None`` where no rate is
    known): :func:`cell_pricer` without the way it was priced."""
    price = cell_pricer(tables)
    return lambda cell: price(cell)[0]


class Resumed(NamedTuple):
    """Where a resumed run starts (:func:`resumed_part`).

    ``fraction``: the part of the run its checkpoint holds, in [0, 1].
    ``measured_by``: ``"env steps"`` (the checkpoint's ``num_timesteps`` over the
    cell's), ``"time spent"`` (its ``wall_seconds`` over one whole run's hours, capped
    at 1 when it has spent more) or ``None`` (no readable checkpoint: 0)."""

    fraction: float
    measured_by: str | None


def resumed_part(cell: Cell, runs_dir, whole_hours: float | None = None) -> Resumed:
    """The part of the cell's run that its run folder's checkpoint already holds, and
    how it was measured.

    A run that counts env steps (``num_timesteps``: the method, GAIfO, TCN, the
    controls) is that far through its cell's env steps. BCO spends its env steps
    first, exploring, and most of its hours after, fitting; its checkpoint counts
    rounds and epochs instead, so its part is the time the checkpoint has spent
    (``wall_seconds``) over ``whole_hours``, one whole run's hours (0 without them).
    0 without a checkpoint, and for one that cannot be read (the run says why when it
    is taken)."""
    from ifo_kit.runs import CheckpointError, load_checkpoint

    path = cell_dir(runs_dir, *cell) / "checkpoint.pt"
    if not path.exists():
        return Resumed(0.0, None)
    try:
        state = load_checkpoint(path)
    except CheckpointError:
        return Resumed(0.0, None)
    if not isinstance(state, dict):
        return Resumed(0.0, None)
    if "num_timesteps" in state:
        done, how = float(state["num_timesteps"]) / cell.steps, "env steps"
    elif "wall_seconds" in state and whole_hours:
        done, how = float(state["wall_seconds"]) / (whole_hours * 3600), "time spent"
    else:
        return Resumed(0.0, None)
    return Resumed(min(max(done, 0.0), 1.0), how)


def resumed_fraction(cell: Cell, runs_dir, whole_hours: float | None = None) -> float:
    """:func:`resumed_part`'s fraction alone, in [0, 1]."""
    return resumed_part(cell, runs_dir, whole_hours).fraction


def resume_note(part: Resumed) -> str:
    """Where a resumed run starts, in words (``part``: :func:`resumed_part`):
    "resumes at 54%". A run measured by the time it has spent (BCO) that has spent its
    whole estimate reads "resumes past its estimate" (priced at 0 hours left, though
    its fitting is not done); a run measured by env steps never passes 100%."""
    if part.measured_by == "time spent" and part.fraction >= 1.0:
        return "resumes past its estimate"
    return f"resumes at {part.fraction:.0%}"


def part_left(whole: float | None, done: float) -> float | None:
    """CPU hours left of a run priced ``whole`` hours (None: no rate) once the fraction
    ``done`` (0..1, :func:`resumed_fraction`) of it has run."""
    return None if whole is None else whole * (1.0 - done)


def hours_left(cell: Cell, runs_dir, hours_of: Callable) -> float | None:
    """CPU hours still to run for ``cell``: ``hours_of(cell)`` (a whole run) less the
    part its checkpoint has reached (:func:`part_left`)."""
    whole = hours_of(cell)
    return part_left(whole, resumed_fraction(cell, runs_dir, whole))


def work(runs_dir, table=FULL_GRID_TABLE, counted: Iterable = (FULL_BUDGET_TABLE,),
         order: Iterable[Step] = RUN_ORDER, profile: str = "full",
         max_runs: int | None = None, hours: float | None = None,
         run: Callable | None = None, progress: bool = False,
         log: Callable[[str], None] = print, hours_of: Callable | None = None,
         clock: Callable[[], float] = time.monotonic,
         tail_hours: float = TAIL_HOURS) -> list[dict]:
    """Run the queue's cells one at a time until none is left to take; returns the rows.

    Args:
        runs_dir: where the run folders are (``compare.cell_dir``); keep it outside the
            checkout.
        table: the table a finished run's row is appended to; it and ``counted`` say what
            is done.
        max_runs: stop after this many runs (default: when the queue is empty).
        hours: a time budget (wall-clock hours from now). A worker takes the cells in
            the queue's order, since every run resumes from its checkpoint (a 1M run on
            the slower domains is longer than a sitting). In the last ``tail_hours`` of
            the budget it takes first the cells expected to finish within what is left,
            by ``hours_of`` (default :func:`cell_hours` of the tables, one run beside
            one other) times the part of the run its checkpoint has not reached
            (:func:`hours_left`): there it passes over a long cell for a shorter one
            further down the queue, so that the hour lands a row, and takes the first
            cell still when none would finish. When the budget ends it stops the run in
            progress (the run keeps its last checkpoint) and the worker returns.
        run: ``(cell, runs_dir, profile) -> row``; default :func:`train_cell`, with a
            training progress bar if ``progress``.
        clock: seconds, for the time budget (a test passes a fake one).
        tail_hours: how near the budget's end a worker prefers a cell that finishes.

    A cell another worker holds is passed over; a cell whose run raised is recorded in
    ``runs_dir/failed.csv`` (its traceback in its folder's ``error.txt``) and not taken
    again by this worker. So is a cell whose row the tables still do not count (a row
    of another budget, say), so a worker never loops on one cell.
    """
    from ifo_kit.runs import RunFolderBusy, hold_run_folder

    run = run or (lambda cell, where, prof: train_cell(cell, where, prof, progress))
    tables = [*counted, table]
    deadline = None if hours is None else clock() + hours * 3600
    taken: set[tuple] = set()
    rows: list[dict] = []
    while max_runs is None or len(rows) < max_runs:
        done = counted_cells(tables)
        todo = [c for c in queue(order, done, asked_cells(tables, profile), profile)
                if cell_key(c) not in taken]
        estimate = None if deadline is None else (hours_of or cell_hours(tables))
        if deadline is not None:
            if clock() >= deadline:
                log("the time budget is spent")
                return rows
            if deadline - clock() <= tail_hours * 3600:
                fits = [c for c in todo if _fits(hours_left(c, runs_dir, estimate),
                                                clock(), deadline)]
                todo = fits + [c for c in todo if c not in fits]   # a long one resumes later
        busy = 0
        for cell in todo:
            folder = cell_dir(runs_dir, *cell)
            try:
                with hold_run_folder(folder):
                    if cell_key(cell) in counted_cells(tables):
                        taken.add(cell_key(cell))
                        continue   # another worker landed it since we looked
                    taken.add(cell_key(cell))
                    log(f"running {describe(cell)} in {folder}")
                    try:
                        with _stop_at(deadline, clock):
                            row = _run_one(run, cell, runs_dir, profile, folder)
                    except TimeBudgetSpent:
                        log(f"stopped {describe(cell)} at the end of the time budget; it "
                            "resumes from its checkpoint when a worker next takes it")
                        return rows
                    append_rows([row], table if row["status"] == "ok"
                                else Path(runs_dir) / "failed.csv")
                    log(f"{describe(cell)}: {row['status']}, normalised score "
                        f"{row.get('normalized_score')}")
                    rows.append(row)
            except RunFolderBusy:
                busy += 1
                continue
            break
        else:
            log("the queue is empty" if not busy else
                f"nothing left to take: {busy} cell(s) held by other workers")
            return rows
    return rows


class TimeBudgetSpent(BaseException):
    """Raised in a run when the worker's time budget ends (not an ``Exception``, so that
    the run is not recorded as failed)."""


def _fits(need: float | None, now: float, deadline: float) -> bool:
    return need is not None and now + need * 3600 <= deadline


@contextmanager
def _stop_at(deadline: float | None, clock: Callable[[], float]) -> Iterator[None]:
    """Raise :class:`TimeBudgetSpent` in the body when ``deadline`` (on ``clock``) comes,
    by a real-time alarm (main thread only; no alarm without a deadline)."""
    if deadline is None or threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        raise TimeBudgetSpent

    previous = signal.signal(signal.SIGALRM, stop)
    signal.setitimer(signal.ITIMER_REAL, max(deadline - clock(), 0.001))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _stopped_inside(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while a :class:`TimeBudgetSpent` unwound: the budget
    ended inside code whose cleanup then failed (``torch.save``'s zip writer does)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, TimeBudgetSpent):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _run_one(run: Callable, cell: Cell, runs_dir, profile: str, folder: Path) -> dict:
    try:
        return run(cell, runs_dir, profile)
    except Exception as exc:  # recorded, and the worker goes on with the next cell
        if _stopped_inside(exc):
            raise TimeBudgetSpent from exc   # the budget's end, not the run's failure
        from ifo_kit.files import atomic_write_text

        atomic_write_text(folder / "error.txt", traceback.format_exc())
        return failed_row(cell, profile, exc)


def describe(cell: Cell) -> str:
    """A cell in words, e.g. "Hopper-v5 gaifo, 10 demos, seed 0"."""
    what = (f"{cell.control} control" if cell.control
            else f"{cell.method}, {demos_label(cell.n_demos)}")
    return f"{cell.env_id} {what}, seed {cell.seed}"


def run_order_block() -> str:
    """The run order as the grid page shows it: how to start a worker, then every step
    as a ``full`` line under its comment."""
    lines = ["```bash",
             "# GRID: a folder outside the checkout for the run folders. Start one worker per",
             "# core; each appends every finished row to ifo_kit/results/full_grid.csv:",
             "python -m ifo_kit grid-worker --runs GRID/runs",
             "# (--dry-run lists the cells still to run.) The plan, in the order the workers",
             "# take it; a step alone is the compare command",
             "full() { python -m ifo_kit compare --profile full --out GRID/runs \\",
             "    --results ifo_kit/results/full_grid.csv \"$@\"; }"]
    for step in RUN_ORDER:
        if step.after_asked:
            lines += _comment("then the seeds beyond 0-2 that results.full_grid.seeds_to_add "
                              "asks for, where 3 seeds a side leave a comparison undecidable")
        if step.why:
            lines += _comment(step.why)
        lines.append(step.command())
    return "\n".join(lines + ["```"])


def _comment(text: str, width: int = 90) -> list[str]:
    out, line = [], "#"
    for word in text.split():
        if len(line) + 1 + len(word) > width:
            out.append(line)
            line = "#"
        line += " " + word
    return out + [line]


def hours_a_run(rows) -> dict[tuple, list[float]]:
    """{(env_id, method or control): the CPU hours of each of its ``rows``}."""
    hours: dict[tuple, list[float]] = {}
    for r in rows.itertuples():
        hours.setdefault((r.env_id, r.control or r.method), []).append(
            float(r.wall_seconds) / 3600)
    return hours


def run_rates(rows) -> tuple[dict[tuple, float], dict[str, float]]:
    """What a run of the grid costs, from landed ``rows`` (``env_id``, ``method``,
    ``control``, ``wall_seconds``).

    Returns:
        ``mean``: {(env_id, method or control): mean CPU hours a run}; ``ratio``:
        {method or control: over the domains where it and the method (``proprio``) both
        landed, the sum of its hours a run over the sum of the method's}. Pooled, not a
        mean of per-domain ratios: a cheap domain, where a fixed cost per run looms
        large, does not move the ratio that prices the expensive domains' runs.
    """
    mean = {key: sum(v) / len(v) for key, v in hours_a_run(rows).items()}
    pooled: dict[str, list[float]] = {}
    for (env_id, name), h in mean.items():
        if name != "proprio" and (env_id, "proprio") in mean:
            sums = pooled.setdefault(name, [0.0, 0.0])
            sums[0] += h
            sums[1] += mean[(env_id, "proprio")]
    return mean, {name: own / method for name, (own, method) in pooled.items()}


def estimated_hours(env_id: str, name: str, mean: dict, ratio: dict):
    """CPU hours of one more run of ``name`` (a method or control) on ``env_id``, from
    :func:`run_rates`: ``(hours, "own")`` at its own mean there; ``(hours,
    "extrapolated")`` as its ratio times the method's mean there; ``(None, None)`` where
    neither is known."""
    if (env_id, name) in mean:
        return mean[(env_id, name)], "own"
    if name in ratio and (env_id, "proprio") in mean:
        return ratio[name] * mean[(env_id, "proprio")], "extrapolated"
    return None, None
