#!/usr/bin/env python3
"""Regenerate the benchmark figures in docs/ from bench JSON.

    python scripts/bench_docs.py [BENCH_DIR] [--docs DOCS_DIR]

reads ``BENCH_DIR/<subject>.json`` (default ``bench-out``, as written by
``bumptool bench``), copies the plots to ``DOCS_DIR/bench/`` and writes the
generated blocks, between the markers

    <!-- bench:<subject> -->  ...  <!-- /bench:<subject> -->

* ``docs/benchmarks.md``: the summary, one short block per subject (the
  machine, the error-against-time plot, a link to the subject's page);
* ``docs/bench/<subject>.md``: the subject's page, every figure and every
  table (all rows, or per-series medians and the pick-by-budget table);
* ``docs/accuracy.md``: per series, the error's spread and its best setting.

Only the text between the markers is replaced, so the prose around it is
never touched. When a document has no markers for a subject yet, the block is
added at the end of the section whose heading is listed in :data:`PLACES`
(or at the end of the file if that heading is gone; a missing subject page is
created). Each block names the machine, the versions, the date and the load
the figures were measured under, and the command that reproduces them.
Subjects without a JSON file are left as they are.
"""

from __future__ import annotations

import argparse
import re
import shutil
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bumptool.bench.runner import fmt_number, group_by_series, pareto_front, read_record  # noqa: E402
from bumptool.names import BENCH_SUBJECTS as SUBJECTS  # noqa: E402

PLACES = {
    "benchmarks.md": {
        "normal": "## Height to normal",
        "io": "## Image I/O",
        "tangents": "## Tangents",
        "unwrap": "## Unwrap",
        "parallax": "## Preview techniques",
        "cone": "## Cone maps",
        "build": "## Scene build",
        "bake": "## Bake",
        "gpu": "## GPU textures",
    },
    "gpu.md": {
        "gpu": "## Measured",
    },
    "accuracy.md": {
        "normal": "## Height to normal",
        "tangents": "## Tangents",
        "parallax": "## Preview techniques",
    },
}
"""document -> subject -> heading (prefix) of the section the generated block belongs in."""

TITLES = {"normal": "Height to normal", "io": "Image I/O", "tangents": "Tangents", "unwrap": "Unwrap",
          "parallax": "Preview techniques", "cone": "Cone maps", "build": "Scene build", "bake": "Bake",
          "gpu": "GPU textures"}
"""Title of each subject's page, ``docs/bench/<subject>.md``."""

FULL_TABLE_MAX_ROWS = 40
"""Up to this many rows the benchmarks table lists every row; beyond, per-series medians."""

BUDGET_SUBJECTS = ("normal", "parallax")
"""Subjects whose series are alternatives for one job (kernels, techniques), so a per-setting choice
between them means something; elsewhere series are different inputs (contents, meshes)."""

BUDGET_SETTINGS = 8
"""Settings shown in the pick-by-budget table (evenly spread over those shared by 3+ series)."""

MAX_EXTRA_COLUMNS = 7
_REQUIRED = ("series", "setting", "seconds", "error", "error_unit")


def begin_marker(subject: str) -> str:
    """The line that opens a subject's generated block."""
    return f"<!-- bench:{subject} -->"


def end_marker(subject: str) -> str:
    """The line that closes a subject's generated block."""
    return f"<!-- /bench:{subject} -->"


def machine_line(record: dict) -> str:
    """One sentence naming the machine, the versions, the date and the load of a record."""
    m = record.get("machine", {}) or {}
    v = m.get("versions", {}) or {}
    libs = ", ".join(f"{k} {v[k]}" for k in ("numpy", "numba", "OpenImageIO", "xatlas") if v.get(k))
    git = f", git {m['git']}" if m.get("git") else ""
    mode = "quick sweep" if record.get("quick") else "full sweep"
    text = (f"Machine: {m.get('cpu', '?')}, {m.get('cores', '?')} cores ({m.get('usable_cores', '?')} usable), "
            f"{m.get('memory_gib', '?')} GiB, {m.get('os', '?')}, Python {m.get('python', '?')}, {libs}. "
            f"Measured {str(record.get('started', m.get('date', '?')))[:16].replace('T', ' ')} UTC "
            f"(bumptool {m.get('bumptool', '?')}{git}), {mode}, {fmt_number(record.get('seconds'))} s.")
    before, after = record.get("load_before"), record.get("load_after")
    if before:
        cores = m.get("usable_cores") or m.get("cores") or 1
        low = min(before[0], (after or before)[0])
        text += (f" 1-minute load average {before[0]:.2f} before, {after[0]:.2f} after (it counts the bench's own "
                 f"threads, up to {cores} here)" if after else f" Load {before[0]:.2f}")
        text += (f": other work was running ({low:.1f} on {cores} cores even at the quieter end), "
                 "so the times are pessimistic." if low > cores else "; within what the bench itself accounts for.")
    return text


