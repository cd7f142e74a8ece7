"""Vertex normals: corner-angle-weighted averages of face normals, optionally split at creases.

Based on Thürmer and Wüthrich, "Computing vertex normals from polygonal
facets" (1998): each face contributes its unit normal weighted by the angle
of its corner at the vertex, so the result does not depend on how a surface
is triangulated. Vectorised (no Python loop over faces); float64.
"""

from __future__ import annotations

import numpy as np

FALLBACK_NORMAL = (0.0, 0.0, 1.0)
"""Given to a vertex whose faces are all degenerate (deterministic, never NaN)."""


def unit_scaled(positions: np.ndarray) -> np.ndarray:
    """Positions (float64) re-centred on their mean, times the power of two that brings max |p| into [0.5, 1).

    Scaling by a power of two is exact, so every ratio (normal directions,
    angles, relative areas) is unchanged bit for bit.
    """
    p = np.asarray(positions, dtype=np.float64)
    if not len(p):
        return p.copy()
    p = p - p.mean(axis=0)
    big = float(np.abs(p).max())
    if big > 0 and np.isfinite(big):
        p = p * 2.0 ** -(np.frexp(big)[1])  # exact (ldexp), max |p| in [0.5, 1)
    return p


def face_frames(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit face normals (F, 3) (zero for zero-area faces) and corner angles (F, 3) in radians.

    Positions are re-centred on their mean first so that far-from-origin
    meshes keep their precision, then scaled by a power of two (exact) that
    brings the largest coordinate near 1, so that neither a 1e-160 nor a
    1e160 model under- or overflows in the cross products.
    """
    p = unit_scaled(positions)
    tri = p[np.asarray(faces, dtype=np.int64)]  # (F, 3, 3)
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        normal = np.where(length > 0, cross / np.where(length > 0, length, 1.0), 0.0)
    angles = np.empty(faces.shape, dtype=np.float64)
    for k in range(3):  # three corners, not a loop over faces
        a = tri[:, (k + 1) % 3] - tri[:, k]
        b = tri[:, (k + 2) % 3] - tri[:, k]
        angles[:, k] = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
    return normal, angles


def _normalise_rows(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=1, keepdims=True)
    out = v / np.where(length > 1e-300, length, 1.0)
    out[length[:, 0] <= 1e-300] = FALLBACK_NORMAL
    return out


def vertex_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Angle-weighted unit vertex normals.

    Parameters
    ----------
    positions : (N, 3) float, model units.
    faces : (F, 3) int, counter-clockwise front faces.

    Returns
    -------
    (N, 3) float64 unit normals. A vertex with no non-degenerate face gets
    +Z. Never NaN. The sums use ``np.bincount`` (fixed order: deterministic).
    """
    faces = np.asarray(faces, dtype=np.int64)
    n = len(positions)
    normal, angles = face_frames(positions, faces)
    corner_v = faces.reshape(-1)
    w = (angles[:, :, None] * normal[:, None, :]).reshape(-1, 3)
    acc = np.stack([np.bincount(corner_v, weights=w[:, d], minlength=n) for d in range(3)], axis=1)
    return _normalise_rows(acc)


def crease_normals(positions: np.ndarray, faces: np.ndarray, *, crease_angle: float):
    """Per-corner normals that only average faces within ``crease_angle`` degrees, then split.

    Each corner's normal is the angle-weighted mean of the face normals at its
    vertex that differ from its own face normal by at most ``crease_angle``.
    Corners of one vertex with different results become different vertices.

    Returns
    -------
    corner_vertex : (3F,) int64 new vertex index of each corner (faces = reshape(-1, 3)).
    normals : (N', 3) float64 unit normals of the new vertices.
    source : (N',) int64 original vertex of each new vertex. Unreferenced
        original vertices are kept (at the end) with +Z.
    """
    faces = np.asarray(faces, dtype=np.int64)
    n = len(positions)
    normal, angles = face_frames(positions, faces)
    corner_v = faces.reshape(-1)
    corner_f = np.repeat(np.arange(len(faces)), 3)
    order = np.argsort(corner_v, kind="stable")
    sv = corner_v[order]
    starts = np.searchsorted(sv, sv, side="left")
    ends = np.searchsorted(sv, sv, side="right")
    size = ends - starts
    # all ordered pairs (i, j) of corners at the same vertex, in sorted positions
    i_pos = np.repeat(np.arange(len(sv)), size)
    j_pos = np.repeat(starts, size) + (np.arange(len(i_pos)) - np.repeat(np.cumsum(size) - size, size))
    ci, cj = order[i_pos], order[j_pos]
    ni, nj = normal[corner_f[ci]], normal[corner_f[cj]]
    keep = np.einsum("ij,ij->i", ni, nj) >= np.cos(np.radians(crease_angle)) - 1e-12
    keep |= ci == cj
    wj = angles.reshape(-1)[cj] * keep
    acc = np.stack([np.bincount(ci, weights=wj * nj[:, d], minlength=len(corner_v)) for d in range(3)], axis=1)
    corner_n = _normalise_rows(acc)
    key = np.concatenate([corner_v[:, None].astype(np.float64), np.round(corner_n, 9)], axis=1)
    uniq, inverse = np.unique(key, axis=0, return_inverse=True)
    source = uniq[:, 0].astype(np.int64)
    normals = _normalise_rows(uniq[:, 1:4])
    unused = np.setdiff1d(np.arange(n), source)
    if len(unused):
        source = np.concatenate([source, unused])
        normals = np.concatenate([normals, np.tile(FALLBACK_NORMAL, (len(unused), 1))])
    return inverse.reshape(-1).astype(np.int64), normals, source
