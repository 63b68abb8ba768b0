"""The results table's rows: one tidy CSV of run records, appended atomically.

A row is one run: (env_id, method, n_demos, seed, steps budget) plus its outcome
(``COLUMNS``); ``learning_curve`` is a JSON list of ``[iteration, env_steps,
normalized_return]``. Appends hold an exclusive ``fcntl`` lock on a side file and
rewrite the table through a rename, so concurrent writers never interleave rows.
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

from ifo_kit.results.selection import stale_rows
from ifo_kit.runs import atomic_write_text

#: the kit's own measured comparison grid
SHIPPED_TABLE = Path(__file__).parent / "comparison.csv"
#: the discriminator study's runs (Hopper, 200k env steps)
STUDY_TABLE = Path(__file__).parent / "discriminator_study.csv"
#: the off-policy route's runs (``--method proprio-sac``) and their controls
PROPRIO_SAC_TABLE = Path(__file__).parent / "proprio_sac.csv"

COLUMNS = ("env_id", "method", "n_demos", "seed", "steps", "profile", "control",
           "fixed_horizon", "status", "normalized_score", "normalized_score_stderr",
           "return_mean", "return_stderr", "eval_episodes", "env_steps", "wall_seconds",
           "learning_curve", "error", "finished_at", "variant", "expert",
           "eval_terminated_fraction")


def demos_label(n: int) -> str:
    """``"1 demo"``, ``"10 demos"``."""
    return f"{n} demo{'s' * (int(n) != 1)}"


def variant_of(record: dict) -> str:
    """The run's departures from the method's defaults that change what it learns, e.g.
    ``"reward_form=logit"`` (D's options, against ``default_disc_config`` of the run's
    domain and method; none for the controls without D), ``"alpha=0.5"``
    (``method_options``) or ``"ppo.n_steps=512"``; ``""`` for the kit's defaults. Part of
    a run's key, so a variant never replaces the default run's row."""
    config = record.get("config") or {}
    parts = []
    from ifo_kit.discriminator import DiscriminatorConfig, default_disc_config
    from ifo_kit.methods import options_class
    from ifo_kit.runs import CONTROLS_WITHOUT_D

    disc = config.get("disc") or {}
    if record.get("control") in CONTROLS_WITHOUT_D:
        disc = {}
    env_id = record.get("env_id") or config.get("env_id")
    method = record.get("method") or config.get("method") or "proprio"
    # a record without a domain is read against the paper's D
    defaults = default_disc_config(env_id, method) if env_id else DiscriminatorConfig()
    if disc.get("reward_form", defaults.reward_form) != defaults.reward_form:
        parts.append(f"reward_form={disc['reward_form']}")
    epochs = disc.get("epochs_per_iteration", defaults.epochs_per_iteration)
    if epochs != defaults.epochs_per_iteration:
        parts.append(f"disc_epochs={epochs:g}")
    if disc.get("learning_rate", defaults.learning_rate) != defaults.learning_rate:
        parts.append(f"disc_lr={disc['learning_rate']:g}")
    if disc.get("steps_per_iteration") is not None:
        parts.append(f"disc_steps={disc['steps_per_iteration']}")
    for option in ("loss", "spectral_norm", "gradient_penalty", "random_shift",
                   "view_augment", "replay_size"):
        if disc.get(option, getattr(defaults, option)) != getattr(defaults, option):
            parts.append(f"{option}={disc[option]}")
    options = options_class(record.get("method", ""))
    if options is not None:
        parts += options.departures(config.get("method_options"))
    parts += [f"ppo.{key}={value}" for key, value in
              sorted((config.get("ppo_overrides") or {}).items())]
    if config.get("render_substeps", 1) != 1:
        parts.append(f"render_substeps={config['render_substeps']}")
    if config.get("stack_stride", 1) != 1:
        parts.append(f"stack_stride={config['stack_stride']}")
    if record.get("expert_camera"):
        parts.append(f"expert_camera={camera_change(record['env_id'], record['expert_camera'])}")
    return ";".join(parts)


def camera_change(env_id: str, camera: dict) -> str:
    """The fields of ``camera`` that differ from the domain's camera, e.g.
    ``"azimuth:60,distance:3.2,robot_rgb:1/1/1"`` (``"domain"`` if none)."""
    import dataclasses

    from ifo_kit.domains import get_spec

    default = dataclasses.asdict(get_spec(env_id).camera)
    parts = []
    for key, value in camera.items():
        if key in default and _plain(value) != _plain(default[key]):
            shown = "/".join(f"{v:g}" for v in value) if isinstance(value, (list, tuple)) \
                else (f"{value:g}" if isinstance(value, (int, float)) else str(value))
            parts.append(f"{key}:{shown}")
    return ",".join(parts) or "domain"


def _plain(value):
    return [float(v) for v in value] if isinstance(value, (list, tuple)) else value


def record_to_row(record: dict, steps_budget: int | None = None, status: str = "ok",
                  error: str = "") -> dict:
    """A ``result.json`` record -> one table row (3 numbers per curve point)."""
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
        # "\n" as the rows already there: one style of line end in the file
        writer = csv.DictWriter(buffer, fieldnames=COLUMNS, extrasaction="ignore",
                                lineterminator="\n")
        if existing and existing.split("\n", 1)[0] != ",".join(COLUMNS):
            # a table with other columns: rewrite it with today's
            old_rows = list(csv.DictReader(io.StringIO(existing)))
            existing = ""
            rows = old_rows + list(rows)
        if not existing:
            writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(path, existing + buffer.getvalue())


def append_record(record: dict, path: str | os.PathLike, steps_budget: int | None = None) -> None:
    """Append one ``result.json`` record to the table at ``path`` (``record_to_row``)."""
    append_rows([record_to_row(record, steps_budget)], path)


RUN_KEY = ("env_id", "method", "n_demos", "seed", "steps", "control", "fixed_horizon",
           "variant")


def load_results(*paths, deduplicate: bool = True):
    """One DataFrame from one or more tables (``SHIPPED_TABLE`` if none given); with
    ``deduplicate`` a run recorded more than once (same ``RUN_KEY``) keeps its latest row."""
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
    if "expert" not in table:
        table["expert"] = ""
    table["expert"] = table["expert"].fillna("").astype(str)
    if "eval_terminated_fraction" not in table:
        table["eval_terminated_fraction"] = float("nan")
    table["stale"] = stale_rows(table)
    if deduplicate:
        table = table.drop_duplicates(subset=list(RUN_KEY), keep="last").reset_index(drop=True)
    return table


def curve_of(row) -> list[tuple[int, int, float]]:
    """A row's learning curve: ``[(iteration, env_steps, normalized_return), ...]``."""
    return [tuple(point) for point in json.loads(row["learning_curve"] or "[]")]


def curve_array(row):
    """:func:`curve_of` as a float array of shape (n_points, 3), (0, 3) for no curve."""
    import numpy as np

    return np.array(curve_of(row), dtype=float).reshape(-1, 3)