def _command(record: dict) -> str:
    quick = " --quick" if record.get("quick") else ""
    return f"`bumptool bench{quick} --only {record['subject']} -o bench-out && python scripts/bench_docs.py`"


def _extra_columns(rows: list[dict]) -> list[str]:
    counts: dict[str, int] = {}
    for r in rows:
        for k, val in r.items():
            if k in _REQUIRED or isinstance(val, (dict, list)) or val is None:
                continue
            counts[k] = counts.get(k, 0) + 1
    keys = [k for k, n in counts.items() if n * 2 >= len(rows)]
    return keys[:MAX_EXTRA_COLUMNS]


def _median_table(rows: list[dict], columns: list[str]) -> list[str]:
    """Per series: settings, median seconds, median error and the median of each numeric extra column."""
    numeric = [c for c in columns if all(isinstance(r.get(c), (int, float)) and not isinstance(r.get(c), bool)
                                         for r in rows if c in r)]
    head = ["series", "settings", "median s", "median error", "unit", *(f"median {c}" for c in numeric)]
    rule = "|" + "|".join("---" if i in (0, 4) else "--:" for i in range(len(head))) + "|"
    out = ["| " + " | ".join(head) + " |", rule]
    for series, rs in group_by_series(rows).items():
        cells = [_cell(series), str(len(rs)), _cell(statistics.median(r["seconds"] for r in rs)),
                 _cell(statistics.median(r["error"] for r in rs)), _cell(_units(rs))]
        for c in numeric:
            vals = [r[c] for r in rs if isinstance(r.get(c), (int, float))]
            cells.append(_cell(statistics.median(vals)) if vals else "")
        out.append("| " + " | ".join(cells) + " |")
    return out


def _spread(rows: list[dict], n: int) -> list[dict]:
    """At most ``n`` rows, evenly spaced, always keeping the first and the last."""
    if len(rows) <= n:
        return rows
    return [rows[round(i * (len(rows) - 1) / (n - 1))] for i in range(n)]


def _cell(value) -> str:
    return fmt_number(value).replace("|", "\\|")


def _table(rows: list[dict], columns: list[str], unit: str) -> list[str]:
    head = ["series", "setting", "seconds", f"error ({unit})" if unit else "error", *columns]
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" if i < 2 else "--:" for i in range(len(head))) + "|"]
    for r in rows:
        cells = [_cell(r.get("series")), _cell(r.get("setting")), _cell(r.get("seconds")), _cell(r.get("error")),
                 *(_cell(r.get(c)) for c in columns)]
        out.append("| " + " | ".join(cells) + " |")
    return out


def _units(rows: list[dict]) -> str:
    units = sorted({str(r.get("error_unit", "")) for r in rows})
    return units[0] if len(units) == 1 else "/".join(units)


def budget_table(rows: list[dict], *, max_settings: int = BUDGET_SETTINGS) -> list[str]:
    """Which series to pick at which time budget: per setting shared by >= 3 series, the Pareto front across them.

    Each cell lists the front from the fastest to the most accurate, ``series (seconds s, error)``;
    a series missing from a setting's front is beaten there on both time and error by one that is on it.
    """
    by_setting: dict[tuple[str, str], list[dict]] = {}
    for r in rows:  # only rows of the same setting and the same error unit are comparable
        by_setting.setdefault((str(r.get("setting")), str(r.get("error_unit", ""))), []).append(r)
    shared = [(k, v) for k, v in by_setting.items() if len({str(r.get("series")) for r in v}) >= 3]
    if not shared:
        return []
    out = ["Pick by budget: for each setting that three or more series share, the series no other beats on "
           "both time and error, fastest first (seconds, error):", "",
           "| setting | error unit | fastest → most accurate |", "|---|---|---|"]
    for (setting, unit), rs in _spread(shared, max_settings):
        front = pareto_front(rs)
        cells = " → ".join(f"{_cell(r.get('series'))} ({fmt_number(r['seconds'])} s, {fmt_number(r['error'])})"
                           for r in front)
        out.append(f"| {_cell(setting)} | {_cell(unit)} | {cells} |")
    return out + [""]


def _head(record: dict) -> list[str]:
    lines = [f"_Generated by `scripts/bench_docs.py` from `bench-out/{record['subject']}.json`; do not edit "
             f"between the markers. Reproduce: {_command(record)}._", "", machine_line(record), ""]
    if record.get("status") != "ok":
        lines += [f"**This run failed:** {record.get('error', '?')}", ""]
    return lines


