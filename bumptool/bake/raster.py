"""Conservative UV-space rasterisation of a mesh: which triangle and where, for K samples per texel.

Texel (row i, column j) of an H x W map covers u in [j/W, (j+1)/W] and v in
[1 - (i+1)/H, 1 - i/H] (v up, row 0 at the top: docs/conventions.md). Its K
samples sit at fixed offsets inside it (:func:`sample_offsets`: K points of the
R2 low-discrepancy sequence centred on the texel, the centre itself for K = 1),
the same in every texel, so the result is deterministic.

A sample belongs to the first triangle (lowest face index) whose UV triangle
contains it; a sample that no triangle contains takes the nearest triangle
within a conservative radius (the texel's half-diagonal, plus the sample's
distance from the centre). So every texel that a triangle touches is covered.
Such a sample keeps its barycentrics **extrapolated** (the triangle's
attributes continued linearly past its edge, as bilinear filtering across the
island border expects: a texel centre's value is the surface's value at that
centre), unless one is below -:data:`MAX_EXTRAPOLATION` (a sliver), where
they are clamped onto the nearest edge.
Overlapping UVs therefore resolve to the lower face index, the same way on
every run.

The kernel runs over row bands in parallel (``prange``); each band walks the
faces in index order, so the result does not depend on the thread count.
"""

from __future__ import annotations

import math

import numpy as np

PLASTIC = 1.32471795724474602596
"""The plastic number, the root of x^3 = x + 1: the R2 sequence's generator."""
BANDS = 64
MAX_EXTRAPOLATION = 1.0
"""Outside samples keep their extrapolated barycentrics while none is below -MAX_EXTRAPOLATION; else clamped."""


def sample_offsets(k: int) -> np.ndarray:
    """(K, 2) sample offsets inside a texel, in [0, 1)^2 texel units (x right, y down the rows).

    frac(0.5 + m * (1/g, 1/g^2)) for m = -(K-1)/2 ... (K-1)/2 in steps of 1, g the plastic
    number (the R2 low-discrepancy sequence, centred): well spread for any K and point-symmetric
    about the texel centre, so the samples' mean is the centre (K = 1 is the centre itself).
    """
    if k < 1:
        raise ValueError(f"samples per texel must be >= 1, got {k}")
    m = np.arange(k, dtype=np.float64)[:, None] - (k - 1) / 2.0
    return np.mod(0.5 + m * np.array([1.0 / PLASTIC, 1.0 / PLASTIC ** 2]), 1.0)


