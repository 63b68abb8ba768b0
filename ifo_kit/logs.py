"""Run logs that survive a resume.

SB3's CSV logger truncates ``progress.csv`` when it opens it, so a resumed run would lose
the rows written before the interrupt. :func:`resumable_csv_logger` keeps them: it reads
the old rows before the logger opens the file and puts them back in front of the new ones
when the run ends.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path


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

    path = Path(log_dir) / "progress.csv"
    previous = _read(path)
    model.set_logger(configure(str(log_dir), list(formats)))
    try:
        yield model.logger
    finally:
        model.logger.close()
        if previous is not None:
            new = _read(path)
            merged = previous if new is None else pd.concat([previous, new], ignore_index=True)
            merged.to_csv(path, index=False)
