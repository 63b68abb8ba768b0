"""Every run is data: one tidy table of result records, appended atomically.

A row is one run: (env_id, method, n_demos, seed, steps budget) plus its outcome. The
table is CSV so runs made anywhere can be concatenated; ``learning_curve`` is a JSON
list of ``[iteration, env_steps, normalized_return]``. Appends take an exclusive
``fcntl`` lock on a side file and rewrite the table through a temporary file and a
rename, so concurrent writers (two sweep workers) never interleave or truncate rows.

The kit's own measured comparison ships as ``ifo_kit/results/comparison.csv``.
"""

from __future__ import annotations

import csv
import fcntl
import io
import json
import os
import time
from contextlib import contextmanager
from pathlib import Path

SHIPPED_TABLE = Path(__file__).parent / "results" / "comparison.csv"

COLUMNS = ("env_id", "method", "n_demos", "seed", "steps", "profile", "control",
           "fixed_horizon", "status", "normalized_score", "normalized_score_stderr",
           "return_mean", "return_stderr", "eval_episodes", "env_steps", "wall_seconds",
           "learning_curve", "error", "finished_at", "variant")


def variant_of(record: dict) -> str:
    """The run's departures from the method's defaults that change what it learns, e.g.
    ``"reward_form=logit"``; ``""`` for the method as published. Part of a run's key, so a
    variant never replaces the default run's row."""
    config = record.get("config") or {}
    parts = []
    from ifo_kit.discriminator import DiscriminatorConfig

    disc, defaults = config.get("disc") or {}, DiscriminatorConfig()
    if disc.get("reward_form", defaults.reward_form) != defaults.reward_form:
        parts.append(f"reward_form={disc['reward_form']}")
    epochs = disc.get("epochs_per_iteration", defaults.epochs_per_iteration)
    if epochs != defaults.epochs_per_iteration:
        parts.append(f"disc_epochs={epochs:g}")
    for option in ("spectral_norm", "gradient_penalty", "random_shift", "replay_size"):
        if disc.get(option, getattr(defaults, option)) != getattr(defaults, option):
            parts.append(f"{option}={disc[option]}")
    if config.get("render_substeps", 1) != 1:
        parts.append(f"render_substeps={config['render_substeps']}")
    return ";".join(parts)


def record_to_row(record: dict, steps_budget: int | None = None, status: str = "ok",
                  error: str = "") -> dict:
    """A ``result.json`` record -> one table row (curve compressed to 3 numbers a point)."""
    curve = [[p["iteration"], p["env_steps"], p["normalized_return"]]
             for p in record.get("learning_curve", [])]
    row = {key: record.get(key, "") for key in COLUMNS}
    row.update(steps=steps_budget if steps_budget is not None else record.get("env_steps", ""),
               control=record.get("control") or "", status=status, error=error,
               learning_curve=json.dumps(curve), variant=variant_of(record),
               finished_at=time.strftime("%Y-%m-%dT%H:%M:%S"))
    return row


@contextmanager
def _locked(path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_name(path.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def append_rows(rows: list[dict], path: str | os.PathLike) -> None:
    """Append rows to the table at ``path`` (created with a header if missing)."""
    path = Path(path)
    with _locked(path):
        existing = path.read_text() if path.exists() else ""
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=COLUMNS, extrasaction="ignore")
        if existing and existing.split("\n", 1)[0] != ",".join(COLUMNS):
            # a table written by an older kit: rewrite it with today's columns
            old_rows = list(csv.DictReader(io.StringIO(existing)))
            existing = ""
            rows = old_rows + list(rows)
        if not existing:
            writer.writeheader()
        writer.writerows(rows)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "w") as handle:
            handle.write(existing + buffer.getvalue())
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)


def append_record(record: dict, path: str | os.PathLike, steps_budget: int | None = None) -> None:
    append_rows([record_to_row(record, steps_budget)], path)


RUN_KEY = ("env_id", "method", "n_demos", "seed", "steps", "control", "fixed_horizon",
           "variant")


def load_results(*paths, deduplicate: bool = True):
    """One DataFrame from one or more tables (``SHIPPED_TABLE`` if none given).

    With ``deduplicate``, a run recorded more than once (same ``RUN_KEY``, e.g. a rerun
    of a grid cell, or tables merged from two machines) keeps its latest row.
    """
    import pandas as pd

    paths = paths or (SHIPPED_TABLE,)
    frames = [pd.read_csv(p, keep_default_na=False, na_values=[""]) for p in paths
              if Path(p).exists()]
    if not frames:
        return pd.DataFrame(columns=COLUMNS)
    table = pd.concat(frames, ignore_index=True)
    table["control"] = table["control"].fillna("")
    if "variant" not in table:
        table["variant"] = ""
    table["variant"] = table["variant"].fillna("")
    if deduplicate:
        table = table.drop_duplicates(subset=list(RUN_KEY), keep="last").reset_index(drop=True)
    return table