def _kernel():
    from numba import njit, prange

    @njit(cache=True, parallel=True)
    def rasterise(px, py, faces, width, height, offs, limit, bands, max_extra, face_out, bary_out):
        nf = faces.shape[0]
        ns = offs.shape[0]
        reach = 0.0
        for k in range(ns):
            reach = max(reach, limit[k])
        for band in prange(bands):
            r_lo = band * height // bands
            r_hi = (band + 1) * height // bands
            if r_lo >= r_hi:
                continue
            best = np.empty((r_hi - r_lo, width, ns))
            for r in range(r_hi - r_lo):
                for c in range(width):
                    for k in range(ns):
                        best[r, c, k] = limit[k]
            for f in range(nf):
                a = faces[f, 0]
                b = faces[f, 1]
                cc = faces[f, 2]
                xa, ya, xb, yb, xc, yc = px[a], py[a], px[b], py[b], px[cc], py[cc]
                area = (xb - xa) * (yc - ya) - (xc - xa) * (yb - ya)
                if not (abs(area) > 1e-18):
                    continue  # degenerate (or non-finite) in UV: covers nothing
                rmin = max(math.floor(min(ya, yb, yc) - reach), r_lo)
                rmax = min(math.floor(max(ya, yb, yc) + reach), r_hi - 1)
                if rmin > rmax:
                    continue
                cmin = max(math.floor(min(xa, xb, xc) - reach), 0)
                cmax = min(math.floor(max(xa, xb, xc) + reach), width - 1)
                if cmin > cmax:
                    continue
                inv = 1.0 / area
                for r in range(rmin, rmax + 1):
                    for col in range(cmin, cmax + 1):
                        for k in range(ns):
                            x = col + offs[k, 0]
                            y = r + offs[k, 1]
                            l1 = ((xc - xa) * (y - ya) - (x - xa) * (yc - ya)) * -inv
                            l2 = ((xb - xa) * (y - ya) - (x - xa) * (yb - ya)) * inv
                            l0 = 1.0 - l1 - l2
                            if l0 >= 0.0 and l1 >= 0.0 and l2 >= 0.0:
                                d = 0.0
                            else:
                                # distance to the nearest point on the three edges
                                b1 = l1
                                b2 = l2
                                extrapolate = min(l0, l1, l2) >= -max_extra
                                d = 1e300
                                for e in range(3):
                                    if e == 0:
                                        x0, y0, x1, y1 = xa, ya, xb, yb
                                    elif e == 1:
                                        x0, y0, x1, y1 = xb, yb, xc, yc
                                    else:
                                        x0, y0, x1, y1 = xc, yc, xa, ya
                                    ex = x1 - x0
                                    ey = y1 - y0
                                    ll = ex * ex + ey * ey
                                    s = ((x - x0) * ex + (y - y0) * ey) / ll if ll > 0.0 else 0.0
                                    s = min(max(s, 0.0), 1.0)
                                    qx = x0 + s * ex - x
                                    qy = y0 + s * ey - y
                                    de = math.sqrt(qx * qx + qy * qy)
                                    if de < d:
                                        d = de
                                        if extrapolate:
                                            l1 = b1
                                            l2 = b2
                                        elif e == 0:
                                            l0, l1, l2 = 1.0 - s, s, 0.0
                                        elif e == 1:
                                            l0, l1, l2 = 0.0, 1.0 - s, s
                                        else:
                                            l0, l1, l2 = s, 0.0, 1.0 - s
                            if d < best[r - r_lo, col, k]:
                                best[r - r_lo, col, k] = d
                                face_out[r, col, k] = f
                                bary_out[r, col, k, 0] = l1
                                bary_out[r, col, k, 1] = l2

    return rasterise


_RASTERISE = None


def rasterise_uv(uvs, faces, width: int, height: int, samples: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Conservatively rasterise a mesh's UV layout: per texel sample, its triangle and barycentrics.

    uvs : (N, 2) float, v up (bumptool's convention); the map covers [0, 1]^2,
        triangles outside it cover nothing. faces : (F, 3) int.
    width, height : the map size in texels. samples : K per texel (:func:`sample_offsets`).

    Returns ``(face, bary)``: face (H, W, K) int32, -1 where no triangle is
    within reach; bary (H, W, K, 2) float64, the weights of corners 1 and 2
    (corner 0 has 1 - b1 - b2); negative (extrapolated) on samples outside every
    triangle (module doc). Row 0 is the map's top row.
    """
    global _RASTERISE
    if _RASTERISE is None:
        _RASTERISE = _kernel()
    uv = np.asarray(uvs, dtype=np.float64)
    px = np.ascontiguousarray(np.clip(uv[:, 0] * width, -1e12, 1e12))  # keeps floor() within int64
    py = np.ascontiguousarray(np.clip((1.0 - uv[:, 1]) * height, -1e12, 1e12))
    offs = sample_offsets(samples)
    limit = math.sqrt(0.5) + np.hypot(offs[:, 0] - 0.5, offs[:, 1] - 0.5) + 1e-9
    face = np.full((height, width, len(offs)), -1, np.int32)
    bary = np.zeros((height, width, len(offs), 2))
    _RASTERISE(px, py, np.ascontiguousarray(faces, dtype=np.int64), int(width), int(height), offs, limit,
               min(BANDS, int(height)), MAX_EXTRAPOLATION, face, bary)
    return face, bary


def inside_share(uvs, faces) -> float:
    """The share of faces whose UV triangle lies wholly inside [0, 1]^2 (the rest bake partly or not at all)."""
    tri = np.asarray(uvs, dtype=np.float64)[np.asarray(faces)]
    ok = ((tri >= 0.0) & (tri <= 1.0)).all(axis=(1, 2))
    return float(ok.mean()) if len(ok) else 1.0
