"""UVs for a glTF document, per primitive and only where needed (``bumptool unwrap`` / ``gltf`` on glTF input).

A triangle primitive gets a new ``TEXCOORD_0`` from xatlas
(:func:`bumptool.unwrap.unwrap_mesh`) only when it has no UV set at all and
a texture of its material (or the ``unwrap`` command) needs one. Existing
UVs are replaced only with ``force``, and then with a warning. The unwrap
splits vertices along chart seams; every attribute and morph target of the
primitive is re-indexed with them (:func:`bumptool.gltf.edit.split_primitive`).
Geometry stays in mesh space; a mesh used by several nodes is unwrapped once.

Repeated geometry is charted once (:func:`repeat_of`): a primitive whose
triangles are the same index triples as an earlier one's and whose positions
(and normals) are the same up to a translation, within
:data:`REPEAT_TOLERANCE`, takes the earlier one's UVs and seams (the first in
document order is charted); its report says ``charted_like`` and its
measures (flips, stretch) are its own.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from bumptool.errors import BumptoolError
from bumptool.forked import run_forked
from bumptool.gltf.tangents_op import TRIANGLE_MODES

REPEAT_TOLERANCE = 1e-5
"""Repeated geometry: the largest difference of a position, after the two primitives' mean positions are
made to coincide, as a fraction of the earlier primitive's bounding-box diagonal (normals: of their unit
length). float32 positions translated by 10x a primitive's size differ by about 1e-6 of it."""


def repeat_of(meshes: list) -> list[int | None]:
    """For each mesh (:class:`~bumptool.triangle_mesh.Mesh`, in document order), the index of the first
    earlier mesh it repeats, or None (it is charted itself).

    A mesh repeats an earlier one when their faces are the same (T, 3) index arrays, their vertex counts
    are equal, and their positions, each minus its mean, and their normals (both or neither) differ by
    at most :data:`REPEAT_TOLERANCE` (positions: of the earlier one's bounding-box diagonal). Only a mesh
    that is charted itself is compared against, so the answer depends on the order only.
    """
    import hashlib

    firsts: dict[tuple, tuple[list[int], list[np.ndarray]]] = {}  # key -> (charted meshes, their signatures)
    out: list[int | None] = []
    for k, mesh in enumerate(meshes):
        faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        key = (faces.shape, len(mesh.positions), mesh.normals is None, hashlib.blake2b(faces.tobytes()).digest())
        sig = _signature(mesh)
        ids, sigs = firsts.setdefault(key, ([], []))
        found = None
        if ids and sig is not None:
            # a necessary condition, all at once: signatures within twice the tolerance (extent, corners)
            near = np.flatnonzero(np.abs(np.array(sigs)[:, :-1] - sig[:-1]).max(axis=1)
                                   <= 2 * REPEAT_TOLERANCE * np.array(sigs)[:, -1])
            found = next((ids[j] for j in near if np.array_equal(meshes[ids[j]].faces, mesh.faces)
                          and _same_shape(meshes[ids[j]], mesh)), None)
        if found is None and sig is not None:
            ids.append(k)
            sigs.append(sig)
        out.append(found)
    return out


def _signature(mesh) -> np.ndarray | None:
    """Extent, first and last position minus the mean, and the bounding-box diagonal; None if there is
    no finite, non-zero extent (such a mesh repeats nothing and is repeated by nothing)."""
    p = np.asarray(mesh.positions, dtype=np.float64)
    if not len(p):
        return None
    extent = np.ptp(p, axis=0)
    diag = float(np.linalg.norm(extent))
    if not np.isfinite(diag) or diag <= 0:
        return None
    centre = p.mean(axis=0)
    return np.concatenate([extent, p[0] - centre, p[-1] - centre, [diag]])


def _same_shape(a, b) -> bool:
    """Positions equal up to a translation, and normals equal, within REPEAT_TOLERANCE (see repeat_of);
    ``a`` has a finite, non-zero extent."""
    pa, pb = np.asarray(a.positions, dtype=np.float64), np.asarray(b.positions, dtype=np.float64)
    diag = float(np.linalg.norm(np.ptp(pa, axis=0)))
    if np.abs((pa - pa.mean(axis=0)) - (pb - pb.mean(axis=0))).max() > REPEAT_TOLERANCE * diag:
        return False
    if a.normals is None:
        return True
    na, nb = np.asarray(a.normals, dtype=np.float64), np.asarray(b.normals, dtype=np.float64)
    return bool(np.abs(na - nb).max(initial=0.0) <= REPEAT_TOLERANCE)


