"""Run a plan: keys, up-to-date checks, cache restores, scheduling, failures, the report.

:func:`build_scene` is the library entry point behind ``bumptool build``. A
step runs when every step it depends on has finished well; a failed step
blocks only its dependents, and every other step still builds. The state file
is saved after each finished step, so a build killed part way keeps what it
finished and the next build does the rest.

Step functions are looked up by kind in ``step_functions`` (default:
:data:`bumptool.pipeline.steps.STEP_FUNCTIONS`), so tests can inject tiny fakes.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import secrets
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bumptool.errors import BumptoolError
from bumptool.pipeline.cache import (
    DEFAULT_CACHE_NAME,
    LOCK_NAME,
    REPORT_NAME,
    STATE_NAME,
    WORK_NAME,
    Cache,
    State,
    folder_lock,
    remove_own_temps,
    step_key,
    write_private,
)
from bumptool.pipeline.plan import Plan, Step, make_plan
from bumptool.pipeline.scene import load_scene

REASONS = {
    "up-to-date": "up to date: key unchanged and outputs intact",
    "restored": "restored from the cache (same key built before)",
}


MARKER = ".worker-pid"
"""In a step's work folder: the pid of the worker running it (names the asset when a worker dies)."""


def _spec(step: Step, plan: Plan, steps: dict[str, Step], work: Path) -> dict[str, Any]:
    """What a step function gets: inputs at their final paths, outputs inside the step's work folder."""
    out = plan.out_dir
    inputs = dict(step.inputs)
    for role, dep in step.deps.items():
        inputs[role] = str(out / steps[dep].outputs[0])
    primary = step.inputs.get("mesh") or step.inputs.get("height") or next(iter(inputs.values()), step.id)
    return {"id": step.id, "kind": step.kind, "inputs": inputs, "outputs": [str(work / r) for r in step.outputs],
            "folder": str(work / step.folder) if step.folder else None, "options": dict(step.options),
            "primary": primary, "out_dir": str(out), "work_dir": str(work), "marker": str(work / MARKER)}


def _default_functions() -> dict[str, Callable]:
    from bumptool.pipeline.steps import STEP_FUNCTIONS

    return dict(STEP_FUNCTIONS)


def _algorithms() -> dict[str, int]:
    from bumptool.pipeline.steps import ALGORITHMS

    return ALGORITHMS


def check_own_files(out: Path) -> None:
    """Refuse to build when a path the build keeps for itself is taken by something else (a folder, a socket)."""
    for name, what in ((STATE_NAME, "the build state file"), (REPORT_NAME, "the build report"),
                       (LOCK_NAME, "the build lock file")):
        p = out / name
        if (p.exists() or p.is_symlink()) and not p.is_file():
            kind = "folder" if p.is_dir() else "broken link" if p.is_symlink() else "special file"
            raise BumptoolError(f"{what} is a {kind}, not a file; move it out of the way and build again", p)
    work = out / WORK_NAME
    if (work.exists() or work.is_symlink()) and (work.is_symlink() or not work.is_dir()):
        raise BumptoolError("the build's work folder is not a folder; move it out of the way and build again", work)


def _missing_ancestors(folder: Path) -> list[Path]:
    """``folder`` and its parents that do not exist yet, deepest first (what a build would create)."""
    missing = []
    p = folder
    while not p.exists() and not p.is_symlink() and p != p.parent:
        missing.append(p)
        p = p.parent
    return missing


OWN_NAMES = (LOCK_NAME, STATE_NAME, REPORT_NAME, WORK_NAME, DEFAULT_CACHE_NAME, ".bumptool-dask-check")
"""The build's own entries in an output folder (what a failed build may have created there)."""


def _own_entries(out: Path) -> set[Path]:
    return {out / n for n in OWN_NAMES if (out / n).exists() or (out / n).is_symlink()}


