"""bumptool bench: the CI smoke run, the runner's row checks, the plots and the docs generator."""

from __future__ import annotations

import importlib.machinery
import importlib.util
import json
import math
import sys
import types
from pathlib import Path

import numpy as np
import png  # pypng: a PNG decoder independent of matplotlib and OIIO
import pytest

from bumptool.bench import SUBJECTS, plots, runner
from bumptool.errors import BumptoolError

REPO = Path(__file__).resolve().parents[1]


def _strict_json(path: Path):
    """Load JSON, failing on NaN/Infinity (which Python's json would accept)."""

    def reject(token):
        raise AssertionError(f"{path.name}: non-finite number {token} in the JSON")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=reject)


def _numbers(obj):
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return
    if isinstance(obj, (int, float)):
        yield obj
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _numbers(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _numbers(v)


def _png_size(path: Path) -> tuple[int, int]:
    width, height, rows, _info = png.Reader(filename=str(path)).read()
    n = sum(1 for _ in rows)
    assert n == height
    return width, height


def _fake(monkeypatch, name: str, sweep, **attrs) -> None:
    module = types.ModuleType(runner.module_name(name))
    module.__spec__ = importlib.machinery.ModuleSpec(module.__name__, None)
    module.SUBJECT = name
    module.sweep = sweep
    for k, v in attrs.items():
        setattr(module, k, v)
    monkeypatch.setitem(sys.modules, module.__name__, module)


def _rows_ok(*, quick, progress=None):
    rows = []
    for i, series in enumerate(("fast", "exact")):
        for n in (1, 2, 4, 8):
            rows.append({"series": series, "setting": f"{n} steps", "seconds": 1e-3 * n * (i + 1),
                         "error": 1.0 / (n * (i + 1)), "error_unit": "texels",
                         "fetches_per_px": np.float32(n), "tilt": 30 + 10 * n, "p99": np.float64(2.0 / n)})
            if progress:
                progress()
    return rows


@pytest.fixture
def fakes(monkeypatch):
    """Four fake subjects: one good, one with a NaN, one raising, one calling sys.exit."""
    _fake(monkeypatch, "fake_ok", _rows_ok)
    _fake(monkeypatch, "fake_nan", lambda *, quick, progress=None: [
        {"series": "a", "setting": "x", "seconds": 0.1, "error": float("nan"), "error_unit": "deg"}])

    def boom(*, quick, progress=None):
        raise RuntimeError("kaput")

    _fake(monkeypatch, "fake_boom", boom)

    def leave(*, quick, progress=None):
        raise SystemExit(3)

    _fake(monkeypatch, "fake_exit", leave)
    monkeypatch.setattr(runner, "SUBJECTS", ("fake_ok", "fake_nan", "fake_boom", "fake_exit"))


def test_quick_smoke_every_implemented_subject(cli, tmp_path):
    """`bumptool bench --quick` writes, for every implemented subject, strict JSON of finite rows and a PNG plot."""
    out = tmp_path / "bench"
    r = cli("bench", "--quick", "-o", out, "--json")
    report = json.loads(r.out)
    assert list(report["results"]) == list(SUBJECTS)
    failed = {s: v.get("error") for s, v in report["results"].items() if v["status"] != "ok"}
    assert not failed, failed
    assert r.code == 0, r.err
    for subject in SUBJECTS:
        record = _strict_json(out / f"{subject}.json")
        assert record["subject"] == subject and record["quick"] is True and record["status"] == "ok"
        assert record["rows"], f"{subject}: no rows"
        assert record["machine"]["cores"] >= 1 and record["machine"]["versions"]["numpy"] == np.__version__
        for row in record["rows"]:
            for key, kind in (("series", str), ("setting", str)):
                assert isinstance(row[key], kind), (subject, row)
            assert ("error" in row) == ("error_unit" in row), (subject, row)  # both, or a speed-only row
            assert isinstance(row.get("error_unit", ""), str), (subject, row)
            assert row["seconds"] >= 0 and math.isfinite(row["seconds"]), (subject, row)
        assert all(math.isfinite(x) for x in _numbers(record["rows"])), subject
        if subject == "parallax":  # the all-techniques total is a time, with no error to plot
            totals = [row for row in record["rows"] if row.get("kind") == "speed-all"]
            assert totals and all("error" not in row for row in totals)
            assert not any(row in plots.error_rows(record) for row in totals)
        w, h = _png_size(out / f"{subject}.png")
        assert w > 100 and h > 100


def test_runner_isolates_bad_subjects(cli, tmp_path, fakes):
    """A NaN row or a raising subject fails the run (exit 1) without stopping the others."""
    out = tmp_path / "b"
    r = cli("bench", "--quick", "-o", out)
    assert r.code == 1
    ok = _strict_json(out / "fake_ok.json")
    assert ok["status"] == "ok" and len(ok["rows"]) == 8
    assert isinstance(ok["rows"][0]["fetches_per_px"], float)  # numpy scalar -> JSON number
    nan = _strict_json(out / "fake_nan.json")
    assert nan["status"] == "failed" and nan["rows"][0]["error"] is None
    assert "not finite" in nan["problems"][0]
    boom = _strict_json(out / "fake_boom.json")
    assert boom["status"] == "failed" and "RuntimeError: kaput" in boom["error"]
    assert _strict_json(out / "fake_exit.json")["error"] == "SystemExit: 3"  # a subject's sys.exit is contained
    assert "fake_boom: RuntimeError: kaput" in r.err
    assert "exact" in r.out and "fast" in r.out  # the table names each series


def test_plots_are_written_for_known_fields(tmp_path, fakes):
    """The default error-vs-time plot and the automatic fetches and tilt plots are valid PNGs."""
    records = runner.run_bench(tmp_path, quick=True, only=["fake_ok"])
    names = sorted(Path(p).name for p in records[0]["outputs"])
    assert names == ["fake_ok.json", "fake_ok.png", "fake_ok_fetches_per_px.png", "fake_ok_tilt.png"]
    for name in names[1:]:
        w, h = _png_size(tmp_path / name)
        assert w == 800 and abs(h - 460) <= 1  # 8 x 4.6 in at 100 dpi (matplotlib versions round the height)
    # a subject's own PLOTS come first; automatic plots are added only for axes they do not use
    sys.modules[runner.module_name("fake_ok")].PLOTS = [
        {"name": "steps", "x": "setting", "y": "p99", "pareto": False},
        {"name": "fetch", "x": "fetches_per_px", "y": "error"}]
    records = runner.run_bench(tmp_path / "b", quick=True, only=["fake_ok"])
    names = sorted(Path(p).name for p in records[0]["outputs"])
    assert names == ["fake_ok.json", "fake_ok.png", "fake_ok_fetch.png", "fake_ok_steps.png", "fake_ok_tilt.png"]


def test_missing_matplotlib_names_the_extra(cli, tmp_path, fakes, monkeypatch):
    """Without matplotlib, bench fails with one line naming `pip install 'bumptool[bench]'` (and --no-plots works)."""
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    r = cli("bench", "--quick", "-o", tmp_path / "b")
    assert r.code == 1
    assert "pip install 'bumptool[bench]'" in r.err and "Traceback" not in r.err
    assert not (tmp_path / "b" / "fake_ok.json").exists()  # checked before anything runs
    with pytest.raises(BumptoolError):
        from bumptool.bench import plots

        plots.require_matplotlib()
    r = cli("bench", "--quick", "--no-plots", "-o", tmp_path / "c")
    assert (tmp_path / "c" / "fake_ok.json").exists() and not (tmp_path / "c" / "fake_ok.png").exists()


def test_validate_rows_names_each_problem():
    """Missing fields, wrong types, negative time and non-finite extras are each reported; good rows pass."""
    good = {"series": "s", "setting": "x", "seconds": 1, "error": 0.5, "error_unit": "deg", "arr": np.arange(2)}
    rows, problems = runner.validate_rows([good])
    assert problems == [] and rows[0]["arr"] == [0, 1]
    bad = [
        {"series": "s", "setting": "x", "seconds": 1.0, "error_unit": "deg"},
        {"series": 3, "setting": "x", "seconds": 1.0, "error": 0.1, "error_unit": "deg"},
        {"series": "s", "setting": "x", "seconds": -1.0, "error": 0.1, "error_unit": "deg"},
        {"series": "s", "setting": "x", "seconds": 1.0, "error": "big", "error_unit": "deg"},
        {"series": "s", "setting": "x", "seconds": 1.0, "error": 0.1, "error_unit": "deg", "p99": [1.0, math.inf]},
        "not a row",
    ]
    rows, problems = runner.validate_rows(bad)
    text = "\n".join(problems)
    assert "missing field 'error'" in text and "series = 3" in text and "negative" in text
    assert "'big' is not a number" in text and "p99 = inf is not finite" in text and "row 5: str" in text
    assert runner.validate_rows([])[1] == ["sweep returned no rows"]
    assert runner.validate_rows(None)[1][0].startswith("sweep returned NoneType")


def test_speed_only_rows_have_no_error():
    """A row without error and error_unit is a valid speed-only row: no error in the JSON, none in the
    error-against-time figure, its time in the table. A row with only one of the two fields is a problem."""
    rows = [{"series": "kernel", "setting": "1", "seconds": 0.5, "error": 0.1, "error_unit": "deg"},
            {"series": "total", "setting": "all", "seconds": 2.5}]
    clean, problems = runner.validate_rows(rows)
    assert problems == [] and "error" not in clean[1]
    assert plots.error_rows({"rows": clean}) == [clean[0]]
    table = runner.summary_table([{"subject": "s", "status": "ok", "rows": clean}])
    total = next(line for line in table.splitlines() if " total " in line)
    assert total.split()[2:] == ["1", "2.5"]
    for half in ({"error": 0.2}, {"error_unit": "deg"}):
        _, problems = runner.validate_rows([{"series": "a", "setting": "b", "seconds": 1.0, **half}])
        assert len(problems) == 1 and "missing field" in problems[0]


def test_pareto_front_matches_brute_force():
    """pareto_front keeps exactly the rows no other row beats on both time and error."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        pts = rng.integers(0, 6, size=(int(rng.integers(1, 30)), 2)).astype(float)
        rows = [{"seconds": a, "error": b} for a, b in pts]
        front = runner.pareto_front(rows)
        want = {(r["seconds"], r["error"]) for r in rows
                if not any((o["seconds"] <= r["seconds"] and o["error"] < r["error"]) or
                           (o["seconds"] < r["seconds"] and o["error"] <= r["error"]) for o in rows)}
        assert {(r["seconds"], r["error"]) for r in front} == want
        assert [r["seconds"] for r in front] == sorted(r["seconds"] for r in front)


def _bench_docs():
    spec = importlib.util.spec_from_file_location("bench_docs", REPO / "scripts" / "bench_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bench_docs_fills_markers_and_keeps_prose(tmp_path, fakes, monkeypatch):
    """bench_docs writes a short machine-naming block in the summary's section and every table in the subject's
    page, keeps the prose around both, and is idempotent."""
    docs = tmp_path / "docs"
    (docs / "bench").mkdir(parents=True)
    prose = ("# Benchmarks\n\nIntro.\n\n## Preview techniques\nA reading of the figures.\n\n"
             "## Scene build\nBuild prose.\n")
    (docs / "benchmarks.md").write_text(prose)
    page_prose = "# Preview techniques\n\nHow the sweep is made.\n"
    (docs / "bench" / "parallax.md").write_text(page_prose)
    (docs / "accuracy.md").write_text("# Accuracy\n\n## Preview techniques against the exact reference\nText.\n")
    bench = tmp_path / "bench-out"
    runner.run_bench(bench, quick=True, only=["fake_ok"])
    record = json.loads((bench / "fake_ok.json").read_text())  # the docs know real subject names only
    (bench / "fake_ok.json").unlink()
    record["subject"] = "parallax"
    for png_name in ("fake_ok.png", "fake_ok_tilt.png"):
        (bench / png_name).rename(bench / png_name.replace("fake_ok", "parallax"))
    record["outputs"] = [str(bench / "parallax.png"), str(bench / "parallax_tilt.png")]
    (bench / "parallax.json").write_text(json.dumps(record))
    tool = _bench_docs()
    assert tool.main([str(bench), "--docs", str(docs)]) == 0
    text = (docs / "benchmarks.md").read_text()
    for line in prose.splitlines():
        assert line in text.splitlines()
    start, end = text.index("<!-- bench:parallax -->"), text.index("<!-- /bench:parallax -->")
    assert text.index("## Preview techniques") < start < end < text.index("## Scene build")
    block = text[start:end]
    assert "Intel" in block or record["machine"]["cpu"] in block
    assert f"numpy {np.__version__}" in block and "](bench/parallax.png)" in block
    assert "](bench/parallax.md)" in block and "8 steps" not in block and "tilt" not in block  # no table here
    page = (docs / "bench" / "parallax.md").read_text()
    assert page.startswith(page_prose) and page.count("<!-- bench:parallax -->") == 1
    assert "](parallax.png)" in page and "](parallax_tilt.png)" in page and "All 8 settings" in page
    assert "| exact | 8 steps |" in page
    assert (docs / "bench" / "parallax.png").exists()
    assert "](bench/parallax_tilt.png)" in (docs / "accuracy.md").read_text()
    assert tool.main([str(bench), "--docs", str(docs)]) == 0
    assert (docs / "benchmarks.md").read_text() == text  # idempotent
    assert (docs / "bench" / "parallax.md").read_text() == page
    record["rows"] = record["rows"][:1]
    (bench / "parallax.json").write_text(json.dumps(record))
    tool.main([str(bench), "--docs", str(docs)])
    new = (docs / "bench" / "parallax.md").read_text()
    assert new.count("<!-- bench:parallax -->") == 1 and "8 steps" not in new and "All 1 settings" in new


def test_speed_only_rows_get_their_own_table():
    """Rows with seconds and no error (whole commands, first runs, peers) are not dropped from the subject page:
    they get their own table, with the extra fields that most of them carry; error rows stay out of it."""
    tool = _bench_docs()
    rows = [{"series": "first run", "setting": "empty cache", "seconds": 11.8, "compile_seconds": 10.1},
            {"series": "first run", "setting": "filled cache", "seconds": 1.7, "compile_seconds": 10.1},
            {"series": "exact", "setting": "8 steps", "seconds": 0.2, "error": 0.01, "error_unit": "texels"}]
    lines = tool.subject_block(_record(rows, "build"), [])
    at = lines.index("Speed-only rows (2):")
    assert lines[at + 2] == "| series | setting | seconds | compile_seconds |"
    assert lines[at + 4:at + 6] == ["| first run | empty cache | 11.8 | 10.1 |",
                                   "| first run | filled cache | 1.7 | 10.1 |"]
    assert not any("| exact |" in line for line in lines[at:])
    assert tool.speed_table(rows[2:]) == []


def test_cli_usage_errors_are_one_line(cli, tmp_path, fakes):
    """An unknown --only subject is a usage error (exit 2); an output that is a file fails with one line (exit 1)."""
    r = cli("bench", "--only", "nope", "-o", tmp_path / "b")
    assert r.code == 2 and "invalid choice" in r.err
    f = tmp_path / "file.txt"
    f.write_text("x")
    r = cli("bench", "--quick", "-o", f)
    assert r.code == 1 and r.err.strip().count("\n") == 0 and "not a folder" in r.err
    r = cli("bench", "--help")
    assert r.code == 0 and "bumptool bench --quick" in r.out


def _record(rows: list[dict], subject: str = "many") -> dict:
    return {"subject": subject, "rows": rows, "machine": {"cpu": "test", "cores": 2}, "quick": True}


def test_a_panel_shows_at_most_eight_series(tmp_path):
    """19 series of one unit become three panels (8, 8, 3 series), each series with a distinct colour and
    marker within its panel; the figure is three panels tall (read back with pypng)."""
    rows = [{"series": f"s{i}", "setting": f"k{k}", "seconds": 0.1 * (k + 1), "error": 1.0 / (k + 1 + i),
             "error_unit": "texels"} for i in range(19) for k in range(3)]
    parts = plots.split_by_series([{"rows": rows}])
    assert [len({r["series"] for r in p["rows"]}) for p in parts] == [8, 8, 3]
    assert [p["part"] for p in parts] == ["series 1-8 of 19", "series 9-16 of 19", "series 17-19 of 19"]
    assert len(set(plots._MARKERS[:plots.MAX_SERIES])) == plots.MAX_SERIES
    (path,) = plots.plot_record(_record(rows), tmp_path)
    w, h = _png_size(Path(path))
    assert w == 800 and abs(h - 3 * 460) <= 2


def test_units_measured_once_share_one_bar_panel(tmp_path):
    """Four units with one row each (as the build and io subjects have) give one bar panel, not four
    one-point panels; a unit with several rows keeps its own scatter panel."""
    single = [{"series": f"s{i}", "setting": "x", "seconds": 0.5 + i, "error": 2.0 + i, "error_unit": f"unit {i}"}
              for i in range(4)]
    (path,) = plots.plot_record(_record(single), tmp_path / "a")
    assert abs(_png_size(Path(path))[1] - 460) <= 1
    several = [{"series": "t", "setting": f"k{k}", "seconds": 0.1 * (k + 1), "error": 1.0 / (k + 1),
                "error_unit": "deg"} for k in range(3)]
    (path,) = plots.plot_record(_record(single + several), tmp_path / "b")
    assert abs(_png_size(Path(path))[1] - 2 * 460) <= 2
