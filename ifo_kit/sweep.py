"""The experiment grid on Ray: one task per (domain, method, demos, seed) cell.

``python -m ifo_kit sweep`` starts an embedded local Ray by default, or joins a cluster
given ``--address`` (or ``RAY_ADDRESS``); each task declares ``cpus_per_run`` CPUs.
Nothing is lost when a run or a worker dies: a cell with an "ok" row in the table is
skipped, so a rerun picks up where it stopped, and a killed run resumes from its
checkpoint exactly; each cell goes to one task, and its run folder is held by one process
at a time; a failing task is retried up to ``max_retries`` times (exceptions and worker
deaths alike), then recorded with ``status="failed"``; the driver appends each row as its
task finishes (locked, atomic). On a cluster the table lives with the driver, each run
folder under ``runs_dir`` on its worker's node.
"""

from __future__ import annotations

import os
import time

from ifo_kit.compare import failed_row, finished_cells, grid_cells, parse_seeds, run_cell
from ifo_kit.results import append_rows, record_to_row

__all__ = ["parse_seeds", "sweep"]  # parse_seeds lives in compare: one parser for both


def sweep(domains, methods, demo_counts, seeds, steps: int | None, table: str,
          runs_dir: str = "runs/sweep", profile: str = "quick", address: str | None = None,
          cpus_per_run: float = 1, max_retries: int = 2, progress: bool = True,
          num_cpus: int | None = None, controls=(), budget: str = "profile",
          eval_episodes: int | None = None) -> dict:
    """Run the grid as Ray tasks; returns {total, skipped, ok, failed, seconds}.
    ``controls`` and ``budget`` are :func:`ifo_kit.compare.grid_cells`'; ``eval_episodes``
    (``None``: the profile's) sets every run's evaluation episodes."""
    import ray
    from tqdm.auto import tqdm

    start = time.time()
    cells = grid_cells(domains, methods, demo_counts, seeds, steps, profile, controls, budget)
    done = finished_cells(table)
    # each cell once: two tasks on one cell would share its run folder
    todo = [c for c in dict.fromkeys(cells) if c not in done]
    summary = {"total": len(cells), "skipped": len(cells) - len(todo), "ok": 0, "failed": 0}
    if not todo:
        return {**summary, "seconds": round(time.time() - start, 1)}
    address = address or os.environ.get("RAY_ADDRESS")
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address, num_cpus=None if address else num_cpus,
                 include_dashboard=False, log_to_driver=False,
                 runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}})
    task = ray.remote(run_cell).options(num_cpus=cpus_per_run, max_retries=max_retries,
                                        retry_exceptions=True)
    pending = {task.remote(*cell[:5], os.path.abspath(runs_dir), profile,
                           control=cell.control, eval_episodes=eval_episodes): cell
               for cell in todo}
    bar = tqdm(total=len(todo), desc="sweep", disable=not progress)
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            cell = pending.pop(ready[0])
            try:
                row = record_to_row(ray.get(ready[0]), cell.steps)
                summary["ok"] += 1
            except Exception as exc:  # retries exhausted: record it and go on
                row = failed_row(cell, profile, exc)
                summary["failed"] += 1
            append_rows([row], table)
            slots = max(1, int(ray.cluster_resources().get("CPU", 1) // cpus_per_run))
            bar.update(1)
            bar.set_postfix(done=summary["ok"], running=min(len(pending), slots),
                            failed=summary["failed"])
    finally:
        bar.close()
        if started_here:
            ray.shutdown()
    summary["seconds"] = round(time.time() - start, 1)
    return summary
