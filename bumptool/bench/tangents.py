"""Benchmark subject ``tangents``: speed (corners/s) and accuracy of :func:`bumptool.tangents.compute_tangents`.

Meshes are procedural UV spheres (nu x nv cells, seam and poles included).
``error`` = the 99th-percentile angle (deg) between the computed tangent and
the analytic dP/du on interior vertices (away from the UV seam and the pole
rows, where a one-sided discrete tangent is off by half a cell by design);
``max`` too. ``seconds`` is the best of 3 runs after a warm-up (numba
compile excluded), ``corners_per_s`` = 3 F / seconds.
"""

from __future__ import annotations

import time

import numpy as np

SUBJECT = "tangents"
PLOTS = [{"name": "speed", "x": "triangles", "y": "corners_per_s", "xlabel": "triangles",
          "ylabel": "corners per second", "aggregate": None, "pareto": False, "logx": True, "logy": False}]


def uv_sphere(nu: int, nv: int):
    """Positions, normals, UVs (v up), faces and the (nv+1, nu+1) vertex index grid of a UV sphere."""
    u = np.linspace(0.0, 1.0, nu + 1)
    v = np.linspace(0.0, 1.0, nv + 1)
    U, V = np.meshgrid(u, v, indexing="xy")
    th, ph = 2 * np.pi * U.ravel(), np.pi * (V.ravel() - 0.5)
    pos = np.stack([np.cos(ph) * np.cos(th), np.cos(ph) * np.sin(th), np.sin(ph)], axis=1)
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nv + 1, nu + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return pos, pos.copy(), np.stack([U.ravel(), V.ravel()], axis=1), faces, idx


def _row(nu: int, nv: int, weighting: str, repeats: int) -> dict:
    from bumptool.tangents import compute_tangents

    pos, nrm, uv, faces, idx = uv_sphere(nu, nv)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = compute_tangents(pos, nrm, uv, faces, weighting=weighting)
        best = min(best, time.perf_counter() - t0)
    interior = idx[2:-2, 1:-1].ravel()
    th = 2 * np.pi * uv[interior, 0]
    true = np.stack([-np.sin(th), np.cos(th), np.zeros_like(th)], axis=1)
    ang = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", res.tangents[interior], true), -1.0, 1.0)))
    return {"series": weighting, "setting": f"{len(faces) // 1000}k tris", "triangles": int(len(faces)),
            "seconds": best, "corners_per_s": 3 * len(faces) / best, "error": float(np.percentile(ang, 99)),
            "max": float(ang.max()), "error_unit": "deg"}


def sweep(*, quick: bool, progress=None) -> list[dict]:
    """Rows per weighting x mesh size (quick: up to 100k triangles; full: up to 1M)."""
    from bumptool.tangents import compute_tangents

    pos, nrm, uv, faces, _ = uv_sphere(8, 4)
    for w in ("angle", "area"):
        compute_tangents(pos, nrm, uv, faces, weighting=w)  # numba compile / cache load
    sizes = [(100, 50), (250, 200)] if quick else [(100, 50), (250, 200), (500, 500), (1000, 500)]
    rows = []
    for weighting in ("angle", "area"):
        for nu, nv in sizes:
            rows.append(_row(nu, nv, weighting, 1 if quick else 3))
            if progress:
                progress()
    return rows
