"""Atomic output: write to a temp file in the same folder, then rename.

A failed or interrupted write never leaves a partial file under the final
name. Temp files are named ``.<name>.tmp-<random><suffix>`` so that the
format is still recognised by its extension and stale ones can be found
(:func:`remove_stale_temps`) after a SIGKILL.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

from bumptool.errors import BumptoolError

TEMP_MARK = ".tmp-"


def temp_path_for(path: str | os.PathLike) -> Path:
    """A fresh temp path beside ``path`` with the same suffix (for format detection)."""
    path = Path(path)
    return path.with_name(f".{path.stem}{TEMP_MARK}{secrets.token_hex(4)}{path.suffix}")


def check_writable_dir(path: str | os.PathLike) -> None:
    """Raise BumptoolError naming ``path`` if its folder is missing or not writable."""
    folder = Path(path).parent if str(Path(path).parent) else Path(".")
    if not folder.exists():
        raise BumptoolError(f"output folder does not exist: {folder}", path)
    if not folder.is_dir():
        raise BumptoolError(f"output folder is not a folder: {folder}", path)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise BumptoolError(f"output folder is not writable: {folder}", path)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, *, make_dirs: bool = False) -> Iterator[Path]:
    """Yield a temp path to write; on success rename it over ``path``.

    On any exception the temp file is removed and ``path`` is untouched.
    An existing ``path`` is replaced (pipelines rerun commands).
    """
    path = Path(path)
    if make_dirs:
        path.parent.mkdir(parents=True, exist_ok=True)
    check_writable_dir(path)
    tmp = temp_path_for(path)
    try:
        yield tmp
        if not tmp.exists():
            raise BumptoolError("writer produced no file", path)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_bytes_atomic(path: str | os.PathLike, data: bytes, *, make_dirs: bool = False) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_output(path, make_dirs=make_dirs) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def remove_stale_temps(folder: str | os.PathLike) -> int:
    """Delete temp files left by a killed writer under ``folder``; return how many."""
    n = 0
    for p in Path(folder).rglob(f".*{TEMP_MARK}*"):
        with contextlib.suppress(OSError):
            p.unlink()
            n += 1
    return n
