"""Benchmark subject ``unwrap``: xatlas chart/pack options against coverage, stretch and time.

Four meshes (issue 10): a 20k-triangle icosphere, a torus (96 x 48
sections), a capped cylinder (128 sections, subdivided twice) and
``samples/meshes/rock.ply``.

Two kinds of rows, both measured in the same run:

* **sweep** (series = the mesh): one row per chart/pack setting, in-process,
  ``seconds`` = xatlas's ``generate`` plus bumptool's post-processing.
  Settings: xatlas's defaults (what ``xatlas.parametrize`` uses), the
  ``--quality`` presets of :data:`bumptool.unwrap.QUALITY`, and single
  changes of ``max_chart_area``, ``max_cost``, ``max_iterations``, chart
  rotation (with ``fix_winding``), brute-force packing and resolution.
* **whole process** (series = "<mesh>, whole process"): a plain
  ``xatlas.parametrize`` script (xatlas-python's README example: trimesh
  loads, ``xatlas.export`` writes an OBJ) against ``bumptool unwrap IN -o
  OUT.obj --quality Q``, each a subprocess, best of :data:`WHOLE_PROCESS_REPEATS` wall times, run in
  turns (script, fast, balanced, max, script, ...) so that a change of load falls on all alike.
  ``ratio`` = bumptool's time / the script's.

* **many primitives** (series "many primitives, 1 m, whole process" and "many primitives, 7 mm,
  whole process"): a generated GLB of the shape of the Khronos MetalRoughSpheresNoTextures (issue 22:
  123 identical UV spheres, one primitive each, 1.09 M triangles; :func:`many_primitives_scene`),
  ``bumptool unwrap`` against the plain script on the merged mesh, best of 2 run in turns, at two sizes:

  - **1 m across**: the row the goal is judged on (``goal_ratio``: bumptool at most half of the
    script's time). At this size xatlas really charts the merged mesh (7231 charts in a 1194 x 1197
    atlas, 23 s of ``generate`` on this 2-core machine).
  - **7 mm across**, the asset's real size: xatlas's tolerances are absolute (it drops faces of area
    below FLT_EPSILON), so it charts nothing: ``chart_count`` 0, a 0 x 0 atlas, and the script writes
    NaN for every UV, in about 3 s. A time against that is a time against a failure, so the bumptool
    row there has no ``ratio``; it shows that bumptool (which divides by
    :func:`bumptool.unwrap.model_scale` first) unwraps the millimetre asset.
  - **1 m across, all different** (series "many primitives, 1 m, all different, whole process"): the
    same spheres, each with its vertices moved radially by up to 2 % (seeded per sphere), so none
    repeats another and every one is charted: what bumptool's charting costs without the reuse of
    repeated geometry (no goal; it is there so the reuse is not mistaken for a faster charting).

  Both sides' outputs are measured, not assumed. Script rows: ``charts`` (connected UV pieces of
  the OBJ it wrote, corners of one position and UV joined: each is one of xatlas's charts; 7231 at 1 m,
  what ``Atlas.chart_count`` gives on the merged mesh), ``made_atlas`` (some UV triangle has a finite,
  non-zero area), ``nan_uvs`` (non-finite UV components), ``flipped`` and ``coverage`` of its finite
  triangles. bumptool rows: ``flipped`` and ``nan_uvs`` over every primitive, ``summary_lines`` (the
  lines it printed on stdout), ``charted_primitives`` (those not ``charted_like`` another: the
  spheres repeat, so one is charted; :func:`bumptool.gltf.unwrap_op.repeat_of`), ``peer_made_atlas``
  and ``same_bytes_again`` (a second run, with ``--json``, wrote the same bytes).

``error`` = 1 - coverage, where coverage is the share of the unit UV square
that the UV triangles cover as written. For xatlas's own UVs (normalised
separately in u and v) a second figure, ``coverage_square_texels``, is what
its charts cover with square texels (as bumptool writes them).
``flipped`` counts mirrored UV triangles. Stretch is Sander et al.'s (1 =
isometric; :func:`bumptool.uv_measures.uv_stats`).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bumptool.names import UNWRAP_QUALITIES

SUBJECT = "unwrap"
PLOTS = [
    {"name": "stretch", "x": "seconds", "y": "stretch_l2", "xlabel": "seconds", "ylabel": "L2 stretch",
     "aggregate": None, "pareto": True, "logx": True, "logy": False},
    {"name": "coverage", "x": "seconds", "y": "error", "xlabel": "seconds",
     "ylabel": "1 - coverage of the UV square", "title": "unwrap: Pareto fronts of coverage against time",
     "aggregate": None, "pareto": True, "logx": True, "logy": False},
]

PLAIN_SCRIPT = """\
import sys
import trimesh
import xatlas
mesh = trimesh.load_mesh(sys.argv[1])
vmapping, indices, uvs = xatlas.parametrize(mesh.vertices, mesh.faces)
xatlas.export(sys.argv[2], mesh.vertices[vmapping], indices, uvs)
"""
"""The peer: xatlas-python's README example, unchanged but for the file names."""

