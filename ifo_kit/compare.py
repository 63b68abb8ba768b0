"""The comparison grid, run in one process: every (domain, method, demos, seed) cell is a
``train_imitator`` run whose record is appended to one results table.

Resumable: a cell whose ``result.json`` exists is not rerun (its row is added if the table
lacks it). A failing cell is recorded with ``status="failed"`` and its error, and the grid
goes on. A domain's demos are recorded from the shipped expert (seeds 100000+); a cell
with n demos uses the first n, so more demos always extend fewer.
"""

from __future__ import annotations

import json
import re
import traceback
from pathlib import Path
from typing import NamedTuple

from ifo_kit.results import append_rows, load_results, record_to_row
from ifo_kit.runs import atomic_write_text

#: a grid's budget per domain: the profile's imitation budget, or ``DomainSpec.lesson_steps``
BUDGETS = ("profile", "lesson")


def parse_seeds(specs) -> list[int]:
    """Seeds from ranges and lists: ``["0-2", "7"]`` -> [0, 1, 2, 7], ``["3,5"]`` -> [3, 5];
    a range includes both ends; repeated seeds are kept once, in first-seen order.

    Raises:
        ValueError: an empty range (``5-2``), a malformed part (``0-1-2``, ``x``), a
            negative seed, or no seed at all.
    """
    seeds: list[int] = []
    for part in (p.strip() for spec in specs for p in str(spec).split(",")):
        if not part:
            continue
        bounds = part.split("-")
        if len(bounds) > 2 or not all(b.isdigit() for b in bounds):
            raise ValueError(f"bad seed {part!r}: use a non-negative integer (7), a range "
                             "(0-9) or a list (0,3,7)")
        lo, hi = int(bounds[0]), int(bounds[-1])
        if hi < lo:
            raise ValueError(f"empty seed range {part!r}: the first seed must not exceed the "
                             f"last (did you mean {hi}-{lo}?)")
        seeds.extend(range(lo, hi + 1))
    if not seeds:
        raise ValueError(f"no seeds given in {list(specs)!r}; e.g. 0-9 or 0 3 7")
    return list(dict.fromkeys(seeds))


class Cell(NamedTuple):
    """One run of the grid; ``control`` is "" for the method, else a control of
    ``runs.CONTROLS`` (run with the method "proprio")."""

    env_id: str
    method: str
    n_demos: int
    seed: int
    steps: int
    control: str = ""


def cell_dir(runs_dir, env_id: str, method: str, n_demos: int, seed: int, steps: int,
             control: str = "", variant: str = "", curve_points: int | None = None) -> Path:
    """The cell's run folder. A variant (``methods.options_variant``) and a run with its
    own learning-curve resolution get folders of their own, so neither reads back or
    resumes the default run of the same cell."""
    name = f"{method}_demos{n_demos}_seed{seed}_steps{steps}"
    if variant:
        name += "_" + re.sub(r"[^A-Za-z0-9.=_-]+", "-", variant)
    if curve_points is not None:
        name += f"_curve{int(curve_points)}"
    return Path(runs_dir) / env_id / (f"{control}_{name}" if control else name)


def run_cell(env_id: str, method: str, n_demos: int, seed: int, steps: int, runs_dir,
             profile: str = "quick", method_options: dict | None = None,
             progress: bool = False, control: str = "",
             eval_episodes: int | None = None, curve_points: int | None = None) -> dict:
    """One cell: record demos from the shipped expert, train, return the record; a
    finished cell (``result.json`` present) is read back, not rerun.

    Args:
        progress: show the training progress bar.
        control: "" (the method) or a control of ``runs.CONTROLS``.
        eval_episodes: evaluation episodes at the end; ``None`` = the profile's.
        curve_points: about how many learning-curve points; ``None`` = the kit's default.
            Curve points are evaluated on their own envs and seeds, so they never change
            what the run learns.
    """
    from ifo_kit.demos import record_demos
    from ifo_kit.experts import load_expert
    from ifo_kit.methods import options_variant
    from ifo_kit.runs import torch_threads
    from ifo_kit.train import train_imitator

    run_dir = cell_dir(runs_dir, env_id, method, n_demos, seed, steps, control,
                       options_variant(method, method_options), curve_points)
    if (run_dir / "result.json").exists():
        return json.loads((run_dir / "result.json").read_text())
    extra = {"control": control} if control else {}
    if eval_episodes is not None:
        extra["eval_episodes"] = int(eval_episodes)
    if curve_points is not None:
        extra["curve_points"] = int(curve_points)
    with torch_threads(1):   # the demos too, as the CLI: a cell repeats at one thread count
        demos = record_demos(load_expert(env_id), env_id, n_demos, seed=100_000,
                             progress=False)
        return train_imitator(env_id, demos, method=method, steps=steps, seed=seed,
                              out_dir=run_dir, profile=profile, progress_bar=progress,
                              method_options=method_options or {}, threads=1, **extra)


