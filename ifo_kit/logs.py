"""Run logs that survive a resume and a ``kill -9``.

SB3's CSV logger truncates ``progress.csv`` on open and writes a row before the
iteration's update and checkpoint. :class:`IterationLog` keeps the rows in memory, the
checkpoint stores them, and ``progress.csv`` is rewritten atomically from them after
every checkpoint: one row per checkpointed iteration, never lost or repeated.
:func:`resumable_csv_logger` (expert training) puts an earlier session's rows back in
front of the new ones when a session ends.
"""

from __future__ import annotations

import csv
import io
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from stable_baselines3.common.logger import KVWriter, filter_excluded_keys

from ifo_kit.runs import atomic_write_text

PROGRESS_CSV = "progress.csv"


class IterationLog(KVWriter):
    """SB3 output format: one row (``{key: value}``) per logger dump, kept in memory;
    ``rows`` of earlier sessions come first."""

    def __init__(self, rows: list[dict[str, Any]] | None = None):
        self.rows: list[dict[str, Any]] = [dict(row) for row in rows or []]
        #: iterations of earlier sessions (SB3 counts ``time/iterations`` per ``learn``)
        self.iterations_before = 0

    def write(self, key_values: dict[str, Any], key_excluded: dict, step: int = 0) -> None:
        row = {key: _scalar(value) for key, value in
               filter_excluded_keys(key_values, key_excluded, "csv").items()}
        if "time/iterations" in row:
            row["time/iterations"] += self.iterations_before
        self.rows.append(row)

    def close(self) -> None:
        pass

    def save_csv(self, path: str | Path) -> Path:
        """Write all rows to ``path`` atomically (columns in order of first appearance)."""
        columns = list(dict.fromkeys(key for row in self.rows for key in row))
        text = io.StringIO()
        if columns:  # no rows yet: an empty file
            writer = csv.DictWriter(text, fieldnames=columns, lineterminator="\n")
            writer.writeheader()
            writer.writerows(self.rows)
        return atomic_write_text(path, text.getvalue())


def _scalar(value):
    """numpy scalars -> Python numbers (plain data for a checkpoint)."""
    return value.item() if hasattr(value, "item") and getattr(value, "ndim", 1) == 0 else value


def iteration_logger(log_dir: str | Path, log: IterationLog):
    """An SB3 Logger writing ``log`` (the CSV rows) and TensorBoard events in ``log_dir``."""
    from stable_baselines3.common.logger import Logger, make_output_format

    Path(log_dir).mkdir(parents=True, exist_ok=True)
    return Logger(str(log_dir), [log, make_output_format("tensorboard", str(log_dir))])


def _read(path: Path):
    import pandas as pd

    if not path.exists() or path.stat().st_size == 0:
        return None
    try:
        return pd.read_csv(path)
    except pd.errors.EmptyDataError:
        return None


@contextmanager
def resumable_csv_logger(model, log_dir, formats=("csv",)):
    """Point ``model``'s SB3 logger at ``log_dir`` for the body of the ``with`` block,
    keeping any ``progress.csv`` rows from an earlier session."""
    import pandas as pd
    from stable_baselines3.common.logger import configure

    path = Path(log_dir) / PROGRESS_CSV
    previous = _read(path)
    model.set_logger(configure(str(log_dir), list(formats)))
    try:
        yield model.logger
    finally:
        model.logger.close()
        if previous is not None:
            new = _read(path)
            merged = previous if new is None else pd.concat([previous, new], ignore_index=True)
            atomic_write_text(path, merged.to_csv(index=False))