REPO = Path(__file__).resolve().parents[2]
WHOLE_PROCESS_REPEATS = 5
"""Whole-process rows: each command's best of this many runs, the script and every preset in turns."""


def bench_meshes(quick: bool) -> dict:
    """name -> Mesh: icosphere, torus, capped cylinder, rock (smaller in quick mode)."""
    import trimesh

    from bumptool.meshes import load_mesh
    from bumptool.triangle_mesh import Mesh
    from bumptool.vertex_normals import vertex_normals

    ico = trimesh.creation.icosphere(subdivisions=3 if quick else 5)
    torus = trimesh.creation.torus(1.0, 0.35, major_sections=48 if quick else 96, minor_sections=24 if quick else 48)
    cyl = trimesh.creation.cylinder(radius=0.5, height=2.0, sections=64 if quick else 128)
    for _ in range(1 if quick else 2):
        cyl = cyl.subdivide()
    out = {}
    for name, tm in (("icosphere", ico), ("torus", torus), ("cylinder", cyl)):
        p, f = np.asarray(tm.vertices, float), np.asarray(tm.faces, np.int64)
        out[name] = Mesh(p, f, vertex_normals(p, f), source=f"{name}.obj")
    out["rock"] = load_mesh(REPO / "samples" / "meshes" / "rock.ply")
    return out


def _layout_row(mesh, chart: dict, pack: dict) -> dict:
    """xatlas with explicit options on a re-centred, unit-scaled mesh; coverage, stretch, flips, charts."""
    import xatlas

    from bumptool.unwrap import INVALID, model_scale
    from bumptool.uv_measures import uv_coverage, uv_stats

    t0 = time.perf_counter()
    scale = model_scale(mesh.positions, mesh.faces)
    p = ((mesh.positions - mesh.positions.mean(axis=0)) / scale).astype(np.float32)
    atlas = xatlas.Atlas()
    atlas.add_mesh(p, mesh.faces.astype(np.uint32))
    co, po = xatlas.ChartOptions(), xatlas.PackOptions()
    for k, v in chart.items():
        setattr(co, k, v if k != "max_chart_area" else v / scale**2)
    for k, v in pack.items():
        setattr(po, k, v)
    atlas.generate(co, po)
    vmap, idx, uv = atlas.get_mesh(0)
    seconds = time.perf_counter() - t0
    idx = idx.astype(np.int64).reshape(-1, 3)
    idx = idx[(idx != INVALID).all(axis=1)]
    w, h = int(atlas.width), int(atlas.height)
    uv = uv.astype(np.float64)
    square = uv * np.array([w, h]) / max(w, h, 1)
    stats = uv_stats(mesh.positions[vmap.astype(np.int64)], uv, idx)
    cover = uv_coverage(uv, idx)
    return {"seconds": seconds, "error": 1.0 - cover, "coverage": cover,
            "coverage_square_texels": uv_coverage(square, idx), "charts": int(atlas.chart_count),
            "stretch_l2": stats["stretch_l2"], "stretch_linf": stats["stretch_linf"], "flipped": stats["flipped"],
            "width": w, "height": h}