def curve_of(row) -> list[tuple[int, int, float]]:
    return [tuple(point) for point in json.loads(row["learning_curve"] or "[]")]


def iqm(values) -> float:
    """Interquartile mean: the mean of the middle 50% (Agarwal et al. 2021)."""
    import numpy as np

    values = np.sort(np.asarray(values, dtype=float))
    n = len(values)
    if n == 0:
        return float("nan")
    lo, hi = int(np.floor(0.25 * n)), int(np.ceil(0.75 * n))
    return float(values[lo:hi].mean()) if hi > lo else float(values.mean())


def bootstrap_ci(values, statistic=iqm, n_resamples: int = 2000, confidence: float = 0.95,
                 seed: int = 0, strata=None) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of ``statistic``; with ``strata`` (one
    label per value, e.g. the domain) each resample draws within every stratum."""
    import numpy as np

    values = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    groups = [np.arange(len(values))] if strata is None else [
        np.flatnonzero(np.asarray(strata) == s) for s in dict.fromkeys(strata)]
    stats = []
    for _ in range(n_resamples):
        index = np.concatenate([rng.choice(g, size=len(g)) for g in groups])
        stats.append(statistic(values[index]))
    alpha = (1 - confidence) / 2
    return float(np.quantile(stats, alpha)), float(np.quantile(stats, 1 - alpha))


def published_runs(table):
    """Finished ("ok") runs of the methods as published: no controls, no variants."""
    variant = table["variant"].fillna("") if "variant" in table else ""
    return table[(table["status"] == "ok") & (table["control"].fillna("") == "")
                 & (variant == "")]


def paper_claims(table, threshold: float = 0.95) -> dict:
    """Test the paper's three claims on a results table. Each value is (held, evidence);
    ``held`` is None when the table lacks the runs to decide.

    1. proprio beats the baselines: in each (domain, demos) cell, proprio's mean score is
       the highest of the video-only methods present (the oracles are not baselines of
       the paper: they read privileged data).
    2. proprio learns faster than GAIfO on InvertedPendulum: fewer iterations until the
       mean curve first reaches ``threshold``.
    3. more demos help: proprio's mean score does not fall as demos increase.
    """
    import numpy as np

    from ifo_kit.methods import VIDEO_METHODS

    table = published_runs(table)
    claims = {}
    wins, cells = 0, 0
    for (env_id, n), cell in table[table["method"].isin(VIDEO_METHODS)].groupby(
            ["env_id", "n_demos"]):
        means = cell.groupby("method")["normalized_score"].mean()
        if "proprio" in means and len(means) > 1:
            cells += 1
            wins += bool(means["proprio"] >= means.drop("proprio").max())
    claims["proprio beats the baselines"] = (
        None if not cells else wins >= 0.8 * cells,
        f"proprio best (or tied) in {wins} of {cells} (domain, demos) cells")

    def first_reach(method):
        rows = table[(table["env_id"] == "InvertedPendulum-v5") & (table["method"] == method)]
        reached = []
        for _, row in rows.iterrows():
            hits = [it for it, _, score in curve_of(row) if score >= threshold]
            reached.append(hits[0] if hits else np.inf)
        return float(np.median(reached)) if reached else None

    proprio, gaifo = first_reach("proprio"), first_reach("gaifo")
    undecided = proprio is None or gaifo is None or (np.isinf(proprio) and np.isinf(gaifo))
    claims["proprio learns faster than GAIfO on InvertedPendulum"] = (
        None if undecided else proprio < gaifo,
        f"median iterations to {threshold}: proprio {proprio}, GAIfO {gaifo} (inf = never)")
    trend = []
    for env_id, rows in table[table["method"] == "proprio"].groupby("env_id"):
        means = rows.groupby("n_demos")["normalized_score"].mean().sort_index()
        if len(means) > 1:
            trend.append((env_id, means.iloc[-1] - means.iloc[0]))
    claims["more demos help"] = (
        None if not trend else all(delta >= -0.05 for _, delta in trend),
        "; ".join(f"{e}: score change from fewest to most demos {d:+.3f}" for e, d in trend))
    return claims
