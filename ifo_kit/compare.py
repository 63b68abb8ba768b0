"""The comparison grid, run in one process: every (domain, method, demos, seed) cell is a
``train_imitator`` run whose record is appended to one results table.

Resumable: a cell whose ``result.json`` exists is not rerun (its row is added if the table
lacks it). A failing cell is recorded with ``status="failed"`` and its error, and the grid
goes on. Demos for a domain are recorded once from the shipped expert (seeds 100000+), and
a cell with n demos uses the first n, so more demos always extend fewer.
"""

from __future__ import annotations

import json
import traceback
from pathlib import Path

from ifo_kit.results import append_rows, load_results, record_to_row
from ifo_kit.runs import atomic_write_text


def parse_seeds(specs) -> list[int]:
    """Seeds from ranges and lists, as ``compare`` and ``sweep`` take them.

    ``["0-2", "7"]`` -> [0, 1, 2, 7]; ``["3,5"]`` -> [3, 5]; ``[4]`` -> [4]. A range
    ``a-b`` includes both ends; repeated seeds are kept once, in first-seen order.

    Raises:
        ValueError: an empty range (``5-2``), a malformed part (``0-1-2``, ``x``), a
            negative seed, or no seed at all.
    """
    seeds: list[int] = []
    for spec in specs:
        for part in str(spec).split(","):
            part = part.strip()
            if part:
                seeds.extend(_seed_part(part))
    if not seeds:
        raise ValueError(f"no seeds given in {list(specs)!r}; e.g. 0-9 or 0 3 7")
    return list(dict.fromkeys(seeds))


def _seed_part(part: str) -> list[int]:
    """``"7"`` -> [7]; ``"0-2"`` -> [0, 1, 2]; ValueError for anything else."""
    bounds = part.split("-")
    if len(bounds) > 2 or not all(b.isdigit() for b in bounds):
        raise ValueError(f"bad seed {part!r}: use a non-negative integer (7), a range "
                         "(0-9) or a list (0,3,7)")
    lo, hi = int(bounds[0]), int(bounds[-1])
    if hi < lo:
        raise ValueError(f"empty seed range {part!r}: the first seed must not exceed the "
                         f"last (did you mean {hi}-{lo}?)")
    return list(range(lo, hi + 1))


def cell_dir(runs_dir, env_id: str, method: str, n_demos: int, seed: int, steps: int) -> Path:
    return Path(runs_dir) / env_id / f"{method}_demos{n_demos}_seed{seed}_steps{steps}"


def run_cell(env_id: str, method: str, n_demos: int, seed: int, steps: int, runs_dir,
             profile: str = "quick", method_options: dict | None = None,
             progress: bool = False) -> dict:
    """One cell: record demos from the shipped expert, train, return the record. A
    finished cell (``result.json`` present) is read back, not rerun.

    Args:
        progress: show the training progress bar (demo recording never shows one).
    """
    import torch

    from ifo_kit.demos import record_demos
    from ifo_kit.experts import load_expert
    from ifo_kit.imitation import train_imitator

    torch.set_num_threads(1)
    run_dir = cell_dir(runs_dir, env_id, method, n_demos, seed, steps)
    result_path = run_dir / "result.json"
    if result_path.exists():
        return json.loads(result_path.read_text())
    demos = record_demos(load_expert(env_id), env_id, n_demos, seed=100_000, progress=False)
    return train_imitator(env_id, demos, method=method, steps=steps, seed=seed,
                          out_dir=run_dir, profile=profile, progress_bar=progress,
                          method_options=method_options or {})


def grid_cells(domains, methods, demo_counts, seeds, steps, profile):
    """[(env_id, method, n_demos, seed, steps budget)] in a fixed order.

    Raises:
        ValueError: an empty axis (no domain, method, demo count or seed): a grid that
            would run nothing is a mistake, not a finished grid.
    """
    from ifo_kit.domains import get_spec

    axes = {"domains": domains, "methods": methods, "demo counts": demo_counts,
            "seeds": seeds}
    empty = [name for name, values in axes.items() if not len(values)]
    if empty:
        raise ValueError(f"the grid is empty: no {' and no '.join(empty)}")

    return [(d, m, n, s, steps or get_spec(d).steps("imitation", profile))
            for d in domains for m in methods for n in demo_counts for s in seeds]


def finished_cells(table) -> set:
    """Grid cells (env_id, method, n_demos, seed, steps) with an "ok" row of the method
    as the grid runs it: no control, no variant, no fixed horizon. A control's or a
    variant's row of the same cell is another run (``results.RUN_KEY``) and does not
    count as the cell done."""
    if not Path(table).exists():
        return set()
    rows = load_results(table)
    default = ((rows["status"] == "ok") & (rows["control"] == "") & (rows["variant"] == "")
               & ~rows["fixed_horizon"].map(_is_true))
    return {(r.env_id, r.method, int(r.n_demos), int(r.seed), int(r.steps))
            for r in rows[default].itertuples()}


def _is_true(value) -> bool:
    """A CSV cell as a bool: True, "True", "true", 1 -> True; False, "", NaN -> False."""
    return str(value).strip().lower() in ("true", "1", "1.0")


def failed_row(cell, profile: str, error: BaseException) -> dict:
    env_id, method, n_demos, seed, steps = cell
    return record_to_row({"env_id": env_id, "method": method, "n_demos": n_demos,
                          "seed": seed, "profile": profile}, steps, status="failed",
                         error=f"{type(error).__name__}: {error}")


def run_grid(domains, methods, demo_counts, seeds, steps: int | None, table: str,
             runs_dir: str = "runs/compare", profile: str = "quick",
             method_options: dict | None = None, progress: bool = True) -> list[dict]:
    """Run every cell of the grid in this process; returns the rows appended to ``table``.

    Args:
        progress: show the grid's progress bar (one step per cell).
    """
    from tqdm.auto import tqdm

    done = finished_cells(table)
    rows = []
    for cell in tqdm(grid_cells(domains, methods, demo_counts, seeds, steps, profile),
                     desc="grid", disable=not progress):
        if cell in done:
            continue
        env_id, method, n_demos, seed, budget = cell
        try:
            record = run_cell(env_id, method, n_demos, seed, budget, runs_dir, profile,
                              (method_options or {}).get(method, {}))
            row = record_to_row(record, budget)
        except Exception as exc:  # recorded, and the grid goes on
            row = failed_row(cell, profile, exc)
            run_dir = cell_dir(runs_dir, env_id, method, n_demos, seed, budget)
            run_dir.mkdir(parents=True, exist_ok=True)
            atomic_write_text(run_dir / "error.txt", traceback.format_exc())
        append_rows([row], table)
        rows.append(row)
    return rows
