"""Run the benchmark subjects, check their rows, record the machine, write JSON and plots.

The runner imports a subject module (``bumptool.bench.<subject>``) only when
it runs it. Each subject's record is written to ``DIR/<subject>.json``::

    {"subject": "normal", "quick": false, "status": "ok" | "failed",
     "machine": {...}, "started": ISO-8601 UTC, "seconds": wall seconds,
     "load_before": [1, 5, 15 min], "load_after": [...],
     "rows": [{"series", "setting", "seconds", ["error", "error_unit"], ...}],
     "problems": [str], "warnings": [str], "error": str (failed only),
     "plots": [plot specs], "outputs": [paths]}

Rows are validated: the required fields with their types (``error`` and
``error_unit`` together, or neither for a speed-only row), and every number
finite. A non-finite value is replaced by ``null`` in the JSON and
reported in ``problems`` (the run then counts as failed), so the JSON stays
strict JSON. numpy scalars are converted to Python numbers.

Design notes: subjects run in-process, one after the other, never in
parallel, so that one subject's threads do not steal cores from another's
timing; the load average before and after each subject is recorded so a busy
machine shows in the figures.
"""

from __future__ import annotations

import datetime as _dt
import importlib
import json
import math
import os
import platform
import subprocess
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bumptool import __version__
from bumptool.errors import BumptoolError
from bumptool.fileio import write_bytes_atomic
from bumptool.names import BENCH_SUBJECTS as SUBJECTS

QUICK_BUDGET_SECONDS = 10.0
"""The interface's limit for one subject's ``quick`` sweep; slower ones get a warning."""

REQUIRED_FIELDS = {"series": str, "setting": str, "seconds": float}
"""Fields every row must have, with their types (float means any finite real number)."""
ERROR_FIELDS = {"error": float, "error_unit": str}
"""Fields a row has both of, or neither (a speed-only row: it measures time, not an error)."""

_VERSIONED = ("numpy", "numba", "OpenImageIO", "scipy", "trimesh", "xatlas", "pymeshlab", "matplotlib")


def module_name(subject: str) -> str:
    """The import name of a subject's module: ``bumptool.bench.<subject>``."""
    return f"bumptool.bench.{subject}"


def machine_info() -> dict[str, Any]:
    """What produced the figures: CPU, cores, memory, OS, Python and library versions, date.

    Versions come from the installed distributions' metadata, so nothing
    heavy is imported. ``date`` is UTC, ISO 8601; ``git`` is the commit of
    the source tree when it is a git checkout (else null).
    """
    from importlib import metadata

    versions = {}
    for name in _VERSIONED:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count() or 1
    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count() or 1,
        "usable_cores": usable,
        "memory_gib": _memory_gib(),
        "os": f"{platform.system()} {platform.release()}",
        "machine": platform.machine(),
        "python": platform.python_version(),
        "bumptool": __version__,
        "versions": versions,
        "git": _git_commit(),
        "date": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
    }


