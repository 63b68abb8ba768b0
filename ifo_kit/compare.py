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


def cell_dir(runs_dir, env_id: str, method: str, n_demos: int, seed: int, steps: int) -> Path:
    return Path(runs_dir) / env_id / f"{method}_demos{n_demos}_seed{seed}_steps{steps}"


def run_grid(domains, methods, demo_counts, seeds, steps: int | None, table: str,
             runs_dir: str = "runs/compare", profile: str = "quick",
             method_options: dict | None = None, progress: bool = True) -> list[dict]:
    """Run every cell of the grid; returns the rows appended to ``table``."""
    import torch
    from tqdm.auto import tqdm

    from ifo_kit.demos import record_demos
    from ifo_kit.domains import get_spec
    from ifo_kit.experts import load_expert
    from ifo_kit.imitation import train_imitator

    torch.set_num_threads(1)
    existing = load_results(table) if Path(table).exists() else None
    cells = [(d, m, n, s) for d in domains for m in methods for n in demo_counts for s in seeds]
    rows, demos = [], {}
    for env_id, method, n_demos, seed in tqdm(cells, desc="grid", disable=not progress):
        budget = steps or get_spec(env_id).steps("imitation", profile)
        run_dir = cell_dir(runs_dir, env_id, method, n_demos, seed, budget)
        result_path = run_dir / "result.json"
        if result_path.exists():
            record = json.loads(result_path.read_text())
            if existing is not None and ((existing["env_id"] == env_id)
                                         & (existing["method"] == method)
                                         & (existing["n_demos"] == n_demos)
                                         & (existing["seed"] == seed)
                                         & (existing["steps"] == budget)).any():
                continue
            row = record_to_row(record, budget)
        else:
            try:
                if env_id not in demos:
                    demos[env_id] = record_demos(load_expert(env_id), env_id,
                                                 max(demo_counts), seed=100_000,
                                                 progress=False)
                record = train_imitator(env_id, demos[env_id].subset(n_demos), method=method,
                                        steps=budget, seed=seed, out_dir=run_dir,
                                        profile=profile, progress_bar=False,
                                        method_options=(method_options or {}).get(method, {}))
                row = record_to_row(record, budget)
            except Exception as exc:  # recorded, and the grid goes on
                row = record_to_row({"env_id": env_id, "method": method, "n_demos": n_demos,
                                     "seed": seed, "profile": profile}, budget,
                                    status="failed", error=f"{type(exc).__name__}: {exc}")
                (run_dir).mkdir(parents=True, exist_ok=True)
                (run_dir / "error.txt").write_text(traceback.format_exc())
        append_rows([row], table)
        rows.append(row)
    return rows
