"""Compiled BC4/BC5 block encoders: endpoint search with least-squares refinement, both BC4 modes.

Private: takes only contiguous arrays and scalars; :mod:`bumptool.gpu.blocks` checks, pads and dispatches.
Imported lazily (numba).

A BC4 block holds two endpoint bytes ``e0, e1`` and sixteen 3-bit indices into a palette (D3D10 functional
spec): ``e0 > e1`` gives 8 values evenly spaced from ``e1`` to ``e0`` (mode 8); ``e0 <= e1`` gives 6 values
evenly spaced from ``e0`` to ``e1`` plus exact 0 and 255 (mode 6). Values here are in code units (0..255,
float); the error model is the exact (unrounded) palette, as the D3D spec defines it.

Per block and channel, each mode is fitted by its own function (:func:`fit_mode8`, :func:`fit_mode6`):
start from the range of the values, assign each texel the nearest palette entry (the palette is evenly
spaced, so that is a rounding, not a search), then :func:`refine`: solve the weighted least-squares endpoints
for those indices, round, re-assign, keep while it improves; then try every endpoint pair within ``radius``
of the best. The effort comes in ``p`` (int64[7]: least-squares passes, search radius, search rounds, BC5
angle rounds, always try mode 6, search only moves of one endpoint, no search below this error), which
:mod:`bumptool.gpu.blocks` sets per quality (``EFFORT``).
The mode with the smaller error is kept; mode 6 is tried where a value lies within 16 codes of 0 or 255
(elsewhere its coarser spacing over the same range does not win) or when ``p[4]`` asks.

BC5 for normals (:func:`encode_bc5_angle_blocks`): for a unit normal n and decoded n' with Z rebuilt,
``|n' - n|^2`` (= the squared angle, for small angles) is, to first order in (dx, dy),
``dx^2 (1 + x^2/z^2) + dy^2 (1 + y^2/z^2) + 2 dx dy x y / z^2`` (z clamped at 0.1). Each channel is first
fitted with its diagonal weight; then, alternately, X is refitted with Y's decoded error fixed (the cross
term moves X's target by ``-c dy / w_x``), and Y with X's, keeping a refit only when the block's total
error falls. Every block is computed independently of the thread count, and without fastmath (sums in a
fixed order, IEEE rounding), so the bytes are the same across runs, threads and machines. (fastmath and
forced inlining were tried: no measurable gain, and fastmath made the bytes depend on how the code was
compiled.)
"""

from __future__ import annotations

import numba
import numpy as np

_CODE8 = np.array([1, 7, 6, 5, 4, 3, 2, 0], dtype=np.uint8)
"""Mode 8: palette position s (0 = e1 .. 7 = e0) -> index code."""
_CODE6 = np.array([0, 2, 3, 4, 5, 1], dtype=np.uint8)
"""Mode 6: palette position s (0 = e0 .. 5 = e1) -> index code; 0 is code 6, 255 is code 7."""
_EDGE6 = 16.0
"""Mode 6 is tried where a value is within this many codes of 0 or 255 (unless ``p[4]`` asks always)."""


@numba.njit(cache=True, nogil=True)
def assign_mode8(t, w, e0, e1, pos):
    """Nearest mode-8 palette position (0..7 from e1 to e0) of each of the 16 targets; return the weighted SSE.

    Needs e0 > e1. ``pos`` (int32[16]) receives the positions.
    """
    step = (e0 - e1) / 7.0
    inv = 1.0 / step
    err = 0.0
    for j in range(16):
        s = min(max(np.floor((t[j] - e1) * inv + 0.5), 0.0), 7.0)
        pos[j] = np.int32(s)
        d = t[j] - (e1 + s * step)
        err += w[j] * d * d
    return err


@numba.njit(cache=True, nogil=True)
def error_mode8(t, w, e0, e1):
    """The weighted SSE of :func:`assign_mode8`, without storing the positions."""
    step = (e0 - e1) / 7.0
    inv = 1.0 / step
    err = 0.0
    for j in range(16):
        s = min(max(np.floor((t[j] - e1) * inv + 0.5), 0.0), 7.0)
        d = t[j] - (e1 + s * step)
        err += w[j] * d * d
    return err


