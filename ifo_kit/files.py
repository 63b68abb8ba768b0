"""Atomic file writes: a hidden temporary file beside the target, then ``os.replace``
(atomic on POSIX), so a reader or a killed run sees the old file or the new one; the
next save removes a killed save's temporary file.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

_TMP_SUFFIX = ".tmp"


def _temp_name(path: Path) -> Path:
    """``dir/name`` -> ``dir/.name.<pid>.tmp`` (hidden; one per writing process)."""
    return path.with_name(f".{path.name}.{os.getpid()}{_TMP_SUFFIX}")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, owned by someone else
        return True
    return True


def remove_stale_temp_files(path: str | os.PathLike) -> list[Path]:
    """Delete temporary files of ``path`` left by writers that no longer run; returns them."""
    path = Path(path)
    removed = []
    for tmp in path.parent.glob(f".{path.name}.*{_TMP_SUFFIX}"):
        pid_text = tmp.name[len(path.name) + 2:-len(_TMP_SUFFIX)]
        if pid_text.isdigit() and int(pid_text) != os.getpid() and not _pid_alive(int(pid_text)):
            try:
                tmp.unlink()
                removed.append(tmp)
            except FileNotFoundError:
                pass
    return removed


def atomic_write(path: str | os.PathLike, write: Callable[[Path], None]) -> Path:
    """Write ``path`` all at once: ``write(tmp)`` must create the temporary file (pass an
    open file object to writers that add suffixes, such as ``np.savez``), which then
    replaces ``path``; on an exception the target is left as it was. Returns ``path``."""
    path = Path(path)
    remove_stale_temp_files(path)
    tmp = _temp_name(path)
    try:
        write(tmp)
        with open(tmp, "rb+") as handle:  # on disk before the rename makes it visible
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """:func:`atomic_write` of a text file (UTF-8)."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def atomic_write_json(path: str | os.PathLike, obj) -> Path:
    """:func:`atomic_write` of ``obj`` as indented JSON with a final newline."""
    return atomic_write_text(path, json.dumps(obj, indent=2) + "\n")
