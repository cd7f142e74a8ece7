"""Compiled per-sample loops of the bake (numba; imported lazily by :mod:`bumptool.bake.core`).

Each loop writes only its own sample's slots (``prange`` over samples), so the
results do not depend on the thread count. The maths is that of
:mod:`bumptool.bake.frames` (the viewer frame and its inverse) and
:meth:`bumptool.bake.rays.HighScene.first_hit` (the float64 refinement, which the
cage path uses as it is).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from bumptool._tangent_kernels import cross, edges


@njit(cache=True, parallel=True)
def low_frames(face, bary, lpos, lnrm, ltan, lfaces, P, T, B, N):
    """LOW point P and viewer frame (t, b, n) at each sample (face (S,), bary (S, 2)); (S, 3) outputs."""
    for s in prange(face.shape[0]):
        f = face[s]
        b1 = bary[s, 0]
        b2 = bary[s, 1]
        b0 = 1.0 - b1 - b2
        i0 = lfaces[f, 0]
        i1 = lfaces[f, 1]
        i2 = lfaces[f, 2]
        nl = 0.0
        tl = 0.0
        for k in range(3):
            P[s, k] = b0 * lpos[i0, k] + b1 * lpos[i1, k] + b2 * lpos[i2, k]
            N[s, k] = b0 * lnrm[i0, k] + b1 * lnrm[i1, k] + b2 * lnrm[i2, k]
            T[s, k] = b0 * ltan[i0, k] + b1 * ltan[i1, k] + b2 * ltan[i2, k]
            nl += N[s, k] * N[s, k]
            tl += T[s, k] * T[s, k]
        nl = math.sqrt(nl)
        tl = math.sqrt(tl)
        for k in range(3):
            if nl > 0.0:
                N[s, k] /= nl
            if tl > 0.0:
                T[s, k] /= tl
        w = b0 * ltan[i0, 3] + b1 * ltan[i1, 3] + b2 * ltan[i2, 3]
        sign = 1.0 if w >= 0.0 else -1.0
        bx, by, bz = cross(N[s, 0], N[s, 1], N[s, 2], T[s, 0], T[s, 1], T[s, 2])
        B[s, 0] = bx * sign
        B[s, 1] = by * sign
        B[s, 2] = bz * sign


@njit(cache=True, parallel=True)
def nearest_refined(P, N, prim_f, tfar_f, prim_b, tfar_b, hpos, hfaces, hnrm, prim, dist, point, nh):
    """Pick the nearer of the front (+N) and back (-N) Embree hits, in float64; HIGH's normal there.

    prim (S,) int64 (-1 = miss), dist (S,) signed distance along N, point (S, 3) the hit,
    nh (S, 3) HIGH's interpolated unit normal (barycentrics clamped onto the triangle).
    """
    for s in prange(P.shape[0]):
        best = -1
        best_t = np.inf
        best_side = 1.0
        for side in range(2):
            p = prim_f[s] if side == 0 else prim_b[s]
            if p < 0:
                continue
            sg = 1.0 if side == 0 else -1.0
            a = hfaces[p, 0]
            b = hfaces[p, 1]
            c = hfaces[p, 2]
            e1x, e1y, e1z, e2x, e2y, e2z = edges(hpos, a, b, c)
            nx, ny, nz = cross(e1x, e1y, e1z, e2x, e2y, e2z)
            den = sg * (nx * N[s, 0] + ny * N[s, 1] + nz * N[s, 2])
            num = nx * (hpos[a, 0] - P[s, 0]) + ny * (hpos[a, 1] - P[s, 1]) + nz * (hpos[a, 2] - P[s, 2])
            nlen = math.sqrt(nx * nx + ny * ny + nz * nz)
            if abs(den) > 1e-12 * nlen:
                t = num / den
            else:  # grazing: keep Embree's distance
                t = tfar_f[s] if side == 0 else tfar_b[s]
            if t < 0.0:
                t = 0.0
            if t < best_t:
                best = p
                best_t = t
                best_side = sg
        prim[s] = best
        if best < 0:
            dist[s] = np.nan
            continue
        d = best_side * best_t
        dist[s] = d
        for k in range(3):
            point[s, k] = P[s, k] + d * N[s, k]
        a = hfaces[best, 0]
        b = hfaces[best, 1]
        c = hfaces[best, 2]
        d11 = 0.0
        d12 = 0.0
        d22 = 0.0
        q1 = 0.0
        q2 = 0.0
        for k in range(3):
            e1 = hpos[b, k] - hpos[a, k]
            e2 = hpos[c, k] - hpos[a, k]
            q = point[s, k] - hpos[a, k]
            d11 += e1 * e1
            d12 += e1 * e2
            d22 += e2 * e2
            q1 += q * e1
            q2 += q * e2
        det = d11 * d22 - d12 * d12
        if not det > 0.0:
            det = 1.0
        w1 = (d22 * q1 - d12 * q2) / det
        w2 = (d11 * q2 - d12 * q1) / det
        w1 = min(max(w1, 0.0), 1.0)
        w2 = min(max(w2, 0.0), 1.0 - w1)
        w0 = 1.0 - w1 - w2
        ln = 0.0
        for k in range(3):
            nh[s, k] = w0 * hnrm[a, k] + w1 * hnrm[b, k] + w2 * hnrm[c, k]
            ln += nh[s, k] * nh[s, k]
        ln = math.sqrt(ln)
        if ln > 0.0:
            for k in range(3):
                nh[s, k] /= ln


@njit(cache=True, parallel=True)
def tangent_space(world, T, B, N, prim, out):
    """The unit (x, y, z) with normalize(x t + y b + z n) = world (Cramer's rule), per sample with prim >= 0;
    +Z if the frame is singular."""
    for s in prange(world.shape[0]):
        if prim[s] < 0:
            continue
        # rows of the inverse: b x n, n x t, t x b, over det = t . (b x n)
        tx, ty, tz = T[s, 0], T[s, 1], T[s, 2]
        bx, by, bz = B[s, 0], B[s, 1], B[s, 2]
        nx, ny, nz = N[s, 0], N[s, 1], N[s, 2]
        bcx, bcy, bcz = cross(bx, by, bz, nx, ny, nz)
        cax, cay, caz = cross(nx, ny, nz, tx, ty, tz)
        abx, aby, abz = cross(tx, ty, tz, bx, by, bz)
        det = tx * bcx + ty * bcy + tz * bcz
        if not abs(det) > 1e-12:
            out[s, 0] = 0.0
            out[s, 1] = 0.0
            out[s, 2] = 1.0
            continue
        x = (bcx * world[s, 0] + bcy * world[s, 1] + bcz * world[s, 2]) / det
        y = (cax * world[s, 0] + cay * world[s, 1] + caz * world[s, 2]) / det
        z = (abx * world[s, 0] + aby * world[s, 1] + abz * world[s, 2]) / det
        ln = math.sqrt(x * x + y * y + z * z)
        out[s, 0] = x / ln
        out[s, 1] = y / ln
        out[s, 2] = z / ln


@njit(cache=True)
def accumulate(texel, prim, dist, v, nh, hits, sum_n, sum_d, sum_o, want_n, want_d, want_o):
    """Add each hit sample to its texel's sums, sequentially in sample order (so the sums are deterministic)."""
    for s in range(texel.shape[0]):
        if prim[s] < 0:
            continue
        t = texel[s]
        hits[t] += 1.0
        if want_d:
            sum_d[t] += dist[s]
        for k in range(3):
            if want_n:
                sum_n[t, k] += v[s, k]
            if want_o:
                sum_o[t, k] += nh[s, k]
