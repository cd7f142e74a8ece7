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
* Separate parts (objects of a file, or connected components) are added as
  separate xatlas meshes: xatlas builds their charts in parallel on its own
  thread pool, then packs them into one atlas.
* Defaults (``max_chart_area``, ``max_cost``) come from the benchmark in
  docs/bench/unwrap.md.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from bumptool.errors import BumptoolError

DEFAULT_RESOLUTION = 1024
DEFAULT_PADDING = 2
DEFAULT_MAX_COST = 2.0
"""xatlas's own default; see docs/benchmarks.md."""
DEFAULT_CHART_AREA_FRACTION = 1.0 / 32.0
"""max_chart_area = this fraction of the mesh's surface area (0 = unlimited).

From the unwrap benchmark (docs/benchmarks.md): about 2x faster than xatlas's
unlimited default over sphere, torus and scan-like meshes, with lower
stretch; utilisation is better on a sphere but worse on a torus."""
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
    out = {"faces": int(len(faces)), "flipped": int(np.count_nonzero((det < 0) & ~zero)),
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


def _parts(mesh, part_mode: str) -> np.ndarray:
    if part_mode == "none":
        return np.zeros(len(mesh.faces), np.int64)
    if mesh.parts is not None and len(np.unique(mesh.parts)) > 1:
        return np.asarray(mesh.parts, np.int64)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    f = mesh.faces
    n = len(mesh.positions)
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return labels[f[:, 0]].astype(np.int64)


def unwrap_mesh(mesh, *, resolution: int = DEFAULT_RESOLUTION, padding: int = DEFAULT_PADDING,
                texels_per_unit: float = 0.0, max_chart_area: float | None = None,
                max_cost: float = DEFAULT_MAX_COST, max_iterations: int = 1, parts: str = "auto"):
    """Unwrap ``mesh`` with xatlas; returns ``(new_mesh, report)``.

    Parameters
    ----------
    mesh : :class:`~bumptool.meshes.Mesh` (its UVs, if any, are replaced).
    resolution : atlas size in texels (the longer side); padding : texels between charts.
    texels_per_unit : texel density; 0 lets xatlas derive it from ``resolution``.
    max_chart_area : in model units squared; None = the mesh area times
        :data:`DEFAULT_CHART_AREA_FRACTION`; 0 = unlimited (xatlas default).
    max_cost : xatlas chart-growing cost limit (lower: more, flatter charts).
    parts : "auto" unwraps file objects / connected components as separate
        xatlas meshes (charted in parallel, packed together); "none" as one.

    Returns
    -------
    new_mesh : vertices split along chart seams (``source`` vertex attributes
        copied), UVs in [0, 1] v up, tangents dropped.
    report : JSON-safe: charts, atlases, utilisation, stretch_l2, stretch_linf,
        flipped, zero_area, degenerate_faces, vertices_in, vertices_out,
        width, height, seconds, options.
    """
    try:
        import xatlas
    except ImportError as e:  # pragma: no cover
        raise BumptoolError("unwrap needs xatlas: pip install xatlas") from e
    from bumptool.meshes import Mesh

    t0 = time.perf_counter()
    pos = np.asarray(mesh.positions, dtype=np.float64)
    centre = pos.mean(axis=0)
    p32 = (pos - centre).astype(np.float32)  # re-centred: float32 keeps its precision
    part_of_face = _parts(mesh, parts)
    part_ids = np.unique(part_of_face)
    area = 0.5 * np.linalg.norm(np.cross(pos[mesh.faces[:, 1]] - pos[mesh.faces[:, 0]],
                                         pos[mesh.faces[:, 2]] - pos[mesh.faces[:, 0]]), axis=1)
    if max_chart_area is None:
        max_chart_area = float(area.sum() * DEFAULT_CHART_AREA_FRACTION)
    atlas = xatlas.Atlas()
    local = []  # per part: (face ids, vertex ids)
    for pid in part_ids:
        fids = np.flatnonzero(part_of_face == pid)
        vids, inv = np.unique(mesh.faces[fids].reshape(-1), return_inverse=True)
        nrm = None if mesh.normals is None else np.ascontiguousarray(mesh.normals[vids], dtype=np.float32)
        atlas.add_mesh(np.ascontiguousarray(p32[vids]), inv.reshape(-1, 3).astype(np.uint32), nrm)
        local.append((fids, vids))
    co = xatlas.ChartOptions()
    co.fix_winding = True
    co.max_chart_area = float(max_chart_area)
    co.max_cost = float(max_cost)
    co.max_iterations = int(max_iterations)
    po = xatlas.PackOptions()
    po.rotate_charts = False
    po.padding = int(padding)
    po.resolution = int(resolution)
    po.texels_per_unit = float(texels_per_unit)
    t1 = time.perf_counter()
    atlas.generate(co, po)
    t_gen = time.perf_counter() - t1
    w, h = int(atlas.width), int(atlas.height)
    side = float(max(w, h, 1))
    new_src, new_uv, new_faces = [], [], np.empty((len(mesh.faces), 3), np.int64)
    offset = 0
    degenerate = 0
    for k, (fids, vids) in enumerate(local):
        vmap, idx, uv = atlas.get_mesh(k)
        vmap = vmap.astype(np.int64)
        idx = idx.astype(np.int64).reshape(-1, 3)
        uv = uv.astype(np.float64) * np.array([w, h]) / side  # undo the separate u/v normalisation
        idx, uv, src, n_bad = replace_invalid_faces(idx, uv, vids[vmap], mesh.faces[fids])
        degenerate += n_bad
        new_faces[fids] = idx + offset
        new_src.append(src)
        new_uv.append(uv)
        offset += len(src)
    src = np.concatenate(new_src)
    uvs = np.concatenate(new_uv)
    out = Mesh(pos[src], new_faces, None if mesh.normals is None else mesh.normals[src], uvs, None,
               mesh.source, mesh.material, mesh.parts, dict(mesh.notes))
    stats = uv_stats(out.positions, out.uvs, out.faces)
    util = [float(atlas.get_utilization(i)) for i in range(int(atlas.atlas_count))]
    report = {
        "charts": int(atlas.chart_count), "atlases": int(atlas.atlas_count),
        "utilisation": float(np.mean(util)) if util else 0.0,
        "stretch_l2": stats["stretch_l2"], "stretch_linf": stats["stretch_linf"],
        "flipped": stats["flipped"], "zero_area": stats["zero_area"], "degenerate_faces": degenerate,
        "vertices_in": mesh.vertex_count, "vertices_out": out.vertex_count, "faces": out.face_count,
        "parts": int(len(part_ids)), "width": w, "height": h,
        "seconds": round(time.perf_counter() - t0, 6), "seconds_generate": round(t_gen, 6),
        "options": {"resolution": resolution, "padding": padding, "texels_per_unit": texels_per_unit,
                    "max_chart_area": max_chart_area, "max_cost": max_cost, "fix_winding": True,
                    "rotate_charts": False},
    }
    out.notes["unwrap"] = {k: v for k, v in report.items() if k != "options"}
    return out, report
