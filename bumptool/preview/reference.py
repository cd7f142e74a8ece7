"""Exact intersection of a view ray with the bilinearly interpolated depth field.

Based on the observation that, inside one bilinear cell, the depth along a
straight ray is a quadratic in the ray parameter: walk the texel cells the ray
crosses in order (a 2-D DDA in texel space) and, in each cell, solve
``D(uv(k)) - k = 0`` in closed form; the first root in the first cell that has
one is the hit. This is exact up to float64 rounding, unlike fine ray marching
plus bisection, which can step over a grazing hit.

Geometry (docs/preview.md, docs/conventions.md): the ray enters the relief at
the fragment's UV ``t`` at depth 0 and reaches depth ``k`` (in units of the
depth scale S, D in [0, 1]) at ``uv(k) = t - k * S * (vx/vz, vy/vz * W/H)``,
with ``v`` the unit tangent-space vector from the fragment to the eye. In
texel space that is ``(c, r)(k) = (c_t, r_t) + k * (dc, dr)`` with
``dc = -S*W*vx/vz`` and ``dr = +S*W*vy/vz`` (rows grow down). Since D <= 1, a
root always exists in k in [0, 1].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bumptool.preview.sampler import cell_corners, from_texel, to_texel

_INF = math.inf


@njit(cache=True, inline="always")
def _first_root(a2, b1, c0, s_len):
    """Smallest s in [0, s_len] with a2*s^2 + b1*s + c0 = 0 (c0 > 0), or inf."""
    best = _INF
    if a2 == 0.0:
        if b1 < 0.0:
            s = -c0 / b1
            if s <= s_len:
                best = s
    else:
        disc = b1 * b1 - 4.0 * a2 * c0
        if disc >= 0.0:
            sq = math.sqrt(disc)
            q = -0.5 * (b1 + sq) if b1 >= 0.0 else -0.5 * (b1 - sq)
            r1 = q / a2
            if 0.0 <= r1 <= s_len:
                best = r1
            if q != 0.0:
                r2 = c0 / q
                if 0.0 <= r2 <= s_len and r2 < best:
                    best = r2
    if best == _INF:
        # Rounding can hide a sign change that must be there: fall back to the secant.
        f_end = c0 + s_len * (b1 + s_len * a2)
        if f_end <= 0.0:
            best = s_len * c0 / (c0 - f_end) if c0 - f_end > 0.0 else s_len
    return best


@njit(cache=True, inline="always")
def _axis_start(cell, t, d):
    """One axis of the cell walk: the step (+1, -1 or 0) and the ray depth k at which the ray, at texel
    coordinate ``t`` in the cell from ``cell`` = floor(t) and moving ``d`` per unit k, first crosses a cell
    boundary (inf when d = 0)."""
    if d > 0.0:
        return 1, (cell + 1.0 - t) / d
    if d < 0.0:
        return -1, (cell - t) / d
    return 0, _INF


@njit(cache=True)
def reference_hit(depth, tu, tv, dc, dr):
    """First intersection of the ray from UV ``(tu, tv)`` with the bilinear depth field.

    Parameters
    ----------
    depth : (H, W) float32 array, D in [0, 1] (0 = top, 1 = deepest).
    tu, tv : entry UV (v up) at depth 0.
    dc, dr : texel-space displacement of the ray per unit depth k (see module doc).

    Returns
    -------
    (u, v, k, cells) : hit UV, the hit depth k in [0, 1], and the number of
    cells visited (each costs one 4-texel fetch, the same as one bilinear lookup).
    """
    h, w = depth.shape
    ct, rt = to_texel(tu, tv, w, h)
    ixf = math.floor(ct)
    iyf = math.floor(rt)
    ix = int(ixf)
    iy = int(iyf)
    sx, kx = _axis_start(ixf, ct, dc)
    sy, ky = _axis_start(iyf, rt, dr)
    k_in = 0.0
    cells = 0
    cap = int(abs(dc) + abs(dr)) + 8
    while True:
        cells += 1
        k_out = min(kx, ky, 1.0)
        c0, c1, r0, r1 = cell_corners(ix, iy, w, h)
        a = np.float64(depth[r0, c0])
        b = np.float64(depth[r0, c1])
        cc = np.float64(depth[r1, c0])
        d = np.float64(depth[r1, c1])
        fx0 = min(max(ct + k_in * dc - ix, 0.0), 1.0)
        fy0 = min(max(rt + k_in * dr - iy, 0.0), 1.0)
        e = a - b - cc + d
        d0 = a + (b - a) * fx0 + (cc - a) * fy0 + e * fx0 * fy0
        c_coef = d0 - k_in
        if c_coef <= 0.0:
            s = 0.0
        else:
            b_coef = (b - a) * dc + (cc - a) * dr + e * (fx0 * dr + fy0 * dc) - 1.0
            a_coef = e * dc * dr
            s = _first_root(a_coef, b_coef, c_coef, k_out - k_in)
        if s != _INF or k_out >= 1.0 or cells >= cap:
            k = k_in + s if s != _INF else k_out
            k = min(k, 1.0)
            u, v = from_texel(ct + k * dc, rt + k * dr, w, h)
            return u, v, k, cells
        if kx <= ky:
            k_in = kx
            ix += sx
            kx = (ix + (1.0 if sx > 0 else 0.0) - ct) / dc
        else:
            k_in = ky
            iy += sy
            ky = (iy + (1.0 if sy > 0 else 0.0) - rt) / dr
