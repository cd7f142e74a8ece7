"""Compiled kernels for :mod:`bumptool.tangents` (numba, cache=True).

They take contiguous float64/int64 arrays and write into arrays the caller
allocates. Loops run sequentially in index order, so sums are deterministic.
The slow reference they must agree with is in tests/test_tangents.py.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def corner_terms(p, uv, faces, nrm, use_angle, uv_eps, area_eps, t_out, w_out, s_out, ok_out, valid_out):
    """Per corner: unit Gram-Schmidt tangent (eq. 17), weight, UV-area sign, validity.

    p (N, 3) re-centred positions; uv (N, 2) v up; faces (F, 3); nrm (N, 3) unit.
    use_angle: weight = corner angle in the vertex's tangent plane, else the
    triangle's 3D area. Invalid faces (UV-degenerate, zero area, not finite)
    give ok = False, weight 0, sign +1.
    """
    nf = faces.shape[0]
    for f in range(nf):
        i0 = faces[f, 0]
        i1 = faces[f, 1]
        i2 = faces[f, 2]
        e1x = p[i1, 0] - p[i0, 0]
        e1y = p[i1, 1] - p[i0, 1]
        e1z = p[i1, 2] - p[i0, 2]
        e2x = p[i2, 0] - p[i0, 0]
        e2y = p[i2, 1] - p[i0, 1]
        e2z = p[i2, 2] - p[i0, 2]
        s1 = uv[i1, 0] - uv[i0, 0]
        t1 = uv[i1, 1] - uv[i0, 1]
        s2 = uv[i2, 0] - uv[i0, 0]
        t2 = uv[i2, 1] - uv[i0, 1]
        det = s1 * t2 - s2 * t1  # eq. 15 denominator
        ext = max(abs(s1), abs(t1), abs(s2), abs(t2), abs(s2 - s1), abs(t2 - t1))
        cx = e1y * e2z - e1z * e2y
        cy = e1z * e2x - e1x * e2z
        cz = e1x * e2y - e1y * e2x
        area2 = math.sqrt(cx * cx + cy * cy + cz * cz)
        e3x = e2x - e1x
        e3y = e2y - e1y
        e3z = e2z - e1z
        edge2 = max(e1x * e1x + e1y * e1y + e1z * e1z, e2x * e2x + e2y * e2y + e2z * e2z,
                    e3x * e3x + e3y * e3y + e3z * e3z)
        sign = -1.0 if det < 0.0 else 1.0
        # eq. 15 times det: T det = t2 D1 - t1 D2
        tx = (e1x * t2 - e2x * t1) * sign
        ty = (e1y * t2 - e2y * t1) * sign
        tz = (e1z * t2 - e2z * t1) * sign
        tl = math.sqrt(tx * tx + ty * ty + tz * tz)
        valid = (abs(det) > uv_eps * ext * ext) and (area2 > area_eps * edge2) and math.isfinite(det) \
            and math.isfinite(tl) and math.isfinite(area2) and tl > 0.0
        valid_out[f] = valid
        if valid:
            tx /= tl
            ty /= tl
            tz /= tl
        for k in range(3):
            c = 3 * f + k
            if not valid:
                t_out[c, 0] = 0.0
                t_out[c, 1] = 0.0
                t_out[c, 2] = 0.0
                w_out[c] = 0.0
                s_out[c] = 1.0
                ok_out[c] = False
                continue
            v = faces[f, k]
            nx = nrm[v, 0]
            ny = nrm[v, 1]
            nz = nrm[v, 2]
            d = nx * tx + ny * ty + nz * tz  # eq. 17: T' = T - N (N . T)
            gx = tx - nx * d
            gy = ty - ny * d
            gz = tz - nz * d
            gl = math.sqrt(gx * gx + gy * gy + gz * gz)
            ok = gl > 1e-12
            if ok:
                gx /= gl
                gy /= gl
                gz /= gl
            else:
                gx = 0.0
                gy = 0.0
                gz = 0.0
            if use_angle:
                va = faces[f, (k + 1) % 3]
                vb = faces[f, (k + 2) % 3]
                ax = p[va, 0] - p[v, 0]
                ay = p[va, 1] - p[v, 1]
                az = p[va, 2] - p[v, 2]
                bx = p[vb, 0] - p[v, 0]
                by = p[vb, 1] - p[v, 1]
                bz = p[vb, 2] - p[v, 2]
                da = nx * ax + ny * ay + nz * az
                ax -= nx * da
                ay -= ny * da
                az -= nz * da
                db = nx * bx + ny * by + nz * bz
                bx -= nx * db
                by -= ny * db
                bz -= nz * db
                la = math.sqrt(ax * ax + ay * ay + az * az)
                lb = math.sqrt(bx * bx + by * by + bz * bz)
                cosang = 0.0
                if la > 0.0 and lb > 0.0:
                    cosang = (ax * bx + ay * by + az * bz) / (la * lb)
                cosang = min(1.0, max(-1.0, cosang))
                w = math.acos(cosang)
            else:
                w = 0.5 * area2
            if not (ok and math.isfinite(w)):
                w = 0.0
            t_out[c, 0] = gx
            t_out[c, 1] = gy
            t_out[c, 2] = gz
            w_out[c] = w
            s_out[c] = sign
            ok_out[c] = ok


@numba.njit(cache=True, nogil=True)
def accumulate(corner_new, w, t, m, acc, total):
    """acc[corner_new[c]] += w[c] * t[c]; total[...] += w[c], in corner order."""
    for c in range(corner_new.shape[0]):
        j = corner_new[c]
        wc = w[c]
        acc[j, 0] += wc * t[c, 0]
        acc[j, 1] += wc * t[c, 1]
        acc[j, 2] += wc * t[c, 2]
        total[j] += wc


def empty_corner_arrays(n_faces: int):
    """Allocate the outputs of :func:`corner_terms` for ``n_faces`` faces."""
    nc = 3 * n_faces
    return (np.empty((nc, 3)), np.empty(nc), np.empty(nc), np.empty(nc, dtype=np.bool_),
            np.empty(n_faces, dtype=np.bool_))