@numba.njit(cache=True, nogil=True)
def assign_mode6(t, w, e0, e1, pos):
    """Nearest mode-6 palette entry of each target; return the weighted SSE.

    Needs e0 <= e1. ``pos`` receives 0..5 (from e0 to e1), 6 for the exact 0 and 7 for the exact 255.
    """
    span = e1 - e0
    inv = 5.0 / span if span > 0.0 else 0.0
    step = span / 5.0
    err = 0.0
    for j in range(16):
        s = min(max(np.floor((t[j] - e0) * inv + 0.5), 0.0), 5.0)
        d = t[j] - (e0 + s * step)
        d2 = d * d
        best = np.int32(s)
        lo2 = t[j] * t[j]
        if lo2 < d2:
            d2 = lo2
            best = 6
        hi = 255.0 - t[j]
        if hi * hi < d2:
            d2 = hi * hi
            best = 7
        pos[j] = best
        err += w[j] * d2
    return err


@numba.njit(cache=True, nogil=True)
def error_mode6(t, w, e0, e1):
    """The weighted SSE of :func:`assign_mode6`, without storing the positions."""
    span = e1 - e0
    inv = 5.0 / span if span > 0.0 else 0.0
    step = span / 5.0
    err = 0.0
    for j in range(16):
        s = min(max(np.floor((t[j] - e0) * inv + 0.5), 0.0), 5.0)
        d = t[j] - (e0 + s * step)
        hi = 255.0 - t[j]
        err += w[j] * min(d * d, min(t[j] * t[j], hi * hi))
    return err


@numba.njit(cache=True, nogil=True)
def _copy16(dst, src):
    """dst[j] = src[j] for the 16 texels of a block (an explicit loop: slice assignment makes numba compile
    its general setitem, about a second of the first run)."""
    for j in range(16):
        dst[j] = src[j]


@numba.njit(cache=True, nogil=True)
def _least_squares(t, w, pos, n_steps):
    """Weighted least-squares endpoints (lo, hi) for texels at palette fractions pos/n_steps (pos <= n_steps).

    Texels with pos > n_steps (mode 6's exact 0 and 255) do not take part. Returns (ok, lo, hi), ok False
    when the system is singular (all texels at one fraction).
    """
    a = 0.0
    b = 0.0
    c = 0.0
    r0 = 0.0
    r1 = 0.0
    for j in range(16):
        if pos[j] > n_steps:
            continue
        f = pos[j] / n_steps
        g = 1.0 - f
        a += w[j] * g * g
        b += w[j] * f * g
        c += w[j] * f * f
        r0 += w[j] * g * t[j]
        r1 += w[j] * f * t[j]
    det = a * c - b * b
    if det <= 1e-9 * (a * c + 1e-30):
        return False, 0.0, 0.0
    lo = (r0 * c - r1 * b) / det
    hi = (r1 * a - r0 * b) / det
    return True, lo, hi


@numba.njit(cache=True, nogil=True)
def _clamp_code(x):
    x = np.floor(x + 0.5)
    if x < 0.0:
        return 0.0
    if x > 255.0:
        return 255.0
    return x


@numba.njit(cache=True, nogil=True)
def _assign(t, w, e0, e1, mode, pos):
    """assign_mode8 or assign_mode6."""
    if mode == 8:
        return assign_mode8(t, w, e0, e1, pos)
    return assign_mode6(t, w, e0, e1, pos)


@numba.njit(cache=True, nogil=True)
def _valid(c0, c1, mode):
    """True if (c0, c1) are codes of the given mode (8: c0 > c1; 6: c0 <= c1)."""
    if c0 < 0.0 or c1 < 0.0 or c0 > 255.0 or c1 > 255.0:
        return False
    return c0 > c1 if mode == 8 else c0 <= c1