def summary_block(record: dict, figures: list[str]) -> list[str]:
    """The generated lines for docs/benchmarks.md: machine, the error-against-time plot, the subject page's link."""
    subject = record["subject"]
    lines = _head(record)
    for fig in figures[:1]:
        lines += [f"![{subject}: error against time](bench/{fig})", ""]
    return lines + [f"Every figure and every setting: [bench/{subject}.md](bench/{subject}.md).", ""]


def subject_block(record: dict, figures: list[str]) -> list[str]:
    """The generated lines for docs/bench/<subject>.md: machine, every figure, the rows (or per-series medians)
    and, for subjects whose series are alternatives, the pick-by-budget table. Speed-only rows (no error) are
    left out of the error tables."""
    rows = [r for r in record["rows"]
            if isinstance(r.get("seconds"), (int, float)) and isinstance(r.get("error"), (int, float))]
    lines = _head(record)
    for fig in figures:
        lines += [f"![{Path(fig).stem.replace('_', ' ')}]({fig})", ""]
    columns = _extra_columns(rows)
    if len(rows) <= FULL_TABLE_MAX_ROWS:
        shown = rows
        if rows:
            lines.append(f"All {len(rows)} settings:")
    else:
        shown = []
        lines.append(f"Medians over each series' settings ({len(rows)} rows; every row is in "
                     f"`bench-out/{record['subject']}.json`):")
        lines += ["", *_median_table(rows, columns), ""]
    if shown:
        lines += ["", *_table(shown, columns, _units(rows)), ""]
    if record["subject"] in BUDGET_SUBJECTS:
        lines += budget_table(rows)
    return lines + speed_table(record["rows"])


def speed_table(rows: list[dict]) -> list[str]:
    """The speed-only rows (seconds, no error: whole commands, peers, first runs) as their own table, with
    their common extra fields (peer seconds, ratios, counts); no lines when there are none."""
    speed = [r for r in rows if isinstance(r.get("seconds"), (int, float)) and not isinstance(r.get("error"),
                                                                                             (int, float))]
    if not speed:
        return []
    columns = _extra_columns(speed)
    head = ["series", "setting", "seconds", *columns]
    out = [f"Speed-only rows ({len(speed)}):", "", "| " + " | ".join(head) + " |",
           "|" + "|".join("---" if i < 2 else "--:" for i in range(len(head))) + "|"]
    for r in speed:
        cells = [_cell(r.get("series")), _cell(r.get("setting")), _cell(r.get("seconds")),
                 *(_cell(r.get(c)) for c in columns)]
        out.append("| " + " | ".join(cells) + " |")
    return out + [""]


def accuracy_block(record: dict, figures: list[str]) -> list[str]:
    """The generated lines for docs/accuracy.md: per series, the error's spread and its best setting."""
    rows = [r for r in record["rows"] if isinstance(r.get("error"), (int, float))]
    lines = [f"_Generated by `scripts/bench_docs.py` from `bench-out/{record['subject']}.json`; do not edit "
             f"between the markers. Reproduce: {_command(record)}._", "", machine_line(record), ""]
    for fig in figures[1:] or figures[:1]:
        lines += [f"![{record['subject']}](bench/{fig})", ""]
    lines += ["| series | settings | unit | best error | best at | median | worst | worst at |",
              "|---|--:|---|--:|---|--:|--:|---|"]
    for series, rs in group_by_series(rows).items():
        best = min(rs, key=lambda r: r["error"])
        worst = max(rs, key=lambda r: r["error"])
        med = statistics.median(r["error"] for r in rs)
        lines.append(f"| {_cell(series)} | {len(rs)} | {_cell(_units(rs))} | {_cell(best['error'])} | "
                     f"{_cell(best.get('setting'))} | "
                     f"{_cell(med)} | {_cell(worst['error'])} | {_cell(worst.get('setting'))} |")
    lines.append("")
    return lines