def load_average() -> list[float] | None:
    """The 1, 5 and 15 minute load averages, or None where the OS has none."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def validate_rows(rows: Any) -> tuple[list[dict[str, Any]], list[str]]:
    """Check and clean a sweep's rows; return ``(rows, problems)``.

    Each row must be a dict with :data:`REQUIRED_FIELDS` and either both or
    none of :data:`ERROR_FIELDS`; numbers must be
    finite (a non-finite one becomes None and is named in ``problems``);
    numpy scalars and arrays become Python numbers and lists; values that are
    not JSON-safe become their ``str`` and are reported.
    """
    problems: list[str] = []
    if not isinstance(rows, (list, tuple)):
        return [], [f"sweep returned {type(rows).__name__}, expected a list of dicts"]
    clean: list[dict[str, Any]] = []
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            problems.append(f"row {i}: {type(row).__name__}, expected a dict")
            continue
        label = f"row {i} ({row.get('series', '?')}, {row.get('setting', '?')})"
        out = {str(k): _jsonable(v, f"{label}: {k}", problems) for k, v in row.items()}
        fields = dict(REQUIRED_FIELDS)
        if any(k in out for k in ERROR_FIELDS):
            fields.update(ERROR_FIELDS)
        for key, kind in fields.items():
            value = out.get(key)
            if key not in out:
                problems.append(f"{label}: missing field {key!r}")
            elif kind is float and not (isinstance(value, (int, float)) and not isinstance(value, bool)):
                if value is not None:  # None: already reported as non-finite
                    problems.append(f"{label}: {key} = {value!r} is not a number")
            elif kind is str and not isinstance(value, str):
                problems.append(f"{label}: {key} = {value!r} is not a string")
        if isinstance(out.get("seconds"), (int, float)) and out["seconds"] < 0:
            problems.append(f"{label}: seconds = {out['seconds']} is negative")
        clean.append(out)
    if not clean and not problems:
        problems.append("sweep returned no rows")
    return clean, problems


def run_subject(subject: str, *, quick: bool, progress: Callable[[], None] | None = None,
                machine: dict[str, Any] | None = None) -> dict[str, Any]:
    """Import and run one subject's sweep; return its record (see the module docstring).

    Never raises for a failing subject: an exception in the subject's import
    (a missing module included) or sweep gives ``status = "failed"`` with the
    error and traceback in the record. KeyboardInterrupt propagates.
    """
    record: dict[str, Any] = {
        "subject": subject,
        "quick": bool(quick),
        "status": "ok",
        "machine": machine if machine is not None else machine_info(),
        "started": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "seconds": 0.0,
        "load_before": load_average(),
        "load_after": None,
        "rows": [],
        "problems": [],
        "warnings": [],
        "plots": [],
        "outputs": [],
    }
    t0 = time.perf_counter()
    try:
        module = importlib.import_module(module_name(subject))
        declared = getattr(module, "SUBJECT", subject)
        if declared != subject:
            record["warnings"].append(f"module declares SUBJECT = {declared!r}, expected {subject!r}")
        record["plots"] = list(getattr(module, "PLOTS", []) or [])
        rows = module.sweep(quick=bool(quick), progress=progress)
    except (Exception, SystemExit) as e:  # noqa: BLE001 - one broken subject must not stop the others
        record["seconds"] = round(time.perf_counter() - t0, 3)
        record["status"] = "failed"
        record["error"] = f"{type(e).__name__}: {e}"
        record["traceback"] = traceback.format_exc()
        record["load_after"] = load_average()
        return record
    record["seconds"] = round(time.perf_counter() - t0, 3)
    record["load_after"] = load_average()
    record["rows"], record["problems"] = validate_rows(rows)
    if record["problems"]:
        record["status"] = "failed"
        record["error"] = f"{len(record['problems'])} invalid value(s) in the rows: {record['problems'][0]}"
    if quick and record["seconds"] > QUICK_BUDGET_SECONDS:
        record["warnings"].append(
            f"quick sweep took {record['seconds']:.1f} s (budget {QUICK_BUDGET_SECONDS:.0f} s per subject)")
    return record


def write_record(record: dict[str, Any], out_dir: str | os.PathLike) -> str:
    """Write ``record`` to ``out_dir/<subject>.json`` atomically (strict JSON); return the path."""
    path = Path(out_dir) / f"{record['subject']}.json"
    text = json.dumps(record, indent=1, allow_nan=False) + "\n"
    write_bytes_atomic(path, text.encode("utf-8"), make_dirs=True)
    return str(path)


def read_record(path: str | os.PathLike) -> dict[str, Any]:
    """Read a subject record written by :func:`write_record`; BumptoolError naming the file if unreadable."""
    try:
        with open(path, encoding="utf-8") as f:
            record = json.load(f)
    except (OSError, ValueError) as e:
        raise BumptoolError(f"not a bench record ({e})", path) from None
    if not isinstance(record, dict) or "subject" not in record or "rows" not in record:
        raise BumptoolError("not a bench record (no subject/rows)", path)
    return record


def run_bench(out_dir: str | os.PathLike, *, quick: bool = False, only: list[str] | None = None,
              plots: bool = True,
              on_start: Callable[[str], Callable[[], None] | None] | None = None,
              on_done: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Run the subjects (all of :data:`SUBJECTS`, or ``only``), write JSON and plots to ``out_dir``.

    on_start(subject) may return the per-row progress callback for that
    subject; on_done(record) is called after each subject's files are written.
    Plots need matplotlib: without it this
    raises BumptoolError naming ``pip install 'bumptool[bench]'`` before any
    subject runs. Returns the records in run order.
    """
    from bumptool.bench import plots as _plots

    subjects = list(SUBJECTS) if not only else [s for s in SUBJECTS if s in set(only)]
    unknown = sorted(set(only or ()) - set(SUBJECTS))
    if unknown:
        raise BumptoolError(f"unknown bench subject(s) {', '.join(unknown)}; expected {', '.join(SUBJECTS)}")
    if plots:
        _plots.require_matplotlib()
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    machine = machine_info()
    records = []
    for subject in subjects:
        progress = on_start(subject) if on_start else None
        record = run_subject(subject, quick=quick, progress=progress, machine=machine)
        if plots and record["rows"]:
            try:
                record["outputs"] = _plots.plot_record(record, out_dir)
            except Exception as e:  # noqa: BLE001 - a bad plot must not lose the measurements
                record["warnings"].append(f"plot failed: {type(e).__name__}: {e}")
        record["outputs"].insert(0, str(Path(out_dir) / f"{subject}.json"))
        write_record(record, out_dir)
        if on_done:
            on_done(record)
        records.append(record)
    return records