@numba.njit(cache=True, nogil=True)
def refine(t, w, mode, e0, e1, best, p, pos, best_pos):
    """Improve a fitted block of one mode: least-squares passes, then the endpoint-pair search.

    ``p`` = (passes, radius, search rounds, -, -, cross, skip): up to ``passes`` least-squares re-fits (each
    kept only if it lowers the error), then, unless the error is already at most ``skip`` (codes^2, summed
    over the block), the pairs within ``radius`` of the best (all of the square, or with ``cross`` only those
    that move one endpoint), for up to ``search rounds`` rounds while it improves.
    ``best_pos`` holds the positions of (e0, e1) on entry and of the result on return. Returns (err, e0, e1).
    """
    steps = 7 if mode == 8 else 5
    for _ in range(p[0]):
        ok, lo, hi = _least_squares(t, w, best_pos, steps)
        if not ok:
            break
        if mode == 8:
            c0 = _clamp_code(hi)
            c1 = _clamp_code(lo)
        else:
            c0 = _clamp_code(lo)
            c1 = _clamp_code(hi)
        if not _valid(c0, c1, mode) or (c0 == e0 and c1 == e1):
            break
        err = _assign(t, w, c0, c1, mode, pos)
        if err >= best:
            break
        best = err
        e0 = c0
        e1 = c1
        _copy16(best_pos, pos)
    radius = p[1] if best > p[6] else 0
    moved = False
    rounds = 0
    while radius > 0:
        improved = False
        b0 = e0
        b1 = e1
        for d0 in range(-radius, radius + 1):
            for d1 in range(-radius, radius + 1):
                if (d0 == 0 and d1 == 0) or (p[5] != 0 and d0 != 0 and d1 != 0):
                    continue
                c0 = b0 + d0
                c1 = b1 + d1
                if not _valid(c0, c1, mode):
                    continue
                err = error_mode8(t, w, c0, c1) if mode == 8 else error_mode6(t, w, c0, c1)
                if err < best:
                    best = err
                    e0 = c0
                    e1 = c1
                    improved = True
        moved = moved or improved
        rounds += 1
        if not improved or rounds >= p[2]:
            break
    if moved:
        best = _assign(t, w, e0, e1, mode, best_pos)
    return best, e0, e1


@numba.njit(cache=True, nogil=True)
def fit_mode8(t, w, p, pos, best_pos):
    """Best mode-8 endpoints (e0 > e1) of 16 targets ``t`` (codes, float64) with weights ``w``.

    Starts from the values' range, then :func:`refine`. Returns (err, e0, e1); ``best_pos`` receives the
    positions (0..7 from e1 to e0).
    """
    lo = t[0]
    hi = t[0]
    for j in range(1, 16):
        lo = min(lo, t[j])
        hi = max(hi, t[j])
    e1 = _clamp_code(np.floor(lo))
    e0 = _clamp_code(np.ceil(hi))
    if e0 <= e1:
        if e0 < 255.0:
            e0 = e1 + 1.0
        else:
            e1 = e0 - 1.0
    best = assign_mode8(t, w, e0, e1, best_pos)
    return refine(t, w, np.int64(8), e0, e1, best, p, pos, best_pos)  # not a literal: one compile


@numba.njit(cache=True, nogil=True)
def fit_mode6(t, w, p, pos, best_pos):
    """Best mode-6 endpoints (e0 <= e1) of 16 targets; returns (err, e0, e1), positions in ``best_pos``.

    Start ranges: the range of the values in [c, 255 - c] for c = 2 and 32 (the others left to the exact 0
    and 255), each tightened twice to the range of the texels that chose an interpolated entry; the best
    start is then refined (:func:`refine`).
    """
    best = np.inf
    e0 = 0.0
    e1 = 0.0
    for cut in (2.0, 32.0):
        lo = 256.0
        hi = -1.0
        for j in range(16):
            if cut <= t[j] <= 255.0 - cut:
                lo = min(lo, t[j])
                hi = max(hi, t[j])
        if hi < lo:
            lo = 0.0
            hi = 0.0
        for _ in range(3):
            c0 = _clamp_code(np.floor(lo))
            c1 = _clamp_code(np.ceil(hi))
            err = assign_mode6(t, w, c0, c1, pos)
            if err < best:
                best = err
                e0 = c0
                e1 = c1
                _copy16(best_pos, pos)
            lo = 256.0
            hi = -1.0
            for j in range(16):
                if pos[j] <= 5:
                    lo = min(lo, t[j])
                    hi = max(hi, t[j])
            if hi < lo:
                break
    return refine(t, w, np.int64(6), e0, e1, best, p, pos, best_pos)