def _settings(quick: bool) -> list[tuple[str, dict | None, dict | None, str | None]]:
    """(label, chart options, pack options, quality preset) per sweep point; area as a fraction of the mesh's."""
    ours = {"fix_winding": True}
    pack = {"padding": 2, "resolution": 1024, "rotate_charts": False}
    rows = [("xatlas defaults (parametrize)", {}, {}, None)]
    rows += [(f"bumptool --quality {q}", None, None, q) for q in (("balanced",) if quick else UNWRAP_QUALITIES)]
    if quick:
        return rows + [("area/32, cost 2", {**ours, "area_fraction": 1 / 32}, pack, None)]
    for k in (4, 8, 16, 32, 64):
        rows.append((f"area/{k}, cost 2", {**ours, "area_fraction": 1 / k}, pack, None))
    rows += [
        ("cost 4", {**ours, "max_cost": 4.0}, pack, None),
        ("cost 1", {**ours, "max_cost": 1.0}, pack, None),
        ("area/16, cost 4", {**ours, "area_fraction": 1 / 16, "max_cost": 4.0}, pack, None),
        ("2 iterations", {**ours, "max_iterations": 2}, pack, None),
        ("area/16, 2 iterations", {**ours, "area_fraction": 1 / 16, "max_iterations": 2}, pack, None),
        ("rotate charts + fix_winding", ours, {**pack, "rotate_charts": True}, None),
        ("brute-force packing", ours, {**pack, "bruteForce": True}, None),
        ("resolution 512, padding 1", ours, {**pack, "resolution": 512, "padding": 1}, None),
        ("resolution 2048, padding 4", ours, {**pack, "resolution": 2048, "padding": 4}, None),
    ]
    return rows


def _surface_area(mesh) -> float:
    p, f = mesh.positions, mesh.faces
    return float(0.5 * np.linalg.norm(np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]), axis=1).sum())


def _sweep_rows(meshes: dict, quick: bool, progress) -> list[dict]:
    from bumptool.unwrap import unwrap_mesh

    rows = []
    for name, mesh in meshes.items():
        for label, chart, pack, quality in _settings(quick):
            if quality is not None:
                _, r = unwrap_mesh(mesh, quality=quality)
                row = {"seconds": r["seconds"], "error": 1.0 - r["coverage"], "coverage": r["coverage"],
                       "coverage_square_texels": r["coverage"], "charts": r["charts"], "stretch_l2": r["stretch_l2"],
                       "stretch_linf": r["stretch_linf"], "flipped": r["flipped"], "width": r["width"],
                       "height": r["height"]}
            else:
                chart = dict(chart)
                frac = chart.pop("area_fraction", None)
                if frac:
                    chart["max_chart_area"] = _surface_area(mesh) * frac
                row = _layout_row(mesh, chart, pack)
            rows.append({"series": name, "setting": label, "kind": "sweep", "triangles": mesh.face_count, **row,
                         "error_unit": "1 - coverage"})
            if progress:
                progress()
    return rows


def _timed(cmd: list[str], repeats: int, env: dict, *,
           timeout: float = 600) -> tuple[float, subprocess.CompletedProcess]:
    best, proc = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout, check=False)
        best = min(best, time.perf_counter() - t0)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr.strip()[-500:]}")
    return best, proc