def _undo_new_entries(out: Path, before: set[Path], created: list[Path]) -> None:
    """After a build that failed before it placed any output: remove the build's own entries that it
    created (lock, state, work folder, default cache), then the folders it created, if empty."""
    for p in sorted(_own_entries(out) - before):
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                p.unlink()
    for folder in created:  # deepest first; only folders that are empty now
        with contextlib.suppress(OSError):
            folder.rmdir()


def build_scene(scene_path: str | os.PathLike, *, out_dir: str | os.PathLike | None = None, jobs: int | None = None,
                dask: str | None = None, dry_run: bool = False, cache_dir: str | os.PathLike | None = None,
                previews: str | None = None, verify: bool = False, prune: bool = False,
                step_functions: dict[str, Callable] | None = None,
                probe: Callable[[Path], dict] | None = None, events: Callable[[dict], None] | None = None,
                pool: str = "process", executor=None) -> dict[str, Any]:
    """Build ``scene_path`` into ``out_dir`` (default ``out/`` beside the scene); return the report.

    jobs : local workers (default: the core count; 1 runs in this process).
    dask : address of an existing Dask scheduler; inputs and outputs must be on
        a filesystem the workers share (checked before any work).
    dry_run : plan and check the cache only; nothing is written.
    cache_dir : shared cache folder (default ``DIR/.bumptool-cache``); may be read-only.
    previews : 'used' | 'all' | 'none' (default: the scene's ``[defaults] previews``).
    verify : re-hash every previous output instead of trusting an unchanged (size, mtime).
    prune : remove outputs of steps no longer in the scene (only files that still
        hold what the build wrote); without it they are listed and kept.
    step_functions : kind -> function(spec) -> results, overriding the real operations.
    probe : mesh path -> {"uvs": bool, "tangents": bool}, overriding :func:`bumptool.pipeline.probe.mesh_info`.
    events : called with one JSON-safe dict per event (plan, step, done).

    The report (also written to ``DIR/build-report.json`` unless ``dry_run``)
    lists every step with its status (ran, up-to-date, restored, failed,
    blocked), why it is needed, its outputs and seconds; ``ok`` is False if any
    step failed. Scene errors raise SceneError before any work; a full disk
    raises BumptoolError (one line) after the running steps end.
    """
    t_start = time.perf_counter()
    emit = events or (lambda e: None)
    scene = load_scene(scene_path)
    out = Path(os.path.abspath(out_dir if out_dir is not None else scene.root / "out"))
    if out.exists() and not out.is_dir():
        raise BumptoolError("output folder is a file", out)
    check_own_files(out)
    state = State(out)
    fps = state.fingerprints
    used_probes: dict[str, dict] = {}

    def cached_probe(path: Path) -> dict:
        sha = fps.digest(path)
        info = state.probes.get(sha)
        if probe is None:
            from bumptool.pipeline.probe import PROBE_VERSION, mesh_info

            if info is None or info.get("probe_version") != PROBE_VERSION:
                info = mesh_info(path)  # no answer yet, or one from an older probe
        elif info is None:
            info = probe(path)
        used_probes[sha] = info
        return info

    plan = make_plan(scene, out, previews=previews, probe=cached_probe)
    algorithms = _algorithms()
    keys: dict[str, str] = {}
    for s in plan.steps:
        shas = {}
        for role, path in s.inputs.items():
            try:
                shas[role] = fps.digest(path)
            except OSError as e:
                s.error = s.error or f"{path}: cannot read input ({e.strerror or e})"
        keys[s.id] = step_key(s.kind, algorithms.get(s.kind, 0), s.options, shas,
                              {r: keys[d] for r, d in s.deps.items()}, s.outputs + ([s.folder] if s.folder else []))
    cache = Cache(Path(cache_dir) if cache_dir else out / DEFAULT_CACHE_NAME)
    status: dict[str, str] = {}
    in_cache: dict[str, dict] = {}
    previous: dict[str, dict] = {}
    changed: list[str] = []
    for s in plan.steps:
        if state.is_current(s.id, keys[s.id], out, verify=verify, mismatched=changed):
            status[s.id] = "up-to-date"
            previous[s.id] = state.steps[s.id].get("results", {})
        elif (manifest := cache.lookup(keys[s.id])) is not None:
            in_cache[s.id] = manifest
    verified = None
    if verify:
        verified = {"outputs": sum(len(state.steps[s.id].get("files", {})) for s in plan.steps
                                   if state.steps.get(s.id, {}).get("key") == keys[s.id]), "changed": changed}
    t_plan = time.perf_counter() - t_start
    records: dict[str, dict] = {s.id: {"id": s.id, "kind": s.kind, "why": s.why, "notes": s.notes,
                                       "key": keys[s.id][:16], "outputs": s.outputs, "seconds": 0.0,
                                       "warnings": []} for s in plan.steps}
    for sid, results in previous.items():
        records[sid]["results"] = results  # from the build that made the outputs
    if dry_run:
        for s in plan.steps:
            st = status.get(s.id) or ("in-cache" if s.id in in_cache else "will-run")
            if s.error:
                st = "will-fail"
            records[s.id]["status"] = st
            if s.error:
                records[s.id]["error"] = s.error
        report = _report(plan, records, [], cache, None, t_plan, t_start, dry_run=True, rehashed=fps.rehashed)
        if verified is not None:
            report["verified"] = verified
        emit({"event": "done", **report})
        return report

    ex = None
    if dask and executor is None and any(s.id not in status and not s.error for s in plan.steps):
        from bumptool.pipeline.executors import make_executor

        ex = make_executor(dask=dask)  # before anything is created: an unreachable scheduler leaves nothing behind
    run = Run(plan=plan, state=state, cache=cache, keys=keys, status=status, in_cache=in_cache, records=records,
              functions=step_functions, jobs=jobs, dask=dask, pool=pool, executor=executor, ex=ex, emit=emit,
              t_plan=t_plan, t_start=t_start, used_probes=used_probes, verified=verified, prune=prune)
    created = _missing_ancestors(out)
    before = _own_entries(out)
    try:
        with folder_lock(out):
            return run.execute()
    except OSError as e:  # the build's own writes (state, work folders, report): the file system's answer
        from bumptool.pipeline.executors import ENVIRONMENT_ERRNOS, os_error_line

        if run.placed == 0:
            _undo_new_entries(out, before, created)
        if e.errno not in ENVIRONMENT_ERRNOS:
            raise
        raise BumptoolError(os_error_line(e, str(out))) from None
    except BaseException:
        if run.placed == 0:
            _undo_new_entries(out, before, created)
        raise