@numba.njit(cache=True, nogil=True)
def fit_block(t, w, p, scratch, pos8, pos6):
    """Best BC4 block of 16 targets over both modes: returns (err, e0, e1, mode) with mode 8 or 6.

    Mode 6 is tried when ``p[4]`` is set or a value lies within 16 codes of 0 or 255. ``pos8`` / ``pos6``
    receive each mode's positions; ``scratch`` is int32[16] work space.
    """
    err8, a0, a1 = fit_mode8(t, w, p, scratch, pos8)
    try6 = p[4] != 0
    if not try6:
        for j in range(16):
            if t[j] < _EDGE6 or t[j] > 255.0 - _EDGE6:
                try6 = True
                break
    if try6:
        err6, b0, b1 = fit_mode6(t, w, p, scratch, pos6)
        if err6 < err8:
            return err6, b0, b1, 6
    return err8, a0, a1, 8


@numba.njit(cache=True, nogil=True)
def decoded_value(e0, e1, mode, p):
    """The palette value (codes, float) at position ``p`` of a mode-8 or mode-6 block."""
    if mode == 8:
        return e1 + p * (e0 - e1) / 7.0
    if p == 6:
        return 0.0
    if p == 7:
        return 255.0
    return e0 + p * (e1 - e0) / 5.0


@numba.njit(cache=True, nogil=True)
def _write_block(out, at, e0, e1, mode, pos8, pos6):
    """Write one BC4 block (8 bytes) at ``out[at:]``: endpoints, then 16 3-bit index codes, LSB first."""
    out[at] = np.uint8(e0)
    out[at + 1] = np.uint8(e1)
    bits = np.uint64(0)
    for j in range(16):
        if mode == 8:
            code = _CODE8[pos8[j]]
        elif pos6[j] >= 6:
            code = np.uint8(pos6[j])
        else:
            code = _CODE6[pos6[j]]
        bits |= np.uint64(code) << np.uint64(3 * j)
    for k in range(6):
        out[at + 2 + k] = np.uint8((bits >> np.uint64(8 * k)) & np.uint64(0xFF))