def texture_sets(material: dict) -> set[int]:
    """The texCoord sets the textures of a glTF material use (core slots, extensions, bumptool extras)."""
    found: set[int] = set()

    def walk(node, key=""):
        if isinstance(node, dict):
            if key.endswith("Texture") or key == "texture":
                if isinstance(node.get("index"), int):
                    found.add(int(node.get("texCoord", 0)))
            for k, v in node.items():
                walk(v, k)
        elif isinstance(node, list):
            for v in node:
                walk(v, key)

    walk(material)
    return found


def uv_sets(prim: dict) -> list[int]:
    """The n of every TEXCOORD_n the primitive has, sorted."""
    return sorted(int(k.split("_", 1)[1]) for k in prim.get("attributes", {})
                  if k.startswith("TEXCOORD_") and k.split("_", 1)[1].isdigit())


def needed_sets(doc, prim: dict) -> set[int]:
    """The UV sets that ``prim``'s material's textures need."""
    m = prim.get("material")
    mats = doc.json.get("materials", [])
    return texture_sets(mats[m]) if m is not None and 0 <= m < len(mats) else set()


NO_UV_HINT = "use --unwrap auto, or run `bumptool unwrap`"
"""The advice of the no-UVs error for ``gltf`` (whose --unwrap takes a mode); ``tangents`` gives its own."""


def add_uvs(doc, *, mode: str = "auto", command: bool = False, source: str | None = None, hint: str = NO_UV_HINT,
            options: dict | None = None) -> tuple[list[dict[str, Any]], set]:
    """Unwrap the primitives of ``doc`` that need UVs; returns (one report per primitive, changed pairs).

    mode : "auto" = only primitives without any UV set that need one (a
        texture uses it, or ``command`` is True: the ``unwrap`` command);
        "force" = every triangle primitive gets a new TEXCOORD_0, replacing
        its own (warning); "never" = a primitive that needs UVs and has none
        is an error.
    options : keyword options of :func:`bumptool.unwrap.unwrap_mesh`.
    hint : the advice the "has no UVs" error (mode "never") ends with: options of the command that runs.
    The changed set holds the (mesh, primitive) pairs whose TEXCOORD_0 is new
    (stored tangents there no longer apply, see :func:`.tangents_op.add_tangents`).
    Report: mesh, primitive, unwrapped (bool), reason, and for unwrapped ones
    unwrap (xatlas report), vertices_in, vertices_out, split_vertices (output
    vertices beyond the input vertices the triangles use; vertices no triangle
    uses are dropped), and ``charted_like`` ({"mesh", "primitive"}) for one
    that took an earlier primitive's UVs (:func:`repeat_of`).
    """
    from bumptool.conventions import uv_to_gltf
    from bumptool.gltf.compression import decode_compressed, is_compressed
    from bumptool.gltf.document import primitive_triangles
    from bumptool.gltf.edit import split_primitive
    from bumptool.gltf.reindex import compact_vertices, source_from_corners
    from bumptool.triangle_mesh import Mesh

    src = str(source or doc.source or "glTF")
    reports, changed, todo = [], set(), []
    for mi, mesh in enumerate(doc.json.get("meshes", [])):
        for pi, prim in enumerate(mesh.get("primitives", [])):
            rep: dict[str, Any] = {"mesh": mi, "primitive": pi, "unwrapped": False, "warnings": []}
            reports.append(rep)
            at = f"mesh {mi} primitive {pi}"  # errors name the file once (their path), warnings carry it
            where = f"{src}: {at}"
            has = uv_sets(prim)
            need = needed_sets(doc, prim) | ({0} if command else set())
            if prim.get("mode", 4) not in TRIANGLE_MODES:
                rep["reason"] = f"mode {prim.get('mode', 4)} is not triangles"
                continue
            if mode != "force":
                if has:
                    rep["reason"] = f"it has UVs (TEXCOORD_{', TEXCOORD_'.join(map(str, has))}); kept"
                    missing = sorted(need - set(has))
                    if missing:
                        rep["warnings"].append(f"{where}: its material uses TEXCOORD_{missing[0]}, which it does "
                                               "not have; not unwrapped because it has other UVs")
                    continue
                if not need:
                    rep["reason"] = "no texture needs UVs"
                    continue
                if mode == "never":
                    raise BumptoolError(f"{at} has no UVs and its textures need them ({hint})", src)
            if is_compressed(doc, prim):  # decoded only because it gets UVs (decode_compressed warns)
                decode_compressed(doc, mesh, prim)
                rep["decoded"] = True
            attrs = prim["attributes"]
            tri = primitive_triangles(doc, prim)
            pos = doc.accessor(attrs["POSITION"]).astype(np.float64)
            nrm = doc.accessor(attrs["NORMAL"]).astype(np.float64) if "NORMAL" in attrs else None
            todo.append((mi, pi, prim, rep, has, tri, len(pos), Mesh(pos, tri, nrm, source=src)))
    # every primitive's unwrap in one parallel pass (each its own atlas; the result does not depend on it);
    # a primitive that repeats an earlier one's geometry takes its UVs (repeat_of)
    like = repeat_of([t[-1] for t in todo])
    charted = [k for k, first in enumerate(like) if first is None]
    jobs = [(todo[k][-1], options or {}) for k in charted]
    if len(jobs) > 1:
        results = run_forked(_unwrap_or_error, jobs, workers=os.cpu_count() or 1, source=src, crashed="xatlas",
                             label="unwrap: primitives")
    else:
        results = [_unwrap_or_error(*job) for job in jobs]
    layouts: dict[int, tuple] = {}  # charted todo index -> (source map, triangles, UVs v up, report)
    for k, result in zip(charted, results, strict=True):
        mi, pi, _, _, _, tri, _, _ = todo[k]
        if isinstance(result, BumptoolError):
            raise BumptoolError(f"mesh {mi} primitive {pi}: {result.message}", src) from None
        out, report = result
        source_map = source_from_corners(tri, out.faces, out.vertex_count)
        keep, source_map, triangles = compact_vertices(source_map, out.faces)
        uv = out.uvs[keep]
        if not np.isfinite(uv).all():
            raise BumptoolError(f"mesh {mi} primitive {pi}: the unwrap gave non-finite UVs", src)
        layouts[k] = (source_map, triangles, uv, report)
    for k, (mi, pi, prim, rep, has, tri, n_pos, mesh) in enumerate(todo):
        first = like[k]
        source_map, triangles, uv, report = layouts[k if first is None else first]
        if first is not None:
            report = _reused_report(report, mesh.positions[source_map], uv, triangles)
            rep["charted_like"] = {"mesh": todo[first][0], "primitive": todo[first][1]}
        if has:
            rep["warnings"].append(f"{src}: mesh {mi} primitive {pi}: --force: its own UVs (TEXCOORD_0) were "
                                   "replaced by the unwrap")
        split_primitive(doc, prim, source_map, triangles, {"TEXCOORD_0": uv_to_gltf(uv).astype(np.float32)})
        changed.add((mi, pi))
        if mode == "force":
            why = "forced"
        elif command and not needed_sets(doc, prim):
            why = "the unwrap command"
        else:
            why = "a texture needs UVs and it had none"
        rep.update(unwrapped=True, reason=why,
                   unwrap=report, vertices_in=n_pos, vertices_out=len(source_map),
                   split_vertices=int(len(source_map) - len(np.unique(tri))))
    doc.warnings.extend(_per_primitive_warnings(reports, src))
    return reports, changed