@dataclass
class Run:
    """One build's execution: schedule the steps that are not up to date, place their outputs, save the state."""

    plan: Plan
    state: State
    cache: Cache
    keys: dict[str, str]
    status: dict[str, str]
    in_cache: dict[str, dict]
    records: dict[str, dict]
    functions: dict[str, Callable] | None
    jobs: int | None
    dask: str | None
    pool: str
    executor: Any
    ex: Any
    emit: Callable[[dict], None]
    t_plan: float
    t_start: float
    used_probes: dict[str, dict]
    verified: dict | None
    prune: bool
    placed: int = 0
    warnings: list[str] = field(default_factory=list)

    @property
    def out(self) -> Path:
        return self.plan.out_dir

    def new_work(self) -> Path:
        """A fresh work folder, registered in the state (and the state saved) before it is made."""
        rel = f"{WORK_NAME}/w-{secrets.token_hex(8)}"
        self.state.temps.append(rel)
        self.state.save()
        work = self.out / rel
        work.mkdir(parents=True)
        return work

    def drop_work(self, work: Path) -> None:
        shutil.rmtree(work, ignore_errors=True)
        rel = work.relative_to(self.out).as_posix()
        if rel in self.state.temps:
            self.state.temps.remove(rel)

    def execute(self) -> dict[str, Any]:
        """Run the steps that are not up to date; save the state after each; write the report."""
        plan, state, out, status, records = self.plan, self.state, self.out, self.status, self.records
        steps = plan.by_id()
        remove_own_temps(state, out)
        to_do = [s for s in plan.steps if s.id not in status]
        functions = {**_default_functions(), **(self.functions or {})} if to_do else dict(self.functions or {})
        self.emit({"event": "plan", "steps": len(plan.steps), "to_do": len(to_do),
                   "up_to_date": len(plan.steps) - len(to_do)})
        ex = self.ex
        if ex is not None and self.dask:
            ex.check_shared(out, sorted({p for s in plan.steps for p in s.inputs.values()}))
        finished: dict[str, bool] = {sid: True for sid in status}
        running: dict[Any, tuple[Step, Path]] = {}
        pending = list(to_do)
        fatal: str | None = None

        def finish(s: Step, st: str, **fields) -> None:
            status[s.id] = st
            finished[s.id] = st in ("ran", "restored", "up-to-date")
            records[s.id].update(status=st, **fields)
            self.emit({"event": "step", "id": s.id, "status": st, "seconds": records[s.id]["seconds"],
                       **({"error": fields["error"]} if "error" in fields else {})})

        try:
            while pending or running:
                progressed = False
                for s in list(pending):
                    if fatal is not None:
                        break
                    if not all(d in finished for d in s.deps.values()):
                        continue
                    pending.remove(s)
                    progressed = True
                    bad = [d for d in s.deps.values() if not finished[d]]
                    if bad:
                        finish(s, "blocked", reason=f"not run: depends on failed step {bad[0]}")
                        continue
                    if s.error:
                        finish(s, "failed", error=s.error)
                        continue
                    restored = self.try_restore(s) if s.id in self.in_cache else False
                    if restored is True:
                        finish(s, "restored")
                        state.save()
                        continue
                    if isinstance(restored, tuple):  # writing the restored files failed (a full disk)
                        finish(s, "failed", error=restored[0])
                        fatal = restored[0] if restored[1] else fatal
                        continue
                    if ex is None:
                        ex = self.ex = self.executor or _executor(self.jobs, self.pool)
                    work = self.new_work()
                    try:
                        fut = ex.submit(functions[s.kind], _spec(s, plan, steps, work))
                    except BaseException:  # -j 1 runs the step inside submit: SIGTERM may land there
                        self.drop_work(work)
                        raise
                    running[fut] = (s, work)
                if fatal is not None and not running:
                    for s in pending:
                        finish(s, "blocked", reason="not run: the build stopped (no space left on device)")
                    pending.clear()
                    break
                if not running:
                    if not progressed and pending:
                        raise RuntimeError("build bug: steps left that can never become ready")
                    continue
                for fut in ex.wait_first(set(running)):
                    s, work = running.pop(fut)
                    res = ex.result(fut)
                    if res.get("error"):  # name the output by its final path, not the work folder's
                        res["error"] = res["error"].replace(str(work), str(self.out))
                    records[s.id]["seconds"] = res.get("seconds", 0.0)
                    records[s.id]["pid"] = res.get("pid")
                    if "check_seconds" in res:
                        records[s.id]["check_seconds"] = res["check_seconds"]
                    if res.get("ok"):
                        error, is_fatal = self.place(s, work, res.get("results", {}), res.get("checked") or {})
                        if error is None:
                            self.drop_work(work)
                            finish(s, "ran")
                            state.save()
                            continue
                        res = {**res, "ok": False, "error": error, "fatal": is_fatal}
                    self.drop_work(work)
                    state.forget(s.id)
                    if res.get("fatal") and fatal is None:
                        fatal = res.get("error")
                    finish(s, "failed", error=res.get("error") or "unknown error",
                           **({"traceback": res["traceback"]} if res.get("traceback") else {}))
        except BaseException:  # SIGTERM (Terminated), Ctrl-C, a bug: stop the workers now, not after their steps
            if ex is not None and ex is not self.executor and hasattr(ex, "abort"):
                ex.abort()
            raise
        finally:
            if ex is not None and ex is not self.executor:
                ex.close()
            for _s, work in running.values():
                self.drop_work(work)
            state.probes = self.used_probes or state.probes
            try:
                state.save()
            except OSError:
                if fatal is None:
                    raise
        return self.finish_report(fatal)

    def finish_report(self, fatal: str | None) -> dict[str, Any]:
        plan, state, out = self.plan, self.state, self.out
        warnings = self.warnings + self.cache.problems
        if self.verified and self.verified["changed"]:
            ch = self.verified["changed"]
            warnings.append(f"--verify: {len(ch)} output(s) no longer hold what the build wrote and were built again: "
                            + ", ".join(ch[:5]) + (" ..." if len(ch) > 5 else ""))
        stale, pruned, kept = self.stale_outputs()
        if stale and not self.prune:
            warnings.append(f"{len(stale)} output(s) of steps no longer in the scene are left in place "
                            "(--prune removes them): " + ", ".join(stale[:5]) + (" ..." if len(stale) > 5 else ""))
        if kept:
            warnings.append(f"--prune: {len(kept)} stale output(s) were edited since the build wrote them "
                            "and are kept: "
                            + ", ".join(kept[:5]) + (" ..." if len(kept) > 5 else ""))
        report = _report(plan, self.records, warnings, self.cache, self.ex, self.t_plan, self.t_start, dry_run=False,
                         rehashed=state.fingerprints.rehashed)
        report["stale_outputs"] = stale if not self.prune else kept
        report["pruned"] = pruned
        report["cache_evicted"] = list(self.cache.evicted)
        if self.verified is not None:
            report["verified"] = self.verified
        if fatal is not None:
            with contextlib.suppress(OSError):
                write_private(out, out / REPORT_NAME, (_json(report) + "\n").encode())
            done = sum(1 for r in report["steps"] if r["status"] in ("ran", "restored", "up-to-date"))
            raise BumptoolError(f"{fatal} (the build stopped: {done} of {len(report['steps'])} steps done; "
                                "free some space and build again)")
        try:
            write_private(out, out / REPORT_NAME, (_json(report) + "\n").encode())
        except OSError as e:
            from bumptool.pipeline.executors import os_error_line

            raise BumptoolError(os_error_line(e, str(out / REPORT_NAME))) from None
        self.emit({"event": "done", **{k: report[k] for k in ("ok", "summary", "seconds")}})
        return report

    def stale_outputs(self) -> tuple[list[str], list[str], list[str]]:
        """(stale, pruned, kept): files placed for steps no longer planned; --prune removes the intact ones."""
        state, out = self.state, self.out
        planned = {s.id for s in self.plan.steps}
        current = {o for s in self.plan.steps for o in s.outputs}
        current |= {rel for sid in planned for rel in state.steps.get(sid, {}).get("files", {})}
        stale = []
        for rel in sorted(state.owned):
            if rel in current:
                continue
            if not (out / rel).is_file():
                del state.owned[rel]  # gone (removed by hand, or never restored)
                continue
            stale.append(rel)
        pruned, kept = [], []
        if self.prune:
            for rel in stale:
                if state.owns_as_written(out, rel):
                    (out / rel).unlink()
                    del state.owned[rel]
                    pruned.append(rel)
                    _remove_empty_parents(out / rel, out)
                else:
                    kept.append(rel)
            for sid in [sid for sid in state.steps if sid not in planned]:
                del state.steps[sid]
            state.save()
        return stale, pruned, kept

    def try_restore(self, s: Step) -> bool | tuple[str, bool]:
        """Restore ``s`` from the cache: True, False (a miss: run it) or (error, fatal) when placing failed."""
        from bumptool.pipeline.integrity import IncompleteOutput

        manifest = self.in_cache[s.id]
        try:
            blobs = self.cache.fetch(manifest)
        except (IncompleteOutput, KeyError, TypeError) as e:
            self.warnings.append(f"{s.id}: the cache entry was bad ({e}) and is removed; the step runs")
            return False
        if [r for r in s.outputs if r not in blobs]:
            return False
        work = self.new_work()
        try:
            checked = {}
            for rel, data in blobs.items():
                (work / rel).parent.mkdir(parents=True, exist_ok=True)
                with open(work / rel, "wb") as f:
                    f.write(data)
                    f.flush()
                    os.fsync(f.fileno())
                checked[rel] = (len(data), hashlib.sha256(data).hexdigest())
            files = self.install(s, work, checked)
        except OSError as e:
            from bumptool.pipeline.executors import NO_SPACE_ERRNOS, os_error_line

            return os_error_line(e, str(self.out / s.outputs[0])), e.errno in NO_SPACE_ERRNOS
        finally:
            self.drop_work(work)
        results = manifest.get("results", {})
        self.state.set_step(s.id, self.keys[s.id], files, results)
        self.records[s.id]["results"] = results
        return True

    def place(self, s: Step, work: Path, results: dict, checked_by_worker: dict) -> tuple[str | None, bool]:
        """Check what a step wrote in its work folder, move it into place, record it, store it in the cache.

        ``checked_by_worker``: path -> [size, sha256] or the reason it failed,
        from the worker's own check; a file it does not cover, or whose size
        changed since, is checked here. Returns (error, fatal): an output that
        is missing, empty, truncated or does not decode fails the step and
        never gets its final name.
        """
        from bumptool.pipeline.integrity import IncompleteOutput, check_file

        out = self.out
        written = [Path(p) for p in results.get("outputs", [])] or [work / r for r in s.outputs]
        rels = []
        for p in written:
            try:
                rels.append(Path(os.path.abspath(p)).relative_to(work).as_posix())
            except ValueError:
                return f"{p}: the step wrote outside its work folder", False
        for rel in s.outputs:
            if rel not in rels or not (work / rel).is_file():
                return f"{out / rel}: the step finished but did not write this output", False
        checked = {}
        for rel in rels:
            entry = checked_by_worker.get(str(work / rel))
            if isinstance(entry, str):
                return f"{out / rel}: the step wrote an incomplete file ({entry}); it is not used", False
            try:
                if entry is not None and os.stat(work / rel).st_size == entry[0]:
                    checked[rel] = (entry[0], entry[1])
                else:
                    checked[rel] = check_file(work / rel)
            except IncompleteOutput as e:
                return f"{out / rel}: the step wrote an incomplete file ({e}); it is not used", False
            except OSError as e:
                from bumptool.pipeline.executors import NO_SPACE_ERRNOS, os_error_line

                return os_error_line(e, str(out / rel)), e.errno in NO_SPACE_ERRNOS
        try:
            files = self.install(s, work, checked)
        except OSError as e:
            from bumptool.pipeline.executors import NO_SPACE_ERRNOS, os_error_line

            return os_error_line(e, str(out / s.outputs[0])), e.errno in NO_SPACE_ERRNOS
        clean = _jsonable({k: v for k, v in results.items() if k != "outputs"})
        clean = json.loads(json.dumps(clean).replace(json.dumps(str(work))[1:-1], json.dumps(str(out))[1:-1]))
        self.records[s.id]["results"] = clean
        self.records[s.id]["warnings"] = list(results.get("warnings", [])) + _plan_mismatches(s, results)
        self.state.set_step(s.id, self.keys[s.id], files, clean)
        self.cache.store(self.keys[s.id], files, out, clean)
        return None, False

    def install(self, s: Step, work: Path, checked: dict[str, tuple[int, str]]) -> dict[str, list]:
        """Rename checked files from ``work`` to their final names; a folder step drops its own superseded files.

        Returns rel -> [size, mtime_ns, sha256] as now on disk. Only files the
        build placed and that still hold its bytes are ever removed.
        """
        out, state = self.out, self.state
        files: dict[str, list] = {}
        for rel, (size, sha) in sorted(checked.items()):
            target = out / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(work / rel, target)
            st = os.stat(target)
            if st.st_size != size:
                raise OSError(errno.EIO, "size changed while it was moved into place", str(target))
            files[rel] = [st.st_size, st.st_mtime_ns, sha]
            state.owned[rel] = sha
        self.placed += 1
        if s.folder:
            prefix = s.folder + "/"
            for rel in sorted(state.owned):
                if rel.startswith(prefix) and rel not in files and state.owns_as_written(out, rel):
                    (out / rel).unlink()
                    del state.owned[rel]
        return files


