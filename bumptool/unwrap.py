"""UV unwrapping with xatlas, and the measures of a UV layout (stretch, flips, utilisation).

Uses ``xatlas.Atlas().generate(chart_options, pack_options)`` (not
``parametrize()``) with ``fix_winding = True`` and ``rotate_charts = False``:
xatlas's chart "rotation" can mirror charts (xatlas issues #71, #121).

Design notes
------------
* The binding normalises u by the atlas width and v by its height, so a
  non-square atlas comes back stretched in a square texture. bumptool
  rescales both by the longer side: charts keep their aspect, the UVs fill
  [0, 1] along the longer side.
* xatlas marks faces it could not place with index 0xFFFFFFFF. Such a face
  keeps its original positions and gets a zero-area UV triangle at (0, 0);
  the report counts them (``degenerate_faces``), nothing is dropped.
* The whole mesh goes to xatlas as **one** mesh. xatlas's task scheduler
  hands its workers a pointer into a task queue that a second ``add_mesh``
  may reallocate (``TaskScheduler::run``/``workerThread``): with several
  meshes per atlas it segfaults at random (8 meshes: about 1 run in 100 on
  2 cores). One mesh charts no worse: xatlas welds colocal vertices itself,
  so an unwelded (per-face) mesh gets 6 charts instead of one per face.
* Positions are re-centred and divided by :func:`model_scale` (a power of
  two near the median edge) before xatlas, whose tolerances are absolute.
* The presets in :data:`QUALITY` come from the unwrap benchmark
  (``bumptool bench --only unwrap``; docs/tangents.md, "Unwrap").
* No chart from xatlas is an error, never NaN UVs.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from bumptool.errors import BumptoolError
from bumptool.names import DEFAULT_UNWRAP_QUALITY, UNWRAP_QUALITIES

DEFAULT_RESOLUTION = 1024
DEFAULT_PADDING = 2
QUALITY: dict[str, dict] = dict(zip(UNWRAP_QUALITIES, (
    {"chart_area_fraction": 1.0 / 32.0, "candidates": ((2.0, 1),), "brute_force": False},  # fast
    {"chart_area_fraction": 0.0, "candidates": ((2.0, 1),), "brute_force": False},  # balanced
    {"chart_area_fraction": 0.0, "candidates": ((2.0, 1), (2.0, 2)), "brute_force": False},  # max
), strict=True))
"""Chart and pack settings per ``--quality``, chosen by the unwrap benchmark (docs/tangents.md, "Unwrap").

