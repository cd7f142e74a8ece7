"""Compiled kernels for :mod:`bumptool.tangents` (numba, cache=True): MikkTSpace's steps, one kernel each.

They take contiguous float64/int64 arrays and write into arrays the caller
allocates. Loops run sequentially in index order, so sums are deterministic.
The steps follow Mikkelsen's reference ``mikktspace.c`` (``genTangSpace``):
weld equal vertices, drop triangles with a repeated welded vertex, per
triangle the unit dP/du and dP/dv with the UV-area sign, triangle neighbours
across edges of the welded mesh, per-vertex groups grown across those edges
(fans of one orientation), and per group the angle-weighted tangent. The
grouping itself is :mod:`bumptool._tangent_group_kernels`. The slow
reference they must agree with is in tests/test_tangents.py.

The small inlined pieces of a tangent frame (:func:`edges`, :func:`cross`,
:func:`reject`, :func:`project`, :func:`corner_angle`, :func:`rows_equal`)
are defined here once; the grouping kernels and the bake's
(:mod:`bumptool.bake._kernels`) import them.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline="always")
def _mix(h, x):
    """Fold 64 bits x into the hash h, then mix all bits (splitmix64's finaliser): float32 values stored as
    float64 have 29 zero low bits, which a shift-add hash would leave in the table index."""
    z = h ^ x
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@numba.njit(cache=True, nogil=True, inline="always")
def rows_equal(a, i, j):
    """True when rows i and j of the 2-D array ``a`` are equal element for element (``!=``: NaN never equal)."""
    for c in range(a.shape[1]):
        if a[i, c] != a[j, c]:
            return False
    return True


@numba.njit(cache=True, nogil=True)
def weld(keys, rep_out):
    """rep_out[i] = the lowest index j <= i whose row keys[j] equals keys[i] bit for bit (MikkTSpace's welding).

    keys (N, K) uint64: the bits of each vertex's position, normal and UV, -0.0
    made +0.0 and NaN rows given unique bits by the caller. Open addressing
    hash table: O(N), no sort.
    """
    n, k = keys.shape
    size = 1
    while size < 2 * n + 2:
        size *= 2
    table = np.full(size, -1, np.int64)
    mask = np.uint64(size - 1)
    for i in range(n):
        h = np.uint64(k)
        for c in range(k):
            h = _mix(h, keys[i, c])
        slot = h & mask
        while True:
            j = table[slot]
            if j < 0:
                table[slot] = i
                rep_out[i] = i
                break
            if rows_equal(keys, j, i):
                rep_out[i] = j
                break
            slot = (slot + np.uint64(1)) & mask


@numba.njit(cache=True, nogil=True, inline="always")
def edges(p, i0, i1, i2):
    """The two edge vectors of triangle (i0, i1, i2) from its first corner: (e1x, e1y, e1z, e2x, e2y, e2z) with
    e1 = p[i1] - p[i0], e2 = p[i2] - p[i0]; p (N, 3) float64, in the positions' units."""
    return (p[i1, 0] - p[i0, 0], p[i1, 1] - p[i0, 1], p[i1, 2] - p[i0, 2],
            p[i2, 0] - p[i0, 0], p[i2, 1] - p[i0, 1], p[i2, 2] - p[i0, 2])


@numba.njit(cache=True, nogil=True, inline="always")
def cross(ax, ay, az, bx, by, bz):
    """The cross product a x b, (x, y, z) (right-handed: +X x +Y = +Z)."""
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@numba.njit(cache=True, nogil=True, inline="always")
def reject(nx, ny, nz, x, y, z):
    """(x, y, z) minus its component along the unit n (eq. 17: T' = T - N (N . T)): its part in n's plane."""
    d = nx * x + ny * y + nz * z
    return x - nx * d, y - ny * d, z - nz * d


@numba.njit(cache=True, nogil=True, inline="always")
def _triangle(p, uv, i0, i1, i2, uv_eps, dir_eps):
    """(sx, sy, sz, tx, ty, tz, sign, usable, area2): unit dP/du * sign, unit dP/dv * sign, sign (+1
    orientation preserving, else -1), whether the triangle is usable (MikkTSpace: UV area and both
    derivatives non-zero; zeros where not) and twice its 3D area."""
    e1x, e1y, e1z, e2x, e2y, e2z = edges(p, i0, i1, i2)
    s1 = uv[i1, 0] - uv[i0, 0]
    t1 = uv[i1, 1] - uv[i0, 1]
    s2 = uv[i2, 0] - uv[i0, 0]
    t2 = uv[i2, 1] - uv[i0, 1]
    det = s1 * t2 - s2 * t1  # eq. 15 denominator, twice the signed UV area
    cx, cy, cz = cross(e1x, e1y, e1z, e2x, e2y, e2z)
    area2 = math.sqrt(cx * cx + cy * cy + cz * cz)
    sign = 1.0 if det > 0.0 else -1.0
    # MikkTSpace's vOs = t31y d1 - t21y d2 and vOt = -t31x d1 + t21x d2 (eq. 15 times det), times sign(det)
    sx = (e1x * t2 - e2x * t1) * sign
    sy = (e1y * t2 - e2y * t1) * sign
    sz = (e1z * t2 - e2z * t1) * sign
    tx = (e2x * s1 - e1x * s2) * sign
    ty = (e2y * s1 - e1y * s2) * sign
    tz = (e2z * s1 - e1z * s2) * sign
    sl = math.sqrt(sx * sx + sy * sy + sz * sz)
    tl = math.sqrt(tx * tx + ty * ty + tz * tz)
    l1 = math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
    l2 = math.sqrt(e2x * e2x + e2y * e2y + e2z * e2z)
    # zero, or cancelled down to rounding: each is compared with the size of the terms it is the difference of
    ok = (abs(det) > uv_eps * (abs(s1 * t2) + abs(s2 * t1))) and (sl > dir_eps * (abs(t2) * l1 + abs(t1) * l2)) \
        and (tl > dir_eps * (abs(s1) * l2 + abs(s2) * l1)) and math.isfinite(det) and math.isfinite(sl) \
        and math.isfinite(tl) and sl > 0.0 and tl > 0.0
    if ok:
        return sx / sl, sy / sl, sz / sl, tx / tl, ty / tl, tz / tl, sign, True, area2
    return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, sign, False, area2


@numba.njit(cache=True, nogil=True)
def coincident(p, faces, out):
    """out[f] = True when two corners of triangle f have equal positions (MikkTSpace drops those; NaN is
    never equal)."""
    for f in range(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        ab = p[a, 0] == p[b, 0] and p[a, 1] == p[b, 1] and p[a, 2] == p[b, 2]
        ac = p[a, 0] == p[c, 0] and p[a, 1] == p[c, 1] and p[a, 2] == p[c, 2]
        bc = p[b, 0] == p[c, 0] and p[b, 1] == p[c, 1] and p[b, 2] == p[c, 2]
        out[f] = ab or ac or bc


@numba.njit(cache=True, nogil=True)
def triangle_terms(p, uv, faces, uv_eps, dir_eps, os_out, ot_out, sign_out, ok_out, area_out):
    """Per triangle (F, 3 faces): unit dP/du (os_out) and dP/dv (ot_out) times the UV-area sign, the sign,
    whether it is usable, and twice its 3D area. p (N, 3); uv (N, 2) v up."""
    for f in range(faces.shape[0]):
        sx, sy, sz, tx, ty, tz, sign, ok, area2 = _triangle(p, uv, faces[f, 0], faces[f, 1], faces[f, 2], uv_eps,
                                                            dir_eps)
        os_out[f, 0] = sx
        os_out[f, 1] = sy
        os_out[f, 2] = sz
        ot_out[f, 0] = tx
        ot_out[f, 1] = ty
        ot_out[f, 2] = tz
        sign_out[f] = sign
        ok_out[f] = ok
        area_out[f] = area2


@numba.njit(cache=True, nogil=True)
def corner_terms(p, uv, faces, nrm, use_angle, uv_eps, dir_eps, t_out, w_out, s_out, ok_out, valid_out):
    """Per corner: unit Gram-Schmidt tangent (eq. 17), weight, UV-area sign, validity (for check_tangents).

    p (N, 3) re-centred positions; uv (N, 2) v up; faces (F, 3); nrm (N, 3) unit.
    use_angle: weight = corner angle in the vertex's tangent plane, else the
    triangle's 3D area. Unusable faces (same rule as :func:`triangle_terms`)
    give ok = False, weight 0, sign +1.
    """
    for f in range(faces.shape[0]):
        sx, sy, sz, _, _, _, sign, valid, area2 = _triangle(p, uv, faces[f, 0], faces[f, 1], faces[f, 2], uv_eps,
                                                            dir_eps)
        valid_out[f] = valid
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
            gx, gy, gz, gl = project(nrm, v, sx, sy, sz)
            ok = gl > 1e-12
            if not ok:
                gx = 0.0
                gy = 0.0
                gz = 0.0
            w = corner_angle(p, nrm, v, faces[f, (k + 1) % 3], faces[f, (k + 2) % 3]) if use_angle \
                else 0.5 * area2
            if not (ok and math.isfinite(w)):
                w = 0.0
            t_out[c, 0] = gx
            t_out[c, 1] = gy
            t_out[c, 2] = gz
            w_out[c] = w
            s_out[c] = sign
            ok_out[c] = ok


@numba.njit(cache=True, nogil=True, inline="always")
def project(nrm, v, x, y, z):
    """(x, y, z) minus its component along the unit normal nrm[v] (nrm (N, 3)), normalised when non-zero:
    (gx, gy, gz, length before normalising). A zero result stays zero."""
    gx, gy, gz = reject(nrm[v, 0], nrm[v, 1], nrm[v, 2], x, y, z)
    gl = math.sqrt(gx * gx + gy * gy + gz * gz)
    if gl > 0.0:
        return gx / gl, gy / gl, gz / gl, gl
    return gx, gy, gz, gl


@numba.njit(cache=True, nogil=True, inline="always")
def corner_angle(p, nrm, v, va, vb):
    """The angle at vertex v between its edges to va and vb, both projected on v's tangent plane (radians;
    pi/2 when an edge vanishes, as MikkTSpace's dot with a zero vector gives)."""
    ax, ay, az, bx, by, bz = edges(p, v, va, vb)
    ax, ay, az = reject(nrm[v, 0], nrm[v, 1], nrm[v, 2], ax, ay, az)
    bx, by, bz = reject(nrm[v, 0], nrm[v, 1], nrm[v, 2], bx, by, bz)
    la = math.sqrt(ax * ax + ay * ay + az * az)
    lb = math.sqrt(bx * bx + by * by + bz * bz)
    cosang = 0.0
    if la > 0.0 and lb > 0.0:
        cosang = (ax * bx + ay * by + az * bz) / (la * lb)
    cosang = min(1.0, max(-1.0, cosang))
    return math.acos(cosang)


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
