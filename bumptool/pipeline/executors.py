"""Where steps run: in this process, in a local pool (``-j N``), or on a Dask cluster (``--dask``).

Every executor runs :func:`execute_step` ``(function, spec)`` and hands back
its result dict; a step's failure is a value (``ok = False`` plus a one-line
``error``), never an exception crossing a process boundary. The scheduling
loop (which steps are ready) lives in :mod:`bumptool.pipeline.runner`; an
executor only offers ``submit``, ``wait_first`` and ``result``.

Design notes: the local pool uses processes (a forkserver context, so no
threads of the parent are forked) because the operations are CPU-bound
numpy/numba/OIIO code and OIIO's PNG codec does not release the GIL for
zlib; ``pool="thread"`` exists for tests and for steps that do. Dask is an
optional extra, imported only for ``--dask``.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bumptool.errors import BumptoolError, UsageError

DASK_EXTRA = "pip install 'bumptool[dask]'"
PRELOAD = ("numpy", "OpenImageIO", "numba", "bumptool.textures", "bumptool.preview", "bumptool.gltf",
           "bumptool.meshes", "bumptool.pipeline.steps")
"""Imported once by the forkserver, so pool workers start as forks that already hold them."""


def execute_step(function: Callable[[dict], dict], spec: dict) -> dict:
    """Run one step function on ``spec`` and return {"ok", "results", "error", "seconds", ...}.

    A BumptoolError becomes its one-line message (``FILE: what is wrong``);
    any other exception becomes ``internal error: ...`` with the traceback kept
    in ``traceback`` for ``-v``.
    """
    t0 = time.perf_counter()
    out: dict[str, Any] = {"id": spec.get("id"), "ok": True, "results": {}, "error": None, "pid": os.getpid()}
    try:
        out["results"] = dict(function(spec) or {})
    except BumptoolError as e:
        out.update(ok=False, error=str(e) if e.path else f"{spec.get('primary', spec.get('id'))}: {e}")
    except Exception as e:  # noqa: BLE001 - a bug in one step must not stop the build
        out.update(ok=False, error=f"{spec.get('primary', spec.get('id'))}: internal error: {type(e).__name__}: {e}",
                   traceback=traceback.format_exc())
    out["seconds"] = round(time.perf_counter() - t0, 6)
    return out


def _limit_threads(threads: int) -> None:
    """Worker initializer: share the cores between workers (numba/BLAS read these before they load)."""
    for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, str(threads))


class SerialExecutor:
    """Runs each step at submit time, in this process (``-j 1``)."""

    name = "serial"
    workers = 1

    def submit(self, function, spec) -> cf.Future:
        fut: cf.Future = cf.Future()
        fut.set_result(execute_step(function, spec))
        return fut

    def wait_first(self, running: set) -> set:
        return set(running)

    def result(self, fut) -> dict:
        return fut.result()

    def close(self) -> None:
        pass


class PoolExecutor:
    """A local process (default) or thread pool of ``workers`` workers, created on first use."""

    def __init__(self, workers: int, *, pool: str = "process"):
        if pool not in ("process", "thread"):
            raise ValueError(f"pool must be 'process' or 'thread', not {pool!r}")
        self.workers = workers
        self.kind = pool
        self.name = f"{pool} pool x{workers}"
        self._pool: cf.Executor | None = None

    def _ensure(self) -> cf.Executor:
        if self._pool is None:
            if self.kind == "thread":
                self._pool = cf.ThreadPoolExecutor(max_workers=self.workers)
            else:
                import multiprocessing

                threads = max(1, (os.cpu_count() or 1) // self.workers)
                ctx = multiprocessing.get_context("forkserver")
                ctx.set_forkserver_preload(list(PRELOAD))
                self._pool = cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                                    initializer=_limit_threads, initargs=(threads,))
        return self._pool

    def submit(self, function, spec) -> cf.Future:
        return self._ensure().submit(execute_step, function, spec)

    def wait_first(self, running: set) -> set:
        done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
        return done

    def result(self, fut) -> dict:
        try:
            return fut.result()
        except cf.process.BrokenProcessPool as e:  # a worker died (killed, out of memory)
            return {"ok": False, "error": f"worker process died ({e})", "results": {}, "seconds": 0.0}

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def import_distributed():
    """Import ``distributed`` or raise a UsageError naming the pip command that installs it."""
    try:
        import distributed
    except ImportError:
        raise UsageError(f"--dask needs the optional Dask extra, which is not installed: {DASK_EXTRA}") from None
    return distributed


def _paths_visible(paths: list[str], token_file: str, token: str) -> list[str]:
    """Run on a Dask worker: the paths it cannot see (the token file first if it does not match)."""
    missing = []
    try:
        if Path(token_file).read_text() != token:
            missing.append(token_file)
    except OSError:
        missing.append(token_file)
    return missing + [p for p in paths if not os.path.exists(p)]


def _worker_version() -> str:
    """Run on a Dask worker: the bumptool version it imports."""
    from bumptool import __version__

    return __version__


class DaskExecutor:
    """Runs steps on an existing Dask distributed cluster (``--dask tcp://scheduler:8786``).

    Inputs and outputs must be on a filesystem that every worker sees at the
    same paths; :meth:`check_shared` verifies that before any work.
    """

    def __init__(self, address: str, *, timeout: float = 10.0):
        distributed = import_distributed()
        from distributed.client import _wait

        self._wait = _wait  # distributed.wait() would need a global default client
        self.address = address
        try:  # a malformed address: refuse it before Client, whose half-built object prints a traceback at exit
            from distributed.comm.addressing import parse_address, parse_host_port

            scheme, location = parse_address(address)
            if scheme in ("tcp", "tls"):
                parse_host_port(location)
        except (ValueError, TypeError) as e:
            raise UsageError(f"not a Dask scheduler address ({e}); expected e.g. tcp://scheduler:8786",
                             address) from None
        try:
            self.client = distributed.Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as e:
            raise BumptoolError(f"cannot connect to the Dask scheduler ({type(e).__name__}: {e})", address) from None
        self.workers = len(self.client.scheduler_info().get("workers", {}))
        if self.workers == 0:
            self.client.close()
            raise BumptoolError("the Dask cluster has no workers", address)
        self.name = f"dask {address} x{self.workers}"

    def check_shared(self, out_dir: Path, inputs: list[str]) -> None:
        """Raise BumptoolError unless every worker sees ``inputs`` and a token written into ``out_dir``."""
        import secrets

        from bumptool.fileio import write_bytes_atomic

        token = secrets.token_hex(8)
        token_file = out_dir / ".bumptool-dask-check"
        write_bytes_atomic(token_file, token.encode(), make_dirs=True)
        try:
            report = self.client.run(_paths_visible, sorted(set(inputs)), str(token_file), token)
        finally:
            token_file.unlink(missing_ok=True)
        from bumptool import __version__

        for worker, version in sorted(self.client.run(_worker_version).items()):
            if version != __version__:
                raise BumptoolError(f"Dask worker {worker} runs bumptool {version}, this machine {__version__}: "
                                    "install the same version on every worker", self.address)
        for worker, missing in sorted(report.items()):
            if missing:
                what = "the output folder" if missing[0] == str(token_file) else missing[0]
                raise BumptoolError(
                    f"Dask worker {worker} cannot see {what}: inputs and outputs must be on a filesystem shared "
                    f"with every worker, at the same paths (docs/scene.md)", self.address)

    def submit(self, function, spec):
        key = f"bumptool-{spec['id']}-{os.urandom(4).hex()}"
        return self.client.submit(execute_step, function, spec, pure=False, key=key)

    def wait_first(self, running: set) -> set:
        done, _ = self.client.sync(self._wait, list(running), return_when="FIRST_COMPLETED")
        return set(done)

    def result(self, fut) -> dict:
        try:
            return fut.result()
        except Exception as e:  # noqa: BLE001 - a lost worker fails the step, not the build
            return {"ok": False, "error": f"Dask task failed ({type(e).__name__}: {e})", "results": {}, "seconds": 0.0}

    def close(self) -> None:
        self.client.close()


def make_executor(*, jobs: int | None = None, dask: str | None = None, pool: str = "process"):
    """The executor for ``-j``/``--dask``: Dask if an address is given, serial for 1 job, else a local pool."""
    if dask:
        return DaskExecutor(dask)
    jobs = jobs or os.cpu_count() or 1
    if jobs <= 1:
        return SerialExecutor()
    return PoolExecutor(jobs, pool=pool)