``chart_area_fraction``: xatlas ``max_chart_area`` = this x the mesh's surface
area (0 = unlimited, xatlas's default). ``candidates``: (``max_cost``,
``max_iterations``) pairs; with more than one, each is charted and packed and
the layout that covers most of the square is kept (ties: the first).
``brute_force``: xatlas's exhaustive packing search. Every preset uses
``fix_winding`` and no chart rotation (rotation mirrored charts in every
benchmark run, even with ``fix_winding``)."""
DEFAULT_QUALITY = DEFAULT_UNWRAP_QUALITY
INVALID = 0xFFFFFFFF
UV_ZERO_AREA = 1e-14


def uv_stats(positions: np.ndarray, uvs: np.ndarray, faces: np.ndarray) -> dict[str, Any]:
    """Measures of a UV layout (v up).

    Returns flipped (UV triangles wound clockwise while the mesh is
    counter-clockwise), zero_area (|UV area| below 1e-14), and Sander et
    al.'s stretch of the texture-to-surface map, normalised so that the UV
    and 3D areas match: ``stretch_l2`` (RMS, 1 = isometric) and
    ``stretch_linf`` (worst triangle's largest singular value).
    """
    p = np.asarray(positions, dtype=np.float64)
    p = p - p.mean(axis=0)
    tri = p[faces]
    uv = np.asarray(uvs, dtype=np.float64)[faces]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    s1, t1 = uv[:, 1, 0] - uv[:, 0, 0], uv[:, 1, 1] - uv[:, 0, 1]
    s2, t2 = uv[:, 2, 0] - uv[:, 0, 0], uv[:, 2, 1] - uv[:, 0, 1]
    det = s1 * t2 - s2 * t1
    area3 = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)
    area_uv = 0.5 * np.abs(det)
    zero = area_uv <= UV_ZERO_AREA
    ok = ~zero & (area3 > 0)
    out = {"faces": len(faces), "flipped": int(np.count_nonzero((det < 0) & ~zero)),
           "zero_area": int(np.count_nonzero(zero)), "stretch_l2": float("inf"), "stretch_linf": float("inf")}
    if not ok.any():
        return out
    d = det[ok][:, None]
    ss = (e1[ok] * t2[ok][:, None] - e2[ok] * t1[ok][:, None]) / d  # dP/du (eq. 15)
    st = (e2[ok] * s1[ok][:, None] - e1[ok] * s2[ok][:, None]) / d  # dP/dv
    a = np.einsum("ij,ij->i", ss, ss)
    b = np.einsum("ij,ij->i", ss, st)
    c = np.einsum("ij,ij->i", st, st)
    scale = area_uv[ok].sum() / area3[ok].sum()  # make total areas equal
    big = np.sqrt(0.5 * ((a + c) + np.sqrt((a - c) ** 2 + 4 * b * b)) * scale)
    l2 = np.sqrt(np.sum(0.5 * (a + c) * scale * area3[ok]) / area3[ok].sum())
    out["stretch_l2"] = float(l2)
    out["stretch_linf"] = float(big.max())
    return out


def uv_coverage(uvs: np.ndarray, faces: np.ndarray) -> float:
    """The share of the unit UV square that the UV triangles cover (sum of |area|; charts do not overlap)."""
    uv = np.asarray(uvs, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    d1, d2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    return float(0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]).sum())


def _atlas_coverage(atlas) -> float:
    """:func:`uv_coverage` of a one-mesh xatlas result, with u and v scaled by the longer side."""
    w, h = int(atlas.width), int(atlas.height)
    _, idx, uv = atlas.get_mesh(0)
    idx = idx.astype(np.int64).reshape(-1, 3)
    idx = idx[(idx != INVALID).all(axis=1)]
    return uv_coverage(uv.astype(np.float64) * np.array([w, h]) / float(max(w, h, 1)), idx)


def replace_invalid_faces(idx: np.ndarray, uv: np.ndarray, src: np.ndarray, original_faces: np.ndarray):
    """Give faces that xatlas marked 0xFFFFFFFF their own vertices with a zero-area UV at (0, 0).

    idx : (F, 3) int64 xatlas output faces; uv : (V, 2); src : (V,) input vertex of each output vertex;
    original_faces : (F, 3) the input faces in the same order.
    Returns (idx, uv, src, count) with no INVALID index left; nothing is dropped.
    """
    bad = (idx == INVALID).any(axis=1)
    if not bad.any():
        return idx, uv, src, 0
    idx = idx.copy()
    extra = np.asarray(original_faces)[bad].reshape(-1)
    idx[bad] = len(src) + np.arange(len(extra)).reshape(-1, 3)
    return idx, np.concatenate([uv, np.zeros((len(extra), 2))]), np.concatenate([src, extra]), int(bad.sum())


def model_scale(positions: np.ndarray, faces: np.ndarray) -> float:
    """The power of two nearest the median edge length of ``faces`` (model units); 1.0 if every edge is 0.

    :func:`unwrap_mesh` divides positions by it before xatlas, whose
    tolerances are absolute (it welds vertices closer than 1e-4 and drops
    faces with an area below FLT_EPSILON): a 7 mm model would otherwise lose
    every face, and a 10 km one would be welded nowhere it should be. A
    power of two keeps the division exact, so a model scaled by 2^k unwraps
    to the same bytes.
    """
    p = np.asarray(positions, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 1]], p[f[:, 0]] - p[f[:, 2]]])
    length = np.linalg.norm(e, axis=1)
    length = length[(length > 0) & np.isfinite(length)]
    if not len(length):
        return 1.0
    return float(2.0 ** np.round(np.log2(np.median(length))))


def unwrap_mesh(mesh, *, resolution: int = DEFAULT_RESOLUTION, padding: int = DEFAULT_PADDING,
                texels_per_unit: float = 0.0, max_chart_area: float | None = None,
                max_cost: float | None = None, max_iterations: int | None = None,
                quality: str = DEFAULT_QUALITY):
    """Unwrap ``mesh`` with xatlas; returns ``(new_mesh, report)``.

    Parameters
    ----------
    mesh : :class:`~bumptool.meshes.Mesh` (its UVs, if any, are replaced).
    resolution : atlas size in texels (the longer side); padding : texels between charts.
    texels_per_unit : texel density in texels per model unit; 0 lets xatlas derive it from ``resolution``.
    quality : a key of :data:`QUALITY` ("fast", "balanced", "max"): the chart
        and pack settings chosen by the unwrap benchmark; the options below
        override single values of it.
    max_chart_area : in model units squared; None = the preset's fraction of the
        mesh area; 0 = unlimited (xatlas's default).
    max_cost : xatlas chart-growing cost limit (lower: more, flatter charts); None = the preset's.
    max_iterations : xatlas chart-growing iterations; None = the preset's.

    The mesh is re-centred and divided by :func:`model_scale` before xatlas
    (model-unit options are converted to match), so the result does not
    depend on the model's units.

    Returns
    -------
    new_mesh : vertices split along chart seams (``source`` vertex attributes
        copied), UVs in [0, 1] v up, tangents dropped.
    report : JSON-safe: charts, atlases, utilisation, coverage (UV area in
        the unit square), stretch_l2, stretch_linf, flipped, zero_area,
        degenerate_faces, vertices_in, vertices_out, width, height, seconds,
        options.

    Raises
    ------
    BumptoolError naming ``mesh.source`` when xatlas makes no chart (nothing
    can be unwrapped) or returns non-finite UVs. Never returns NaN UVs.
    """
    try:
        import xatlas
    except ImportError as e:  # pragma: no cover
        raise BumptoolError("unwrap needs xatlas: pip install xatlas") from e
    from bumptool.meshes import Mesh

    if quality not in QUALITY:
        raise BumptoolError(f"unknown unwrap quality {quality!r}; expected one of {', '.join(QUALITY)}")
    preset = QUALITY[quality]
    candidates = list(dict.fromkeys(  # user values override every candidate's; duplicates run once
        (float(c if max_cost is None else max_cost), int(i if max_iterations is None else max_iterations))
        for c, i in preset["candidates"]))
    t0 = time.perf_counter()
    pos = np.asarray(mesh.positions, dtype=np.float64)
    if not len(mesh.faces):
        raise BumptoolError("mesh has no faces to unwrap", mesh.source or None)
    centre = pos.mean(axis=0)
    scale = model_scale(pos, mesh.faces)
    p32 = ((pos - centre) / scale).astype(np.float32)  # re-centred and unit-scaled: float32 keeps its precision
    area = 0.5 * np.linalg.norm(np.cross(pos[mesh.faces[:, 1]] - pos[mesh.faces[:, 0]],
                                         pos[mesh.faces[:, 2]] - pos[mesh.faces[:, 0]]), axis=1)
    if max_chart_area is None:
        max_chart_area = float(area.sum() * preset["chart_area_fraction"])
    faces32 = np.ascontiguousarray(mesh.faces, dtype=np.uint32)
    nrm = None if mesh.normals is None else np.ascontiguousarray(mesh.normals, dtype=np.float32)
    po = xatlas.PackOptions()
    po.rotate_charts = False
    po.bruteForce = bool(preset["brute_force"])
    po.padding = int(padding)
    po.resolution = int(resolution)
    po.texels_per_unit = float(texels_per_unit) * scale
    t1 = time.perf_counter()
    best = None
    for cost, iterations in candidates:
        cand = xatlas.Atlas()
        cand.add_mesh(p32, faces32, normals=nrm)  # one mesh only: see the design notes
        co = xatlas.ChartOptions()
        co.fix_winding = True
        co.max_chart_area = float(max_chart_area) / scale**2
        co.max_cost = float(cost)
        co.max_iterations = iterations
        cand.generate(co, po)
        if int(cand.chart_count) == 0 or int(cand.atlas_count) == 0:
            continue
        cover = _atlas_coverage(cand) if len(candidates) > 1 else 0.0
        if best is None or cover > best[0]:
            best = (cover, (cost, iterations), cand)
    t_gen = time.perf_counter() - t1
    if best is None:
        raise BumptoolError(f"xatlas made no charts from the {len(mesh.faces)} faces "
                            "(are they all degenerate or slivers?); nothing was unwrapped", mesh.source or None)
    _, (max_cost, max_iterations), atlas = best
    w, h = int(atlas.width), int(atlas.height)
    side = float(max(w, h, 1))
    vmap, idx, uv = atlas.get_mesh(0)
    idx = idx.astype(np.int64).reshape(-1, 3)
    uvs = uv.astype(np.float64) * np.array([w, h]) / side  # undo the separate u/v normalisation
    new_faces, uvs, src, degenerate = replace_invalid_faces(idx, uvs, vmap.astype(np.int64), mesh.faces)
    if not np.isfinite(uvs).all():
        raise BumptoolError(f"xatlas returned {int((~np.isfinite(uvs).all(axis=1)).sum())} non-finite UVs; "
                            "nothing was written", mesh.source or None)
    out = Mesh(pos[src], new_faces, None if mesh.normals is None else mesh.normals[src], uvs, None,
               mesh.source, mesh.material, mesh.parts, dict(mesh.notes))
    stats = uv_stats(out.positions, out.uvs, out.faces)
    util = [float(atlas.get_utilization(i)) for i in range(int(atlas.atlas_count))]
    report = {
        "charts": int(atlas.chart_count), "atlases": int(atlas.atlas_count),
        "utilisation": float(np.mean(util)) if util else 0.0, "coverage": uv_coverage(out.uvs, out.faces),
        "stretch_l2": stats["stretch_l2"], "stretch_linf": stats["stretch_linf"],
        "flipped": stats["flipped"], "zero_area": stats["zero_area"], "degenerate_faces": degenerate,
        "vertices_in": mesh.vertex_count, "vertices_out": out.vertex_count, "faces": out.face_count,
        "width": w, "height": h, "model_scale": scale,
        "seconds": round(time.perf_counter() - t0, 6), "seconds_generate": round(t_gen, 6),
        "options": {"quality": quality, "resolution": resolution, "padding": padding,
                    "texels_per_unit": texels_per_unit, "max_chart_area": max_chart_area, "max_cost": max_cost,
                    "max_iterations": max_iterations, "fix_winding": True,
                    "rotate_charts": False, "brute_force": bool(preset["brute_force"])},
    }
    out.notes["unwrap"] = {k: v for k, v in report.items() if k != "options"}
    return out, report
