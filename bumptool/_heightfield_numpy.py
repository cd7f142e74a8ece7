"""The height -> normal stencil in plain numpy, bit-identical to the numba kernel, for small images.

Private: the same arguments as :func:`bumptool._heightfield_kernel.normal_stencil`.

Why it exists: loading numba and its first cached kernel costs about 0.35 s
of CPU (numba, llvmlite and the scipy.linalg it pulls in), which is most of
``bumptool normal`` on a 512^2 file and of a batch of small files. numpy
runs the stencil at tens of Mpix/s, so below
:data:`bumptool.heightfield.NUMPY_MAX_PIXELS` it finishes before numba
would have loaded.

Why it is bit-identical: every step is the kernel's float32 operation in the
kernel's order (vertical taps a = 0..K-1 into ``s`` and ``d``, the edge pads,
horizontal taps b = 0..K-1 into ``gx`` and ``gy``, then ``-sx * gx``,
``sy * gy``, ``1 / sqrt((nx*nx + ny*ny) + 1)``, the products and the
truncating encode). numba compiles without fast-math, so it neither fuses
nor reorders these, and numpy's float32 ufuncs round each one the same way
(IEEE 754; sqrt is correctly rounded in both). ``tests/test_heightfield.py``
asserts equality of the bytes against the numba kernel.
"""

from __future__ import annotations

import os
import threading

import numpy as np

_BAND_ROWS = 64  # rows per band: the band's buffers stay in cache


def normal_stencil_numpy(h, out, row_taps, col_pad, diff, smooth, sx, sy, maxv, green_sign, *, parallel) -> None:
    """Fill ``out`` as :func:`bumptool._heightfield_kernel.normal_stencil` does (same bytes), in numpy.

    parallel : run bands of rows on up to ``os.cpu_count()`` threads (numpy's ufuncs release the GIL);
        every band writes its own rows, so the bytes do not depend on it.
    Memory: each thread allocates its band buffers once (about 9 x 64 rows x W float32) and reuses them.
    """
    f32 = np.float32
    consts = (f32(sx), f32(sy), f32(maxv), f32(green_sign))
    starts = range(0, h.shape[0], _BAND_ROWS)
    threads = min(os.cpu_count() or 1, len(starts)) if parallel else 1
    args = (h, out, row_taps, col_pad, diff, smooth, consts)
    if threads <= 1:
        _bands(starts, *args)
        return
    errors: list[BaseException] = []

    def work(part):
        try:
            _bands(part, *args)
        except BaseException as e:  # noqa: BLE001 (re-raised in the calling thread)
            errors.append(e)

    workers = [threading.Thread(target=work, args=(starts[t::threads],)) for t in range(threads)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    if errors:
        raise errors[0]


def _bands(starts, h, out, row_taps, col_pad, diff, smooth, consts) -> None:
    """Run the bands beginning at ``starts`` with one set of buffers, reused band after band."""
    height, width = h.shape
    k = diff.shape[0]
    r = k // 2
    f32 = np.float32
    sx, sy, maxv, green_sign = consts
    half = f32(0.5) * maxv
    bias = half + f32(0.5)
    rows = min(_BAND_ROWS, height)
    s = np.empty((rows, width + 2 * r), f32)
    d = np.empty((rows, width + 2 * r), f32)
    v, gx, gy, t, u = (np.empty((rows, width), f32) for _ in range(5))
    codes = np.empty((rows, width), np.int32)
    with np.errstate(all="ignore"):  # NaN/inf heights encode as the kernel's do, without numpy's warnings
        for i0 in starts:
            n = min(height, i0 + _BAND_ROWS) - i0
            bs, bd, bv, bx, by, bt, bu, bc = s[:n], d[:n], v[:n], gx[:n], gy[:n], t[:n], u[:n], codes[:n]
            sc, dc = bs[:, r:r + width], bd[:, r:r + width]
            sc.fill(0)
            dc.fill(0)
            for a in range(k):  # vertical taps: the kernel's s += smooth[a] * h[row], d += diff[a] * h[row]
                src = row_taps[i0:i0 + n, a]
                lo = int(src[0])
                if int(src[-1]) - lo == n - 1 and (np.diff(src) == 1).all():
                    rows_in = h[lo:lo + n]  # consecutive rows (every band but the edge ones): a view
                else:
                    rows_in = bv
                    rows_in[...] = h[src]
                sc += np.multiply(rows_in, smooth[a], out=bt)
                dc += np.multiply(rows_in, diff[a], out=bt)
            for p in range(r):  # left and right pads from the column edge table
                bs[:, p] = bs[:, r + col_pad[p]]
                bd[:, p] = bd[:, r + col_pad[p]]
                bs[:, r + width + p] = bs[:, r + col_pad[r + p]]
                bd[:, r + width + p] = bd[:, r + col_pad[r + p]]
            bx.fill(0)
            by.fill(0)
            for b in range(k):  # horizontal taps
                bx += np.multiply(bs[:, b:b + width], diff[b], out=bt)
                by += np.multiply(bd[:, b:b + width], smooth[b], out=bt)
            np.multiply(bx, -sx, out=bx)  # nx
            np.multiply(by, sy, out=by)  # ny
            np.multiply(bx, bx, out=bt)
            bt += np.multiply(by, by, out=bu)
            bt += f32(1.0)
            np.divide(f32(1.0), np.sqrt(bt, out=bt), out=bt)  # inv
            bx *= bt
            by *= np.multiply(bt, green_sign, out=bu)
            band = out[i0:i0 + n]
            for c, x in enumerate((bx, by, bt)):
                if maxv > 0:  # code = trunc(n * half + bias), as the kernel's int32 conversion
                    np.multiply(x, half, out=bu)
                    bu += bias
                    np.copyto(bc, bu, casting="unsafe")
                    band[:, :, c] = bc
                elif maxv < 0:
                    np.multiply(x, f32(0.5), out=bu)
                    bu += f32(0.5)
                    band[:, :, c] = bu
                else:
                    band[:, :, c] = x
