"""Where numba keeps its on-disk cache of compiled kernels, so a read-only install still caches.

Importing this module (``bumptool/__init__.py`` does) runs :func:`configure` once.

numba (``cache=True``) writes next to each source file (``__pycache__``),
then under ``~/.cache/numba``; where neither is writable it raises at import
("no locator available"), so bumptool would not start. :func:`configure`
runs when this module is imported, which ``bumptool/__init__.py`` does (before any kernel module imports numba,
and without importing numba itself) and, only when the package folder is not
writable and ``NUMBA_CACHE_DIR`` is unset, points ``NUMBA_CACHE_DIR`` to the
first writable of ``$XDG_CACHE_HOME/bumptool/numba``, ``~/.cache/bumptool/numba``
and ``<tempdir>/bumptool-numba-<uid>`` (a folder this user owns, mode 0700).
A writable checkout keeps numba's default (``__pycache__`` beside the code).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent


def _writable_dir(path: Path) -> bool:
    """True if ``path`` exists or can be made, is a folder we own, and takes a new file."""
    try:
        path.mkdir(parents=True, exist_ok=True, mode=0o700)
        if not path.is_dir() or (hasattr(os, "getuid") and path.stat().st_uid != os.getuid()):
            return False
        with tempfile.TemporaryFile(dir=path):
            pass
        return True
    except OSError:
        return False


def _package_writable() -> bool:
    """True if numba can write its default cache beside the package's sources."""
    pycache = PACKAGE_DIR / "__pycache__"
    target = pycache if pycache.is_dir() else PACKAGE_DIR
    if not os.access(target, os.W_OK | os.X_OK):
        return False
    try:
        with tempfile.TemporaryFile(dir=target):
            pass
        return True
    except OSError:
        return False


def candidates() -> list[Path]:
    """Cache folders tried, in order, when the package folder is read-only."""
    out = []
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        out.append(Path(xdg) / "bumptool" / "numba")
    home = os.path.expanduser("~")
    if home and home != "~":
        out.append(Path(home) / ".cache" / "bumptool" / "numba")
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    out.append(Path(tempfile.gettempdir()) / f"bumptool-numba-{uid}")
    return out


def configure() -> str | None:
    """Set ``NUMBA_CACHE_DIR`` if it is unset and the package folder is read-only; return the folder used.

    Returns None when nothing was changed (already set, or the package folder
    is writable, or no candidate is writable: numba's own rules then apply).
    """
    if os.environ.get("NUMBA_CACHE_DIR") or _package_writable():
        return None
    for folder in candidates():
        if _writable_dir(folder):
            os.environ["NUMBA_CACHE_DIR"] = str(folder)
            return str(folder)
    return None


configure()
