"""The LOW surface at a sample, and the tangent frame a glTF viewer rebuilds there (docs/conventions.md).

Per pixel, from the vertex attributes interpolated with the barycentrics:

    n = normalize(N_interp),  t = normalize(T_interp.xyz),  b = w * cross(n, t)
    shaded normal = normalize(x * t + y * b + z * n)      (x, y, z) = the decoded texel, OpenGL

w is the triangle's handedness (its corners agree: :func:`bumptool.tangents.compute_tangents`
splits vertices at mirrors). :func:`to_tangent_space` inverts this map exactly,
so the viewer gets back the direction that was baked.
"""

from __future__ import annotations

import numpy as np


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.sqrt(np.einsum("ij,ij->i", v, v))
    return v / np.where(length > 0, length, 1.0)[:, None]


def interpolate(values: np.ndarray, faces: np.ndarray, face: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Barycentric interpolation of per-vertex ``values`` (N, C) at samples (face (S,), bary (S, 2)) -> (S, C)."""
    f = faces[face]
    b1 = bary[:, 0:1]
    b2 = bary[:, 1:2]
    return values[f[:, 0]] * (1.0 - b1 - b2) + values[f[:, 1]] * b1 + values[f[:, 2]] * b2


def viewer_frame(normals, tangents, faces, face, bary) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, b, n) per sample, each (S, 3) float64, as a glTF viewer rebuilds them (module doc).

    normals (N, 3), tangents (N, 4) xyz + w, faces (F, 3); face (S,), bary (S, 2) from
    :func:`bumptool.bake.raster.rasterise_uv`.
    """
    n = _unit(interpolate(np.asarray(normals, np.float64), faces, face, bary))
    t = _unit(interpolate(np.asarray(tangents, np.float64)[:, :3], faces, face, bary))
    w = np.where(interpolate(np.asarray(tangents, np.float64)[:, 3:4], faces, face, bary)[:, 0] >= 0, 1.0, -1.0)
    b = np.cross(n, t) * w[:, None]
    return t, b, n


def to_tangent_space(world: np.ndarray, t: np.ndarray, b: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The unit (x, y, z) whose viewer reconstruction normalize(x t + y b + z n) is ``world`` (S, 3).

    Solves [t b n] (x, y, z) = world exactly (Cramer's rule; t need not be
    perpendicular to n), then normalises. A singular frame (t parallel to n)
    gives +Z.
    """
    bc = np.cross(b, n)
    ca = np.cross(n, t)
    ab = np.cross(t, b)
    det = np.einsum("ij,ij->i", t, bc)
    v = np.stack([np.einsum("ij,ij->i", bc, world), np.einsum("ij,ij->i", ca, world),
                  np.einsum("ij,ij->i", ab, world)], axis=1)
    ok = np.abs(det) > 1e-12
    v = v / np.where(ok, det, 1.0)[:, None]
    v[~ok] = (0.0, 0.0, 1.0)
    return _unit(v)


def from_tangent_space(v: np.ndarray, t: np.ndarray, b: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The viewer's shaded normal normalize(x t + y b + z n), (S, 3), from OpenGL tangent-space ``v``."""
    return _unit(v[:, 0:1] * t + v[:, 1:2] * b + v[:, 2:3] * n)