def _obj_layout(path: Path) -> dict:
    """Coverage, flips and stretch of the UVs in an OBJ written by either side."""
    from bumptool.meshes import load_mesh
    from bumptool.uv_measures import uv_coverage, uv_stats

    m = load_mesh(path)
    s = uv_stats(m.positions, m.uvs, m.faces)
    coverage = uv_coverage(m.uvs, m.faces)
    # u and v scales that best make the UV edges as long as the surface's (least squares): xatlas's script
    # stretches u and v apart to fill the square; with square texels it would cover min/max of that less
    a, b = m.faces.reshape(-1), m.faces[:, [1, 2, 0]].reshape(-1)
    d2 = (m.uvs[b] - m.uvs[a]) ** 2
    scales = np.sqrt(np.abs(np.linalg.lstsq(d2, ((m.positions[b] - m.positions[a]) ** 2).sum(axis=1), rcond=None)[0]))
    return {"coverage": coverage, "coverage_square_texels": float(coverage * scales.min() / scales.max()),
            "flipped": s["flipped"], "stretch_l2": s["stretch_l2"], "stretch_linf": s["stretch_linf"]}


def _whole_process_rows(meshes: dict, quick: bool, progress) -> list[dict]:
    from bumptool.meshio import write_mesh

    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    repeats = 1 if quick else WHOLE_PROCESS_REPEATS
    qualities = ("balanced",) if quick else UNWRAP_QUALITIES
    rows = []
    with tempfile.TemporaryDirectory(prefix="bumptool-bench-unwrap-") as tmp:
        tmp = Path(tmp)
        script = tmp / "plain_xatlas.py"
        script.write_text(PLAIN_SCRIPT, encoding="utf-8")
        for name, mesh in meshes.items():
            src = tmp / (f"{name}.ply" if name == "rock" else f"{name}.obj")
            write_mesh(type(mesh)(mesh.positions, mesh.faces), src)  # positions and faces only, like the samples
            series = f"{name}, whole process"
            commands = {"plain": ([sys.executable, str(script), str(src), str(tmp / f"{name}_plain.obj")],
                                  tmp / f"{name}_plain.obj")}
            for q in qualities:
                out = tmp / f"{name}_{q}.obj"
                commands[q] = ([sys.executable, "-m", "bumptool", "unwrap", str(src), "-o", str(out), "--quality", q],
                               out)
            best = {key: float("inf") for key in commands}
            for _ in range(repeats):  # in turns, so a change of machine load falls on every command alike
                for key, (cmd, _) in commands.items():
                    best[key] = min(best[key], _timed(cmd, 1, env)[0])
            plain_s, plain = best["plain"], _obj_layout(commands["plain"][1])
            rows.append({"series": series, "setting": "plain xatlas.parametrize script", "kind": "whole process",
                         "seconds": plain_s, "error": 1.0 - plain["coverage"], "error_unit": "1 - coverage",
                         "triangles": mesh.face_count, "ratio": 1.0, "peer_seconds": plain_s,
                         "peer_coverage": plain["coverage"], "repeats": repeats, **plain})
            if progress:
                progress()
            for q in qualities:
                got = _obj_layout(commands[q][1])
                rows.append({"series": series, "setting": f"bumptool unwrap --quality {q}", "kind": "whole process",
                             "seconds": best[q], "error": 1.0 - got["coverage"], "error_unit": "1 - coverage",
                             "triangles": mesh.face_count, "ratio": best[q] / plain_s, "peer_seconds": plain_s,
                             "peer_coverage": plain["coverage"], "repeats": repeats,
                             "coverage_vs_peer": got["coverage"] - plain["coverage"], **got})
                if progress:
                    progress()
    return rows


