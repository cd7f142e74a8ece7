"""numba kernels of the cone-map bake (:mod:`bumptool.cone`): an exact 2-D Euclidean distance transform,
the far bound per depth level, and the exact near-disc search. Contiguous arrays and scalars in, outputs
allocated by the caller. Depths are in texels (z = D * S * W); distances in texels.

Each is a ``nogil`` kernel over a range of rows (or columns) ``[i0, i1)`` that
:func:`bumptool.row_bands.run_bands` runs on threads, every row on its own, so the results do not depend
on the thread count (``parallel=True`` kernels compile their bodies twice; see :mod:`bumptool.row_bands`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_INF = 1e30


@njit(cache=True, nogil=True)
def edt_columns(mask, wrap, g, j0, j1):
    """The column pass of :func:`bumptool.cone.edt_squared` for columns ``[j0, j1)``: ``g[i, j]`` = the 1-D
    distance (texels) from row i to the nearest True of column j (cyclic when ``wrap``), 1e30 if none."""
    h = mask.shape[0]
    for j in range(j0, j1):  # two sweeps (cyclic when wrapping)
        last = -1
        for i in range(h):
            if mask[i, j]:
                last = i
            g[i, j] = i - last if last >= 0 else _INF
        if wrap and last >= 0:
            for i in range(h):
                if mask[i, j]:
                    break
                g[i, j] = min(g[i, j], i + h - last)
        last = -1
        for i in range(h - 1, -1, -1):
            if mask[i, j]:
                last = i
            if last >= 0:
                g[i, j] = min(g[i, j], last - i)
        if wrap:
            first = -1
            for i in range(h):
                if mask[i, j]:
                    first = i
                    break
            if first >= 0:
                for i in range(h - 1, -1, -1):
                    if mask[i, j]:
                        break
                    g[i, j] = min(g[i, j], first + h - i)


@njit(cache=True, nogil=True)
def edt_rows(g, wrap, out, i0, i1):
    """The row pass for rows ``[i0, i1)``: ``out[i, x]`` = min over q of (x - q)² + g(i, q)², the lower
    envelope of parabolas (Felzenszwalb and Huttenlocher), over three periods when ``wrap``."""
    w = g.shape[1]
    reps = 3 if wrap else 1
    n = w * reps
    v = np.empty(n, np.int64)
    z = np.empty(n + 1, np.float64)
    f = np.empty(n, np.float64)
    for i in range(i0, i1):
        k = -1
        for qq in range(n):
            q = qq - (w if wrap else 0)
            gq = g[i, qq % w]
            if gq >= _INF:
                continue
            fq = gq * gq
            f[qq] = fq
            while True:
                if k < 0:
                    k = 0
                    v[0] = qq
                    z[0] = -_INF
                    z[1] = _INF
                    break
                p = v[k] - (w if wrap else 0)
                s = ((fq + q * q) - (f[v[k]] + p * p)) / (2.0 * (q - p))
                if s <= z[k]:
                    k -= 1
                    continue
                k += 1
                v[k] = qq
                z[k] = s
                z[k + 1] = _INF
                break
        if k < 0:
            for x in range(w):
                out[i, x] = _INF
            continue
        kk = 0
        for x in range(w):
            while z[kk + 1] < x:
                kk += 1
            p = v[kk] - (w if wrap else 0)
            out[i, x] = (x - p) * (x - p) + f[v[kk]]


@njit(cache=True, nogil=True)
def far_update(z, dist2, block, level_min, radius, s_far, i0, i1):
    """s_far = max(s_far, (z - level_min) / max(d, radius)) where z > level_min.

    The bound on (z_p - z_q) / |p - q| over the level's texels q at least ``radius`` away: each is at
    least d away and no shallower than the level's shallowest. ``dist2`` is the squared distance in
    blocks of ``block``² texels (block 1: texels) from p's block to the nearest block holding the level;
    d = block·sqrt(dist2) - (block - 1)·sqrt(2) <= |p - q| for any two texels of those blocks. Rows
    ``[i0, i1)``."""
    w = z.shape[1]
    slack = (block - 1) * math.sqrt(2.0)
    for i in range(i0, i1):
        for j in range(w):
            dz = z[i, j] - level_min
            if dz > 0.0:
                d = max(block * math.sqrt(dist2[i // block, j // block]) - slack, radius)
                s = dz / d
                if s > s_far[i, j]:
                    s_far[i, j] = s


@njit(cache=True, nogil=True)
def near_search(zpad, pad, dirs, radius, s_cons, s_relax, i0, i1):
    """Exact slopes over every texel q with |q - p| < ``radius``, walked along primitive lattice rays.

    ``zpad`` is the depth (H + 2·pad, W + 2·pad) padded by ``pad`` >= radius texels: wrapped copies, or NaN
    where the image ends (the ray stops there). For texel p and q = p + j*(a, b) (``dirs`` rows are
    primitive (a, b), j = 1, 2, ...), the slope is g = (z_p - z_q) / |q - p|. ``s_cons`` = the largest g
    (the conservative cone's 1 / ratio); ``s_relax`` = the largest g that is not a record low of its ray
    (g > min of the g before it on the same ray): the ray from the top down the cone's edge may be under
    the surface next to the apex, but once out it stays out. Outputs (H, W), rows ``[i0, i1)``.
    """
    w = s_cons.shape[1]
    nd = dirs.shape[0]
    for i in range(i0, i1):
        for jx in range(w):
            zp = zpad[i + pad, jx + pad]
            sc = 0.0
            sr = 0.0
            for d in range(nd):
                a = dirs[d, 0]
                b = dirs[d, 1]
                step = math.sqrt(a * a + b * b)
                m = _INF
                k = 1
                r = step
                while r < radius:
                    zq = zpad[i + pad + k * b, jx + pad + k * a]
                    if zq != zq:
                        break
                    g = (zp - zq) / r
                    if g > sc:
                        sc = g
                    if g <= m:
                        m = g
                    elif g > sr:
                        sr = g
                    k += 1
                    r = k * step
            s_cons[i, jx] = sc
            s_relax[i, jx] = sr