def level_block(record: dict, figures: list[str]) -> list[str]:
    """The generated lines for docs/gpu.md: rows with a ``level`` as a series x level table of the error,
    then the speed rows (no error) with their seconds."""
    rows = [r for r in record["rows"] if isinstance(r.get("error"), (int, float)) and "level" in r]
    lines = [f"_Generated by `scripts/bench_docs.py` from `bench-out/{record['subject']}.json`; do not edit "
             f"between the markers. Reproduce: {_command(record)}._", "", machine_line(record), ""]
    levels = sorted({r["level"] for r in rows})
    if levels:
        lines += [f"Specular error ({_cell(_units(rows))}) per mip level:", "",
                  "| chain | " + " | ".join(f"level {k}" for k in levels) + " | seconds |",
                  "|---|" + "--:|" * (len(levels) + 1)]
        for series, rs in group_by_series(rows).items():
            by = {r["level"]: r for r in rs}
            cells = " | ".join(_cell(by[k]["error"]) if k in by else "-" for k in levels)
            lines.append(f"| {_cell(series)} | {cells} | {_cell(rs[0]['seconds'])} |")
        lines.append("")
    speed = [r for r in record["rows"] if not isinstance(r.get("error"), (int, float))]
    if speed:
        lines += ["| speed row | setting | seconds |", "|---|---|--:|"]
        lines += [f"| {_cell(r['series'])} | {_cell(r.get('setting'))} | {_cell(r['seconds'])} |" for r in speed]
        lines.append("")
    return lines


def replace_block(text: str, subject: str, body: list[str], heading: str | None) -> str:
    """Put ``body`` between the subject's markers in ``text``; add the markers if absent.

    Markers present: only what lies between them changes. Absent: the block is
    appended to the section starting with ``heading`` (before the next ``## ``
    heading), or to the end of the text.
    """
    begin, end = begin_marker(subject), end_marker(subject)
    block = "\n".join([begin, *body]).rstrip("\n") + "\n" + end
    pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.S)
    if pattern.search(text):
        return pattern.sub(lambda _m: block, text, count=1)
    lines = text.split("\n")
    start = next((i for i, ln in enumerate(lines) if heading and ln.startswith(heading)), None)
    if start is None:
        return text.rstrip("\n") + "\n\n" + block + "\n"
    nxt = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    stop = nxt
    while stop > start + 1 and not lines[stop - 1].strip():
        stop -= 1
    new = lines[:stop] + ["", block] + ([""] if nxt < len(lines) else []) + lines[nxt:]
    return "\n".join(new).rstrip("\n") + "\n"


def main(argv: list[str] | None = None) -> int:
    """Regenerate every subject's blocks from BENCH_DIR; 1 if there is no bench JSON at all."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bench_dir", nargs="?", default="bench-out",
                        help="folder of <subject>.json (default: bench-out)")
    parser.add_argument("--docs", default=str(ROOT / "docs"), help="docs folder (default: the repository's docs/)")
    args = parser.parse_args(argv)
    bench_dir, docs = Path(args.bench_dir), Path(args.docs)
    records = {}
    for subject in SUBJECTS:
        path = bench_dir / f"{subject}.json"
        if path.exists():
            records[subject] = read_record(path)
    if not records:
        print(f"bench_docs: no <subject>.json in {bench_dir}; run `bumptool bench -o {bench_dir}` first",
              file=sys.stderr)
        return 1
    fig_dir = docs / "bench"
    fig_dir.mkdir(parents=True, exist_ok=True)
    figures: dict[str, list[str]] = {}
    for subject, record in records.items():
        figures[subject] = []
        for out in record.get("outputs", []):
            src = bench_dir / Path(out).name
            if src.suffix == ".png" and src.exists():
                shutil.copyfile(src, fig_dir / src.name)
                figures[subject].append(src.name)
    for doc, places in PLACES.items():
        path = docs / doc
        text = path.read_text(encoding="utf-8") if path.exists() else f"# {doc[:-3].title()}\n"
        for subject, heading in places.items():
            if subject not in records:
                continue
            make = {"benchmarks.md": summary_block, "gpu.md": level_block}.get(doc, accuracy_block)
            text = replace_block(text, subject, make(records[subject], figures[subject]), heading)
        path.write_text(text, encoding="utf-8")
        print(f"bench_docs: wrote {path} ({', '.join(s for s in places if s in records)})")
    if "cone" in records:  # docs/cone.md: issue 20's targets and the bake against its peer, from the rows
        from bumptool.bench.cone import bake_table, targets_table

        path = docs / "cone.md"
        rows = records["cone"]["rows"]
        body = [*_head(records["cone"]), "Targets (issue 20) per field and tilt:", "", targets_table(rows), "",
                "Bake (both maps) against the peer on the same height, same run:", "", bake_table(rows), ""]
        path.write_text(replace_block(path.read_text(encoding="utf-8"), "cone-tables", body, None), encoding="utf-8")
        print(f"bench_docs: wrote {path}")
    for subject, record in records.items():
        path = fig_dir / f"{subject}.md"
        text = (path.read_text(encoding="utf-8") if path.exists() else
                f"# {TITLES.get(subject, subject)}: every figure and setting\n\n"
                "Summary and reading: [benchmarks.md](../benchmarks.md).\n")
        path.write_text(replace_block(text, subject, subject_block(record, figures[subject]), None), encoding="utf-8")
        print(f"bench_docs: wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
