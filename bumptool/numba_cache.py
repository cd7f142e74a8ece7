"""Where numba keeps its on-disk cache of compiled kernels: a folder per state of the kernels' sources, so a
cached kernel is never older than the code it was compiled from, and a read-only install still caches.

Importing this module (``bumptool/__init__.py`` does) runs :func:`configure` once.

numba (``cache=True``) checks only the file that defines a kernel: a kernel that calls or inlines a
function of another module, or reads a constant of another module at compile time, keeps its cached
machine code after that other module changes (a stale kernel, silently). :func:`configure` therefore
sets ``NUMBA_CACHE_DIR`` (when the user has not) to ``<base>/src-<stamp>``, where the stamp digests the
size and modification time of every module that compiled code can depend on (:func:`source_stamp`:
the package but ``cli``, ``pipeline``, ``gltf`` and ``meshio``, which hold no kernel and no
constant a kernel reads); a change to any of them starts a new folder, and the folders of earlier
stamps beside it are removed once idle for an hour. ``<base>`` is ``__pycache__/numba`` in the package
folder when that is writable, else the first writable of ``$XDG_CACHE_HOME/bumptool/numba``,
``~/.cache/bumptool/numba`` and ``<tempdir>/bumptool-numba-<uid>`` (a folder this user owns, mode 0700).
numba raises at import ("no locator available") where it can write nowhere, so bumptool would not start
without this.

A ``NUMBA_CACHE_DIR`` the user sets is used as it is (and its invalidation is then theirs).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import time
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
NO_KERNEL_PACKAGES = ("cli", "pipeline", "gltf", "meshio")
"""Subpackages that hold no numba kernel and no constant a kernel reads: left out of the source stamp, so
editing them does not recompile every kernel (``tests/test_numba_cache.py`` checks that they define none)."""
STAMP_PREFIX = "src-"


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


def source_stamp(package_dir: Path = PACKAGE_DIR) -> str:
    """16 hex digits of SHA-1 over (relative path, size, mtime in ns) of every ``.py`` file of the package
    outside :data:`NO_KERNEL_PACKAGES`, in sorted order: what compiled kernels can depend on."""
    digest = hashlib.sha1()
    for path in sorted(package_dir.rglob("*.py")):
        rel = path.relative_to(package_dir)
        if rel.parts[0] in NO_KERNEL_PACKAGES:
            continue
        try:
            st = path.stat()
        except OSError:
            continue
        digest.update(f"{rel.as_posix()}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return digest.hexdigest()[:16]


PRUNE_AFTER_SECONDS = 3600.0
"""A folder of another stamp is removed once it has not changed for this long (a process started before
the sources changed may still be saving kernels into it)."""


def _prune(base: Path, keep: str) -> None:
    """Remove the ``src-*`` folders under ``base`` other than ``keep`` that have not changed for
    :data:`PRUNE_AFTER_SECONDS`; best effort."""
    now = time.time()
    try:
        old = [p for p in base.iterdir() if p.name.startswith(STAMP_PREFIX) and p.name != keep and p.is_dir()
               and now - p.stat().st_mtime > PRUNE_AFTER_SECONDS]
    except OSError:
        return
    for p in old:
        shutil.rmtree(p, ignore_errors=True)


def configure() -> str | None:
    """Set ``NUMBA_CACHE_DIR`` to this source state's folder if it is unset; return the folder used.

    Returns None when nothing was changed (already set by the user, or no candidate is writable:
    numba's own rules then apply).
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    bases = ([PACKAGE_DIR / "__pycache__" / "numba"] if _package_writable() else []) + candidates()
    name = STAMP_PREFIX + source_stamp()
    for base in bases:
        if _writable_dir(base / name):
            _prune(base, name)
            os.environ["NUMBA_CACHE_DIR"] = str(base / name)
            return str(base / name)
    return None


configure()