def summary_table(records: list[dict[str, Any]]) -> str:
    """A short plain-text table: per subject and series, the fastest row and the most accurate row.

    A speed-only series (no ``error``) shows its fastest time and blank error cells.
    """
    head = ("subject", "series", "rows", "fastest s", "its error", "best error", "its s", "unit")
    lines: list[tuple[str, ...]] = [head]
    for record in records:
        subject = record["subject"]
        if record["status"] == "failed":
            lines.append((subject, "(failed: " + record.get("error", "")[:70] + ")", "", "", "", "", "", ""))
            if not record["rows"]:
                continue
        for series, rows in group_by_series(record["rows"]).items():
            good = [r for r in rows if _num(r.get("seconds")) and _num(r.get("error"))]
            if not good:
                timed = [r for r in rows if _num(r.get("seconds"))]
                if timed:
                    fast = min(timed, key=lambda r: r["seconds"])
                    lines.append((subject, series, str(len(rows)), fmt_number(fast["seconds"]), "", "", "", ""))
                continue
            fast = min(good, key=lambda r: (r["seconds"], r["error"]))
            best = min(good, key=lambda r: (r["error"], r["seconds"]))
            lines.append((subject, series, str(len(rows)), fmt_number(fast["seconds"]), fmt_number(fast["error"]),
                          fmt_number(best["error"]), fmt_number(best["seconds"]), str(best.get("error_unit", ""))))
    widths = [max(len(line[i]) for line in lines if line[2] or line is head) for i in range(len(head))]
    out = []
    for n, line in enumerate(lines):
        cells = [c.ljust(w) if i < 2 or i == len(line) - 1 else c.rjust(w)
                 for i, (c, w) in enumerate(zip(line, widths, strict=False))]
        if not line[2] and n > 0:  # failed: one free-text cell
            cells = [line[0].ljust(widths[0]), line[1]]
        out.append("  ".join(cells).rstrip())
        if n == 0:
            out.append("  ".join("-" * w for w in widths))
    return "\n".join(out)


def group_by_series(rows: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """Rows grouped by their ``series``, in first-seen order."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(str(r.get("series", "?")), []).append(r)
    return groups


def pareto_front(rows: list[dict[str, Any]], x: str = "seconds", y: str = "error") -> list[dict[str, Any]]:
    """The rows no other row beats on both ``x`` and ``y`` (lower is better), sorted by ``x``."""
    pts = sorted((r for r in rows if _num(r.get(x)) and _num(r.get(y))), key=lambda r: (r[x], r[y]))
    front, best = [], math.inf
    for r in pts:
        if r[y] < best:
            front.append(r)
            best = r[y]
    return front


def fmt_number(x: Any) -> str:
    """A number in 3-4 significant digits for tables ("0.0123", "1.23e+06", "12.3")."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return "" if x is None else str(x)
    if isinstance(x, int):
        return str(x)
    if x == 0:
        return "0"
    a = abs(x)
    if a >= 1e5 or a < 1e-3:
        return f"{x:.3g}"
    return f"{x:.4g}" if a < 1000 else f"{x:.0f}"


def _num(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _jsonable(value: Any, where: str, problems: list[str]) -> Any:
    if value is None or isinstance(value, (bool, str)):
        return value
    if hasattr(value, "tolist") and not isinstance(value, (int, float)):  # numpy scalar or array
        value = value.tolist()
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            problems.append(f"{where} = {value} is not finite")
            return None
        return float(value)
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, where, problems) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v, f"{where}.{k}", problems) for k, v in value.items()}
    problems.append(f"{where}: {type(value).__name__} is not JSON-safe")
    return str(value)


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def _memory_gib() -> float | None:
    try:
        with open("/proc/meminfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    return round(int(line.split()[1]) / 2**20, 1)
    except (OSError, ValueError, IndexError):
        pass
    return None


def _git_commit() -> str | None:
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return None
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None
