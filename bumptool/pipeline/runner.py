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

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bumptool.errors import BumptoolError
from bumptool.fileio import write_bytes_atomic
from bumptool.pipeline.cache import DEFAULT_CACHE_NAME, Cache, State, clean_stale, folder_lock, step_key
from bumptool.pipeline.plan import Plan, Step, make_plan
from bumptool.pipeline.scene import load_scene

REPORT_NAME = "build-report.json"
REASONS = {
    "up-to-date": "up to date: key unchanged and outputs intact",
    "restored": "restored from the cache (same key built before)",
}


def _spec(step: Step, plan: Plan, steps: dict[str, Step]) -> dict[str, Any]:
    out = plan.out_dir
    inputs = dict(step.inputs)
    for role, dep in step.deps.items():
        inputs[role] = str(out / steps[dep].outputs[0])
    primary = step.inputs.get("mesh") or step.inputs.get("height") or next(iter(inputs.values()), step.id)
    return {"id": step.id, "kind": step.kind, "inputs": inputs, "outputs": [str(out / r) for r in step.outputs],
            "folder": str(out / step.folder) if step.folder else None, "options": dict(step.options),
            "primary": primary, "out_dir": str(out)}


def _default_functions() -> dict[str, Callable]:
    from bumptool.pipeline.steps import STEP_FUNCTIONS

    return dict(STEP_FUNCTIONS)


def _algorithms() -> dict[str, int]:
    from bumptool.pipeline.steps import ALGORITHMS

    return ALGORITHMS


def build_scene(scene_path: str | os.PathLike, *, out_dir: str | os.PathLike | None = None, jobs: int | None = None,
                dask: str | None = None, dry_run: bool = False, cache_dir: str | os.PathLike | None = None,
                previews: str | None = None, step_functions: dict[str, Callable] | None = None,
                probe: Callable[[Path], dict] | None = None, events: Callable[[dict], None] | None = None,
                pool: str = "process", executor=None) -> dict[str, Any]:
    """Build ``scene_path`` into ``out_dir`` (default ``out/`` beside the scene); return the report.

    jobs : local workers (default: the core count; 1 runs in this process).
    dask : address of an existing Dask scheduler; inputs and outputs must be on
        a filesystem the workers share (checked before any work).
    dry_run : plan and check the cache only; nothing is written.
    cache_dir : shared cache folder (default ``DIR/.bumptool-cache``); may be read-only.
    previews : 'used' | 'all' | 'none' (default: the scene's ``[defaults] previews``).
    step_functions : kind -> function(spec) -> results, overriding the real operations.
    probe : mesh path -> {"uvs": bool, "tangents": bool}, overriding :func:`bumptool.pipeline.probe.mesh_info`.
    events : called with one JSON-safe dict per event (plan, step, done).

    The report (also written to ``DIR/build-report.json`` unless ``dry_run``)
    lists every step with its status (ran, up-to-date, restored, failed,
    blocked), why it is needed, its outputs and seconds; ``ok`` is False if any
    step failed. Scene errors raise SceneError before any work.
    """
    t_start = time.perf_counter()
    emit = events or (lambda e: None)
    scene = load_scene(scene_path)
    out = Path(os.path.abspath(out_dir if out_dir is not None else scene.root / "out"))
    if out.exists() and not out.is_dir():
        raise BumptoolError("output folder is a file", out)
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
    for s in plan.steps:
        if state.is_current(s.id, keys[s.id], out):
            status[s.id] = "up-to-date"
            previous[s.id] = state.steps[s.id].get("results", {})
        elif (manifest := cache.lookup(keys[s.id])) is not None:
            in_cache[s.id] = manifest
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
        emit({"event": "done", **report})
        return report

    with folder_lock(out):
        return _execute(plan, state, cache, keys, status, in_cache, records, step_functions=step_functions, jobs=jobs,
                        dask=dask, pool=pool, executor=executor, emit=emit, t_plan=t_plan, t_start=t_start,
                        used_probes=used_probes)