def grid_cells(domains, methods, demo_counts, seeds, steps, profile, controls=(),
               budget: str = "profile") -> list[Cell]:
    """Every cell of the grid, in a fixed order: the methods' cells, then the controls'
    (one per domain and seed, with "proprio" and the largest demo count).

    Args:
        steps: env steps of every run; ``None`` = the domain's ``budget`` (of
            :data:`BUDGETS`).

    Raises:
        ValueError: an empty axis (a grid that would run nothing is a mistake), an
            unknown control or budget.
    """
    from ifo_kit.domains import get_spec
    from ifo_kit.runs import CONTROLS

    axes = {"domains": domains, "methods": methods, "demo counts": demo_counts,
            "seeds": seeds}
    if len(controls):  # a grid of controls alone is a grid
        del axes["methods"]
    empty = [name for name, values in axes.items() if not len(values)]
    if empty:
        raise ValueError(f"the grid is empty: no {' and no '.join(empty)}")
    unknown = [c for c in controls if c not in CONTROLS or c is None]
    if unknown:
        raise ValueError(f"unknown control(s) {unknown}; choose from "
                         f"{[c for c in CONTROLS if c]}")
    if budget not in BUDGETS:
        raise ValueError(f"unknown budget {budget!r}; choose one of {BUDGETS}")

    def budget_of(env_id):
        if steps:
            return int(steps)
        spec = get_spec(env_id)
        return spec.lesson_steps if budget == "lesson" else spec.steps("imitation", profile)

    return ([Cell(d, m, n, s, budget_of(d))
             for d in domains for m in methods for n in demo_counts for s in seeds]
            + [Cell(d, "proprio", max(demo_counts), s, budget_of(d), c)
               for d in domains for c in controls for s in seeds])


def finished_cells(table, variants: dict | None = None) -> set:
    """The cells with an "ok" row of the run as the grid runs it: the method's variant in
    ``variants`` (method -> variant; ``""``, the defaults, for a method not in it), no
    fixed horizon. Another variant's row is another run, and a control's row does not
    count for the method's cell."""
    if not Path(table).exists():
        return set()
    variants = variants or {}
    rows = load_results(table)
    default = ((rows["status"] == "ok")
               & (rows["variant"] == rows["method"].map(lambda m: variants.get(m, "")))
               & ~rows["fixed_horizon"].map(lambda v: str(v).strip().lower()
                                            in ("true", "1", "1.0")))
    return {Cell(r.env_id, r.method, int(r.n_demos), int(r.seed), int(r.steps),
                 str(r.control or "")) for r in rows[default].itertuples()}


def grid_variants(method_options: dict | None) -> dict:
    """method -> its variant under ``method_options`` (method -> options)."""
    from ifo_kit.methods import options_variant

    return {m: options_variant(m, options) for m, options in (method_options or {}).items()}


def grid_plan(cells, table, variants: dict | None = None):
    """What a grid would run: a DataFrame with a row per (domain, method or "control:
    method", steps) and its cells, those done in ``table`` (as :func:`finished_cells`),
    those to run, and the seeds (and demo counts) still to run."""
    import pandas as pd

    done = finished_cells(table, variants)
    rows = {}
    for cell in cells:
        name = f"{cell.control}: {cell.method}" if cell.control else cell.method
        entry = rows.setdefault((cell.env_id, name, cell.steps), [0, 0, []])
        entry[0] += 1
        if cell in done:
            entry[1] += 1
        else:
            entry[2].append(f"{cell.seed}" + ("" if cell.control else f"/{cell.n_demos}d"))
    return pd.DataFrame([{"env_id": env_id, "run": name, "steps": steps, "cells": n,
                          "done": d, "todo": n - d, "to run (seed/demos)": " ".join(todo)}
                         for (env_id, name, steps), (n, d, todo) in rows.items()])


def failed_row(cell: Cell, profile: str, error: BaseException,
               method_options: dict | None = None) -> dict:
    """The table row of a cell whose run raised ``error`` (its variant named)."""
    cell = Cell(*cell)
    return record_to_row({"env_id": cell.env_id, "method": cell.method,
                          "n_demos": cell.n_demos, "seed": cell.seed, "profile": profile,
                          "control": cell.control or None,
                          "config": {"method_options": method_options or {}}},
                         cell.steps, status="failed", error=f"{type(error).__name__}: {error}")


def run_grid(domains, methods, demo_counts, seeds, steps: int | None, table: str,
             runs_dir: str = "runs/compare", profile: str = "quick",
             method_options: dict | None = None, progress: bool = True, controls=(),
             budget: str = "profile", eval_episodes: int | None = None,
             curve_points: int | None = None) -> list[dict]:
    """Run every cell of the grid in this process; returns the rows appended to ``table``.

    ``controls`` and ``budget`` are :func:`grid_cells`'; ``eval_episodes`` and
    ``curve_points`` :func:`run_cell`'s (give a finer grid its own ``table``: a row does
    not record its curve's resolution); ``progress`` shows a bar of the cells.
    """
    from tqdm.auto import tqdm

    method_options = method_options or {}
    variants = grid_variants(method_options)  # checks every method's options up front
    done = finished_cells(table, variants)
    rows = []
    for cell in tqdm(grid_cells(domains, methods, demo_counts, seeds, steps, profile,
                                controls, budget), desc="grid", disable=not progress):
        if cell in done:
            continue
        options = method_options.get(cell.method, {})
        try:
            row = record_to_row(run_cell(*cell[:5], runs_dir, profile, options,
                                         control=cell.control, eval_episodes=eval_episodes,
                                         curve_points=curve_points), cell.steps)
        except Exception as exc:  # recorded, and the grid goes on
            row = failed_row(cell, profile, exc, options)
            run_dir = cell_dir(runs_dir, *cell, variants.get(cell.method, ""), curve_points)
            run_dir.mkdir(parents=True, exist_ok=True)
            atomic_write_text(run_dir / "error.txt", traceback.format_exc())
        append_rows([row], table)
        rows.append(row)
    return rows