def _per_primitive_warnings(reports: list[dict[str, Any]], src: str) -> list[str]:
    """The primitives' own warnings, then one line per kind of unwrap defect: named per primitive when
    one primitive has it, else once with the count of primitives and the total (a 123-primitive asset
    gets one line, not 123)."""
    out = [w for rep in reports for w in rep["warnings"]]
    kinds = (("flipped", "UV triangles are flipped (mirrored)"),
             ("degenerate_faces", "faces could not be charted (degenerate) and got zero-area UVs"))
    for key, what in kinds:
        hit = [rep for rep in reports if rep.get("unwrap", {}).get(key)]
        for rep in hit:
            rep["warnings"].append(f"{src}: mesh {rep['mesh']} primitive {rep['primitive']}: "
                                   f"{rep['unwrap'][key]} {what}")
        if len(hit) == 1:
            out.append(hit[0]["warnings"][-1])
        elif hit:
            total = sum(int(rep["unwrap"][key]) for rep in hit)
            first = ", ".join(f"mesh {rep['mesh']} primitive {rep['primitive']}" for rep in hit[:3])
            more = ", ..." if len(hit) > 3 else ""
            out.append(f"{src}: {len(hit)} primitives: {total} {what} in all ({first}{more})")
    return out


def _reused_report(report: dict, positions: np.ndarray, uv: np.ndarray, triangles: np.ndarray) -> dict:
    """The charted primitive's unwrap report for a primitive that took its UVs: its own flips and stretch
    (over its own positions), no seconds of its own."""
    from bumptool.uv_measures import uv_stats

    stats = uv_stats(positions, uv, triangles)
    return {**report, **{key: stats[key] for key in ("flipped", "zero_area", "stretch_l2", "stretch_linf")},
            "seconds": 0.0, "seconds_chart": 0.0, "seconds_pack": 0.0}


def _unwrap_or_error(mesh, options: dict):
    """:func:`_unwrap`, or the BumptoolError it raised (returned, so the caller names the primitive)."""
    try:
        return _unwrap(mesh, options)
    except BumptoolError as e:
        return e


def _unwrap(mesh, options: dict):
    from bumptool.unwrap import unwrap_mesh

    return unwrap_mesh(mesh, **options)