def _execute(plan: Plan, state: State, cache: Cache, keys, status, in_cache, records, *, step_functions, jobs, dask,
             pool, executor, emit, t_plan, t_start, used_probes) -> dict[str, Any]:
    """Run the steps that are not up to date; save the state after each; write the report."""
    out = plan.out_dir
    steps = plan.by_id()
    clean_stale(out)
    functions = {**_default_functions(), **(step_functions or {})} if any(
        s.id not in status for s in plan.steps) else dict(step_functions or {})
    to_do = [s for s in plan.steps if s.id not in status]
    emit({"event": "plan", "steps": len(plan.steps), "to_do": len(to_do),
          "up_to_date": len(plan.steps) - len(to_do)})
    warnings: list[str] = []
    ex = None
    finished: dict[str, bool] = {sid: True for sid in status}
    running: dict[Any, Step] = {}
    pending = list(to_do)

    def finish(s: Step, st: str, **fields) -> None:
        status[s.id] = st
        finished[s.id] = st in ("ran", "restored", "up-to-date")
        records[s.id].update(status=st, **fields)
        emit({"event": "step", "id": s.id, "status": st, "seconds": records[s.id]["seconds"],
              **({"error": fields["error"]} if "error" in fields else {})})

    try:
        while pending or running:
            progressed = False
            for s in list(pending):
                if not all(d in finished for d in s.deps.values()):
                    continue
                pending.remove(s)
                progressed = True
                bad = [d for d in s.deps.values() if not finished[d]]
                if bad:
                    finish(s, "blocked", reason=f"not run: depends on failed step {bad[0]}")
                elif s.error:
                    finish(s, "failed", error=s.error)
                elif s.id in in_cache and _try_restore(cache, in_cache[s.id], s, keys[s.id], state, out, records):
                    finish(s, "restored")
                    state.save()
                else:
                    if ex is None:
                        ex = executor or _executor(jobs, dask, pool, out, plan)
                    running[ex.submit(functions[s.kind], _spec(s, plan, steps))] = s
            if not running:
                if not progressed and pending:
                    raise RuntimeError("build bug: steps left that can never become ready")
                continue
            for fut in ex.wait_first(set(running)):
                s = running.pop(fut)
                res = ex.result(fut)
                records[s.id]["seconds"] = res.get("seconds", 0.0)
                records[s.id]["pid"] = res.get("pid")
                if res.get("ok"):
                    error = _record_outputs(s, res.get("results", {}), keys[s.id], state, cache, out, records)
                    if error is None:
                        finish(s, "ran")
                        state.save()
                        continue
                    res = {**res, "ok": False, "error": error}
                state.forget(s.id)
                finish(s, "failed", error=res.get("error") or "unknown error",
                       **({"traceback": res["traceback"]} if res.get("traceback") else {}))
    finally:
        if ex is not None and ex is not executor:
            ex.close()
        state.probes = used_probes or state.probes
        state.save()
    warnings += cache.problems
    planned = {s.id for s in plan.steps}
    stale = sorted(rel for sid, rec in state.steps.items() if sid not in planned for rel in rec.get("files", {})
                   if (out / rel).exists())
    if stale:
        warnings.append(f"{len(stale)} output(s) of steps no longer in the scene are left in place (not deleted): "
                        + ", ".join(stale[:5]) + (" ..." if len(stale) > 5 else ""))
    report = _report(plan, records, warnings, cache, ex, t_plan, t_start, dry_run=False,
                     rehashed=state.fingerprints.rehashed)
    report["stale_outputs"] = stale
    write_bytes_atomic(out / REPORT_NAME, (_json(report) + "\n").encode())
    emit({"event": "done", **{k: report[k] for k in ("ok", "summary", "seconds")}})
    return report


def _executor(jobs, dask, pool, out: Path, plan: Plan):
    from bumptool.pipeline.executors import make_executor

    ex = make_executor(jobs=jobs, dask=dask, pool=pool)
    if dask:
        inputs = sorted({p for s in plan.steps for p in s.inputs.values()})
        try:
            ex.check_shared(out, inputs)
        except BaseException:
            ex.close()
            raise
    return ex


def _try_restore(cache: Cache, manifest: dict, s: Step, key: str, state: State, out: Path, records) -> bool:
    try:
        files = cache.restore(manifest, out)
    except (OSError, ValueError, KeyError, TypeError):
        return False  # a corrupt entry is a miss: run the step
    missing = [r for r in s.outputs if r not in files]
    if missing:
        return False
    if s.folder:  # a folder step owns its folder: drop files the restored version does not have
        for p in sorted((out / s.folder).iterdir()):
            if p.is_file() and f"{s.folder}/{p.name}" not in files:
                p.unlink()
    state.set_step(s.id, key, files, manifest.get("results", {}))
    records[s.id]["results"] = manifest.get("results", {})
    return True


def _record_outputs(s: Step, results: dict, key: str, state: State, cache: Cache | None, out: Path,
                    records) -> str | None:
    """Check and fingerprint what a step wrote; store it in the cache. Returns an error or None."""
    written = [Path(p) for p in results.get("outputs", [])] or [out / r for r in s.outputs]
    for rel in s.outputs:
        if not (out / rel).is_file():
            return f"{out / rel}: the step finished but did not write this output"
    files: dict[str, list] = {}
    for p in written:
        p = Path(os.path.abspath(p))
        try:
            rel = p.relative_to(out).as_posix()
        except ValueError:
            return f"{p}: the step wrote outside the output folder"
        files[rel] = state.fingerprints.record(p)
        state.fingerprints.table.pop(str(p), None)  # outputs are tracked per step, not as inputs
    clean = {k: v for k, v in results.items() if k != "outputs"}
    records[s.id]["results"] = clean
    records[s.id]["warnings"] = list(results.get("warnings", [])) + _plan_mismatches(s, results)
    state.set_step(s.id, key, files, _jsonable(clean))
    if cache is not None:
        cache.store(key, files, out, _jsonable(clean))
    return None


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
