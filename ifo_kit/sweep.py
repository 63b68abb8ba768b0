"""The experiment grid on Ray: one task per (domain, method, demos, seed) cell.

``python -m ifo_kit sweep`` starts an embedded local Ray (``ray.init()``) by default, or
joins a cluster given ``--address`` (or ``RAY_ADDRESS``). Each task declares the CPUs it
needs (``--cpus-per-run``, default 1), so a 2-core machine runs two cells at once.

Nothing is lost when a run or a worker dies:

* a cell with an "ok" row in the results table is skipped, so an interrupted sweep rerun
  picks up where it stopped, and a cell whose run was killed resumes from its checkpoint
  exactly where it was (the resumed run is the uninterrupted run, to every digit);
* each cell is handed to one task, and its run folder is held by one process at a time;
* a failing task is retried up to ``max_retries`` times by Ray (exceptions and worker
  deaths alike), then recorded with ``status="failed"`` and its error, and the sweep goes
  on;
* rows are appended by the driver as tasks finish, through ``results.append_rows``
  (locked, atomic), so the table is never half-written and two writers never interleave.

Workers return their record to the driver, so on a cluster the table lives with the
driver; each worker's run folder (checkpoints, logs) stays under ``runs_dir`` on its node.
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
    """Run the grid as Ray tasks; returns a summary {total, skipped, ok, failed, seconds}.

    ``controls`` and ``budget`` are those of :func:`ifo_kit.compare.grid_cells`: e.g.
    ``controls=("constant-reward",), budget="lesson"`` runs the survival level beside the
    methods at every domain's lesson budget; ``eval_episodes`` (``None``: the profile's)
    sets every run's evaluation episodes."""
    import ray
    from tqdm.auto import tqdm

    start = time.time()
    cells = grid_cells(domains, methods, demo_counts, seeds, steps, profile, controls, budget)
    done = finished_cells(table)
    # each cell once: two tasks on one cell would share its run folder (whose lock would
    # refuse the second, ``runs.hold_run_folder``)
    todo = [c for c in dict.fromkeys(cells) if c not in done]
    summary = {"total": len(cells), "skipped": len(cells) - len(todo), "ok": 0, "failed": 0}
    if not todo:
        summary["seconds"] = round(time.time() - start, 1)
        return summary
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
            bar.update(1)
            bar.set_postfix(done=summary["ok"], running=min(len(pending), _slots(cpus_per_run)),
                            failed=summary["failed"])
    finally:
        bar.close()
        if started_here:
            ray.shutdown()
    summary["seconds"] = round(time.time() - start, 1)
    return summary


def _slots(cpus_per_run: float) -> int:
    import ray

    return max(1, int(ray.cluster_resources().get("CPU", 1) // cpus_per_run))