@numba.njit(cache=True, nogil=True)
def encode_bc4_rows(v, p, out, r0, r1):
    """BC4 blocks of block rows ``[r0, r1)`` of ``v`` (H, W) float32 in [0, 1], H and W multiples of 4, into
    ``out`` uint8[(H/4)*(W/4)*8] (block (r, c) at byte (r*(W/4)+c)*8). A nogil row kernel
    (:func:`bumptool.row_bands.run_bands` runs the bands on threads).

    Each block is fitted on its own with unit weights; BC5 for two-channel data that is not a normal is two of
    these, one per channel (:func:`bumptool.gpu.blocks.encode_bc5`, ``metric="channel"``).
    """
    bx = v.shape[1] // 4
    t = np.empty(16)
    w = np.ones(16)
    scratch = np.empty(16, dtype=np.int32)
    pos8 = np.empty(16, dtype=np.int32)
    pos6 = np.empty(16, dtype=np.int32)
    for r in range(r0, r1):
        for c in range(bx):
            for j in range(16):
                t[j] = v[4 * r + j // 4, 4 * c + j % 4] * 255.0
            _, e0, e1, mode = fit_block(t, w, p, scratch, pos8, pos6)
            _write_block(out, (r * bx + c) * 8, e0, e1, mode, pos8, pos6)


@numba.njit(cache=True, nogil=True)
def _decode_errors(t, e0, e1, mode, pos8, pos6, d):
    """``d[j]`` = decoded - target of each texel of a fitted channel (codes)."""
    for j in range(16):
        p = pos8[j] if mode == 8 else pos6[j]
        d[j] = decoded_value(e0, e1, mode, p) - t[j]


@numba.njit(cache=True, nogil=True)
def _angle_cost(wx, wy, cxy, dx, dy):
    """The block's first-order squared-angle cost (codes^2) of channel errors dx, dy."""
    s = 0.0
    for j in range(16):
        s += wx[j] * dx[j] * dx[j] + wy[j] * dy[j] * dy[j] + 2.0 * cxy[j] * dx[j] * dy[j]
    return s


@numba.njit(cache=True, nogil=True)
def fit_bc5_angle(x, y, p, st, ip, out, at):
    """Fit one BC5 block of normals' x, y (float64[16] each, in [-1, 1]) for the angle; write 16 bytes at ``at``.

    ``st`` is a float64[10, 16] scratch (tx, ty, wx, wy, cxy, dx, dy, t2, dx2, dy2), ``ip`` an int32[7, 16]
    one (positions). Returns the block's first-order squared-angle cost (codes^2).
    """
    tx, ty, wx, wy, cxy, dx, dy = st[0], st[1], st[2], st[3], st[4], st[5], st[6]
    scratch, px8, px6, py8, py6 = ip[0], ip[1], ip[2], ip[3], ip[4]
    for j in range(16):
        z2 = 1.0 - x[j] * x[j] - y[j] * y[j]
        if z2 < 0.01:
            z2 = 0.01
        wx[j] = 1.0 + x[j] * x[j] / z2
        wy[j] = 1.0 + y[j] * y[j] / z2
        cxy[j] = x[j] * y[j] / z2
        tx[j] = (x[j] * 0.5 + 0.5) * 255.0
        ty[j] = (y[j] * 0.5 + 0.5) * 255.0
    _, x0, x1, xm = fit_block(tx, wx, p, scratch, px8, px6)
    _, y0, y1, ym = fit_block(ty, wy, p, scratch, py8, py6)
    _decode_errors(tx, x0, x1, xm, px8, px6, dx)
    _decode_errors(ty, y0, y1, ym, py8, py6, dy)
    cost = _angle_cost(wx, wy, cxy, dx, dy)
    t2, q8, q6 = st[7], ip[5], ip[6]
    for _ in range(p[3]):
        changed = False
        for s in range(2):  # X given Y's decoded error, then Y given X's
            t, w, d, d_other, d2 = st[s], st[2 + s], st[5 + s], st[6 - s], st[8 + s]
            # minimise w (d + c d_other / w)^2: the target moves to t - c d_other / w
            for j in range(16):
                t2[j] = t[j] - cxy[j] * d_other[j] / w[j]
            _, e0, e1, mode = fit_block(t2, w, p, scratch, q8, q6)
            _decode_errors(t, e0, e1, mode, q8, q6, d2)
            c2 = _angle_cost(wx, wy, cxy, d2, dy) if s == 0 else _angle_cost(wx, wy, cxy, dx, d2)
            if c2 < cost:
                cost = c2
                if s == 0:
                    x0, x1, xm = e0, e1, mode
                else:
                    y0, y1, ym = e0, e1, mode
                _copy16(ip[1 + 2 * s], q8)
                _copy16(ip[2 + 2 * s], q6)
                _copy16(d, d2)
                changed = True
        if not changed:
            break
    _write_block(out, at, x0, x1, xm, px8, px6)
    _write_block(out, at + 8, y0, y1, ym, py8, py6)
    return cost


@numba.njit(cache=True, nogil=True)
def encode_bc5_angle_rows(x, y, p, out, r0, r1):
    """BC5 blocks of block rows ``[r0, r1)`` of normals' ``x``, ``y`` (H, W) float32 in [-1, 1], H and W
    multiples of 4, fitted for the angle, into ``out`` uint8[(H/4)*(W/4)*16]. A nogil row kernel."""
    bx = x.shape[1] // 4
    st = np.empty((10, 16))
    ip = np.empty((7, 16), dtype=np.int32)
    bxv = np.empty(16)
    byv = np.empty(16)
    for r in range(r0, r1):
        for c in range(bx):
            for j in range(16):
                bxv[j] = x[4 * r + j // 4, 4 * c + j % 4]
                byv[j] = y[4 * r + j // 4, 4 * c + j % 4]
            fit_bc5_angle(bxv, byv, p, st, ip, out, (r * bx + c) * 16)