def many_primitives_scene(primitives: int, sphere_sections: int, *, across: float = 0.007, distinct: bool = False):
    """A trimesh Scene of ``primitives`` UV spheres (one mesh and primitive each, no UVs) on a grid
    ``across`` model units wide (metres: 7 mm), each of about 2 * sphere_sections^2 triangles. With
    ``distinct``, sphere k's vertices are moved radially by a factor in [1, 1.02) (seed k), so no sphere
    repeats another's geometry."""
    import trimesh

    side = int(np.ceil(np.sqrt(primitives)))
    pitch = across / side
    scene = trimesh.Scene()
    for k in range(primitives):
        sphere = trimesh.creation.uv_sphere(radius=1.0, count=[sphere_sections, sphere_sections])
        if distinct:
            bump = 1.0 + 0.02 * np.random.default_rng(k).random((len(sphere.vertices), 1))
            sphere.vertices = np.asarray(sphere.vertices) * bump
        sphere.apply_scale(0.4 * pitch)  # made at radius 1: trimesh drops sub-1e-8 faces at creation
        sphere.apply_translation(((k % side) * pitch, (k // side) * pitch, 0.0))
        scene.add_geometry(sphere, geom_name=f"sphere{k}")
    return scene


def _glb_layout(path: Path) -> dict:
    """Flipped UV triangles and non-finite UVs over every primitive of a GLB bumptool wrote."""
    from bumptool.conventions import uv_from_gltf
    from bumptool.gltf.document import primitive_triangles
    from bumptool.gltf.reader import read_document
    from bumptool.uv_measures import uv_stats

    doc = read_document(path)
    flipped = nan = 0
    for mesh in doc.json["meshes"]:
        for prim in mesh["primitives"]:
            uv = doc.accessor(prim["attributes"]["TEXCOORD_0"]).astype(np.float64)
            nan += int(np.count_nonzero(~np.isfinite(uv)))
            stats = uv_stats(doc.accessor(prim["attributes"]["POSITION"]), uv_from_gltf(uv),
                             primitive_triangles(doc, prim))
            flipped += stats["flipped"]
    return {"flipped": flipped, "nan_uvs": nan}


MANY_PRIMITIVE_SIZES = {"1 m": 1.0, "7 mm": 0.007}
"""Across (model units, metres) of the many-primitive asset per row series: the judged one first."""
MANY_PRIMITIVE_CASES = [(label, across, False) for label, across in MANY_PRIMITIVE_SIZES.items()] + [
    ("1 m, all different", 1.0, True)]
"""(series label, across, distinct spheres) of the many-primitive rows; only the first is judged."""
MANY_PRIMITIVES_GOAL = 0.5
"""Issue 22: bumptool's time at most this share of the plain script's, where the script makes an atlas."""


def _plain_obj_layout(path: Path) -> dict:
    """What the plain script wrote (an OBJ with one ``vt`` per ``v``, xatlas's charts split at seams):
    charts, made_atlas, nan_uvs, flipped and coverage (of its finite UV triangles)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from bumptool.uv_measures import UV_ZERO_AREA, uv_coverage, uv_stats

    lines = path.read_text(encoding="utf-8").splitlines()

    def numbers(prefix: str, dtype) -> np.ndarray:
        body = " ".join(line[len(prefix):] for line in lines if line.startswith(prefix))
        return np.array(body.replace("/", " ").split(), dtype=dtype)

    positions = numbers("v ", np.float64).reshape(-1, 3)
    uv = numbers("vt ", np.float64).reshape(-1, 2)
    faces = numbers("f ", np.int64).reshape(-1, 3, 2)[:, :, 1] - 1  # v/vt: the UV corners
    nan = int(np.count_nonzero(~np.isfinite(uv)))
    finite = faces[np.isfinite(uv[faces]).all(axis=(1, 2))]
    area = uv_coverage(uv, finite) if len(finite) else 0.0
    out = {"charts": 0, "made_atlas": bool(area > UV_ZERO_AREA), "nan_uvs": nan, "flipped": 0,
           "coverage": area, "uv_vertices": len(uv)}
    if len(finite) and len(positions) == len(uv):
        # one chart = faces joined by shared corners; xatlas splits an input vertex per chart, and an input
        # split into colocal vertices (a UV sphere's poles and seam) has one corner per chart there: those
        # corners have the same position and the same UV, so they are one corner
        corner = np.unique(np.concatenate([positions, uv], axis=1), axis=0, return_inverse=True)[1].reshape(-1)
        tri = corner[finite]
        edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]]])
        n = int(corner.max()) + 1
        graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
        labels = connected_components(graph, directed=False)[1]
        out["charts"] = int(len(np.unique(labels[tri.reshape(-1)])))
        out["flipped"] = uv_stats(positions, uv, finite)["flipped"]
    return out


def _many_primitives_rows(quick: bool, progress) -> list[dict]:
    """The many-primitive asset at each size of :data:`MANY_PRIMITIVE_SIZES`: the plain script's row and
    bumptool's (module docstring)."""
    primitives, sections = (6, 16) if quick else (123, 47)
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    repeats = 1 if quick else 2
    rows = []
    with tempfile.TemporaryDirectory(prefix="bumptool-bench-unwrap-") as tmp:
        tmp = Path(tmp)
        script = tmp / "plain_xatlas.py"
        script.write_text(PLAIN_SCRIPT, encoding="utf-8")
        for n_case, (label, across, distinct) in enumerate(MANY_PRIMITIVE_CASES):
            scene = many_primitives_scene(primitives, sections, across=across, distinct=distinct)
            triangles = int(sum(len(g.faces) for g in scene.geometry.values()))
            src = tmp / "spheres.glb"
            src.write_bytes(scene.export(file_type="glb"))
            commands = {"plain": [sys.executable, str(script), str(src), str(tmp / "plain.obj")],
                        "bumptool": [sys.executable, "-m", "bumptool", "unwrap", str(src), "-o", str(tmp / "out.glb")]}
            best = {key: float("inf") for key in commands}
            out = ""
            for _ in range(repeats):  # in turns, so a change of machine load falls on both alike
                for key, cmd in commands.items():
                    seconds, proc = _timed(cmd, 1, env, timeout=3600)  # a million triangles on a busy machine
                    best[key] = min(best[key], seconds)
                    if key == "bumptool":
                        out = proc.stdout
            peer = _plain_obj_layout(tmp / "plain.obj")
            report = _timed([*commands["bumptool"][:-1], str(tmp / "again.glb"), "--json"], 1, env, timeout=3600)[1]
            prims = json.loads(report.stdout.splitlines()[-1])["results"]["primitives"]
            series = f"many primitives, {label}, whole process"
            common = {"kind": "whole process", "triangles": triangles, "primitives": primitives, "across_m": across,
                      "peer_seconds": best["plain"], "repeats": repeats}
            rows.append({"series": series, "setting": "plain xatlas.parametrize script (merged mesh)",
                         "seconds": best["plain"], "ratio": 1.0 if peer["made_atlas"] else None, **peer, **common})
            judged = peer["made_atlas"] and n_case == 0
            rows.append({"series": series, "setting": "bumptool unwrap (every primitive its own square)",
                         "seconds": best["bumptool"],
                         "ratio": best["bumptool"] / best["plain"] if peer["made_atlas"] else None,
                         "goal_ratio": MANY_PRIMITIVES_GOAL if judged else None,
                         "peer_made_atlas": peer["made_atlas"], "peer_charts": peer["charts"],
                         "summary_lines": len([line for line in out.splitlines() if line.strip()]),
                         "charted_primitives": sum(1 for p in prims if p["unwrapped"] and not p.get("charted_like")),
                         "same_bytes_again": (tmp / "out.glb").read_bytes() == (tmp / "again.glb").read_bytes(),
                         **_glb_layout(tmp / "out.glb"), **common})
            if progress:
                progress()
                progress()
    return rows


def sweep(*, quick: bool, progress=None) -> list[dict]:
    """Sweep rows per mesh x setting, whole-process rows (plain script against bumptool) per mesh, then the
    many-primitive asset."""
    meshes = bench_meshes(quick)
    return (_sweep_rows(meshes, quick, progress) + _whole_process_rows(meshes, quick, progress)
            + _many_primitives_rows(quick, progress))