def _remove_empty_parents(path: Path, stop: Path) -> None:
    p = path.parent
    while p != stop and stop in p.parents:
        try:
            p.rmdir()
        except OSError:
            return
        p = p.parent


def _executor(jobs, pool):
    from bumptool.pipeline.executors import make_executor

    return make_executor(jobs=jobs, pool=pool)


def _plan_mismatches(s: Step, results: dict) -> list[str]:
    """Say so when the operation did something other than the plan expected (e.g. a glTF source's own normal map)."""
    notes = []
    planned_t = s.notes.get("tangents", "").split(":")[0]
    if "tangents" in results and planned_t and results["tangents"] != planned_t:
        notes.append(f"planned tangents {planned_t!r}, the export reports {results['tangents']!r}")
    planned_u = s.options.get("unwrap")
    if "unwrapped" in results and planned_u in ("never", "force") and results["unwrapped"] != (planned_u == "force"):
        notes.append(f"planned unwrap {planned_u!r}, the export reports unwrapped = {results['unwrapped']}")
    return notes


def _jsonable(obj):
    import json

    return json.loads(json.dumps(obj, default=str))


def _json(obj) -> str:
    import json

    return json.dumps(obj, indent=1, default=str)


def _report(plan: Plan, records: dict[str, dict], warnings: list[str], cache, ex, t_plan: float, t_start: float,
            *, dry_run: bool, rehashed: list[str]) -> dict[str, Any]:
    steps = [records[s.id] for s in plan.steps]
    for r in steps:
        r.setdefault("status", "up-to-date")
        if r["status"] in REASONS:
            r.setdefault("reason", REASONS[r["status"]])
        r["warnings"] = list(r.get("warnings", []))
    counts: dict[str, int] = {}
    for r in steps:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    ran = [r["id"] for r in steps if r["status"] == "ran"]
    failed = [{"id": r["id"], "error": r["error"]} for r in steps if r["status"] in ("failed", "will-fail")]
    skipped = [{"id": r["id"], "reason": r.get("reason", r["status"])} for r in steps
               if r["status"] in ("up-to-date", "restored", "blocked")]
    if dry_run:
        summary = f"{len(steps)} steps planned: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
    elif not ran and not failed and not counts.get("restored"):
        summary = f"nothing to do: all {len(steps)} steps up to date"
    else:
        summary = f"{len(steps)} steps: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
    all_warnings = list(warnings) + [f"{r['id']}: {w}" for r in steps for w in r["warnings"]]
    return {
        "command": "build", "ok": not failed, "dry_run": dry_run, "summary": summary,
        "scene": str(plan.scene.path), "out_dir": str(plan.out_dir), "previews": plan.previews,
        # as every command's --json: the files read (the scene first) and written (relative to out_dir)
        "inputs": [str(plan.scene.path)] + sorted({str(p) for s in plan.steps for p in s.inputs.values()}
                                                 - {str(plan.scene.path)}),
        "outputs": [o for s in plan.steps for o in s.outputs],
        "cache": str(cache.folder) if cache is not None else None,
        "cache_writable": None if dry_run else cache.writable,
        "executor": getattr(ex, "name", None), "counts": counts, "ran": ran, "skipped": skipped,
        "failed": failed, "not_needed": plan.not_needed, "rehashed": list(rehashed), "steps": steps,
        "warnings": all_warnings,
        "seconds": {"plan": round(t_plan, 6), "total": round(time.perf_counter() - t_start, 6)},
    }
