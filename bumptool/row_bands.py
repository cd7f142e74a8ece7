"""Run a compiled row kernel over bands of rows on Python threads (the kernel releases the GIL).

bumptool's image kernels are ``nogil`` numba functions over a row range ``[i0, i1)``, every row
computed on its own, rather than ``parallel=True`` kernels with ``prange``: numba's parfor lowering
compiles the body a second time inside the parallel kernel (measured on the height -> normal kernel:
a third to a half of its first-run compile, see ``bumptool._heightfield_kernel``), and its threading
layers differ in what they allow (``workqueue`` aborts on concurrent launches from batch threads).
The thread count is ``numba.get_num_threads()`` of the calling thread, so a build worker's share
(``numba.set_num_threads``) holds. Results do not depend on the thread count.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

_POOL: ThreadPoolExecutor | None = None
_POOL_PID = -1
_POOL_SIZE = 0
_POOL_LOCK = threading.Lock()


def _pool(threads: int) -> ThreadPoolExecutor:
    """This process's band pool, at least ``threads`` threads (made anew after a fork: threads do not
    survive one)."""
    global _POOL, _POOL_PID, _POOL_SIZE
    with _POOL_LOCK:
        if _POOL is None or _POOL_PID != os.getpid() or _POOL_SIZE < threads:
            if _POOL is not None and _POOL_PID == os.getpid():
                _POOL.shutdown(wait=False)  # a smaller one: its idle threads end
            _POOL = ThreadPoolExecutor(max_workers=threads, thread_name_prefix="bumptool-bands")
            _POOL_PID, _POOL_SIZE = os.getpid(), threads
        return _POOL


def _reset_after_fork() -> None:
    """In a forked child: no pool (its threads are gone) and a fresh lock (it may have been held)."""
    global _POOL, _POOL_PID, _POOL_SIZE, _POOL_LOCK
    _POOL, _POOL_PID, _POOL_SIZE, _POOL_LOCK = None, -1, 0, threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_reset_after_fork)


def _run_strided(kernel: Callable, args: tuple, edges: list[int], first: int, step: int) -> None:
    for k in range(first, len(edges) - 1, step):
        if edges[k + 1] > edges[k]:
            kernel(*args, edges[k], edges[k + 1])


def run_bands(kernel: Callable, args: tuple, rows: int, *, chunk: int = 16, parallel: bool = True) -> None:
    """Call ``kernel(*args, i0, i1)`` over bands covering rows ``[0, rows)``, each a multiple of ``chunk``
    rows, on up to ``numba.get_num_threads()`` threads (one call on this thread if ``parallel`` is False
    or the image has a single chunk). Exceptions from a band are raised here.

    The threads come from one pool per process, kept between calls (a kernel called per level or per
    pass would otherwise pay a pool's start-up each time); a call uses at most ``numba.get_num_threads()``
    of them, each taking every ``workers``-th band.
    """
    import numba

    chunks = -(-rows // chunk)
    workers = min(numba.get_num_threads(), chunks) if parallel else 1
    if workers <= 1:
        kernel(*args, 0, rows)
        return
    bands = 4 * workers  # a few bands a thread, so one slow band does not hold up the others
    edges = [min(rows, -(-chunks * k // bands) * chunk) for k in range(bands + 1)]
    pool = _pool(workers)
    futures = [pool.submit(_run_strided, kernel, args, edges, first, workers) for first in range(workers)]
    for future in futures:
        future.result()
