"""Encode one texture level into the bytes a GPU samples: BC1/BC3/BC7 via etcpak, BC4/BC5 by our own encoder,
raw formats packed directly.

Every function here takes one level as a float array and returns its payload as ``bytes``, laid out as
:func:`bumptool.gpu.formats.level_bytes` says (blocks row by row from the top of the image; a partial edge
block is filled by edge replication). Arrays are ``(H, W)`` or ``(H, W, C)``, row 0 the top row of the image.
Inputs are checked at the boundary: NaN or inf, or a value outside the stated range by more than 1e-6, is a
:class:`~bumptool.errors.BumptoolError`; values within that tolerance are clamped. The result depends only on
the input and the options (not on the thread count): same input, same bytes.

``quality``: ``"fast"`` (range start and one least-squares pass), ``"balanced"`` (the default: then one
round over the 8 neighbouring endpoint pairs), ``"max"`` (more least-squares passes, radius-2 rounds while
they improve, BC4's 6-value mode on every block, and for BC5 normals the cross-term refits). Both BC4 modes
are tried at every level where a block has values within 16 codes of 0 or 1. For BC7, ``quality`` sets
etcpak's (bc7enc's) uber level and partition count.

Design notes. etcpak's BC4/BC5 take min/max endpoints with no refinement: on a 2048^2 normal map its BC5 is
0.565 deg mean angle error (issue 18), worse than texconv's 0.367. Our BC4/BC5 (``_bc_kernels``, numba) search
endpoints, refine them by least squares and try both BC4 modes; for normals BC5 minimises the angle error of
the normal the GPU rebuilds (Z = sqrt(1 - x^2 - y^2)), not the channel error (see :func:`encode_bc5`).
etcpak's decompressors crash in the build this project installs (etcpak 0.9.15, the abi3 fallback module that
Python 3.11 loads: ``decompress_*`` segfaults or raises MemoryError), so tests decode with texture2ddecoder.
"""

from __future__ import annotations

import numpy as np

from bumptool.errors import BumptoolError
from bumptool.gpu.formats import get_format
from bumptool.names import COMPRESS_QUALITIES

QUALITIES = COMPRESS_QUALITIES
"""The ``quality`` settings, fastest first (:data:`bumptool.names.COMPRESS_QUALITIES`)."""

METRICS = ("angle", "channel")
"""What BC5 minimises: the angle of the rebuilt normal (for normal maps) or the squared channel error."""

_TOLERANCE = 1e-6
_BC7_SETTINGS = {"fast": (0, 16), "balanced": (1, 64), "max": (4, 64)}
"""quality -> (bc7enc uber level, max partitions)."""


BAND_BLOCK_ROWS = 4
"""Block rows per band of the row kernels (16 texel rows)."""


def _bc4_blocks(v: np.ndarray, level: np.ndarray) -> np.ndarray:
    """uint8 BC4 blocks of a padded (H, W) float32 plane in [0, 1], the bands on numba's threads."""
    from bumptool.gpu import _bc_kernels
    from bumptool.row_bands import run_bands

    out = np.empty(v.shape[0] // 4 * (v.shape[1] // 4) * 8, np.uint8)
    run_bands(_bc_kernels.encode_bc4_rows, (np.ascontiguousarray(v), level, out), v.shape[0] // 4,
              chunk=BAND_BLOCK_ROWS)
    return out


def encode_bc4(values: np.ndarray, *, quality: str = "balanced") -> bytes:
    """BC4 (one UNORM channel) blocks of ``values``: (H, W) float in [0, 1], any H, W >= 1.

    Returns ``ceil(W/4) * ceil(H/4) * 8`` bytes: per block the two endpoint bytes, then 16 3-bit indices
    (little-endian, texel (0,0) first, rows of the block top to bottom). Both BC4 modes are tried per block
    (8 interpolated values, or 6 plus exact 0 and 1) and the one with the smaller squared error kept.
    """
    _check_quality(quality)
    v = _as_float(values, "bc4 values", ndim=2, lo=0.0, hi=1.0)
    return _bc4_blocks(_pad4(v), _effort(quality)).tobytes()


def encode_bc5(xy: np.ndarray, *, quality: str = "balanced", metric: str = "angle") -> bytes:
    """BC5 (two UNORM channels) blocks of ``xy``: (H, W, 2) float in [-1, 1], any H, W >= 1.

    ``xy`` are the X and Y of unit normals (``x^2 + y^2 <= 1``); they are stored UNORM as ``x*0.5+0.5``
    (red = X, green = Y) and the GPU rebuilds ``Z = sqrt(1 - x^2 - y^2)``. ``metric="angle"`` picks the
    endpoints and indices to minimise the angle between the rebuilt normal and the input's (each texel's
    channel errors weighted by how much they tilt the rebuilt normal, ``1 + x^2/z^2``; at ``quality="max"``
    also the X-Y cross term, by alternate refits);
    ``metric="channel"`` minimises each channel's squared error on its own (for two-channel data that is not
    a normal). Returns ``ceil(W/4) * ceil(H/4) * 16`` bytes: per block a BC4 block of X, then one of Y.
    """
    _check_quality(quality)
    if metric not in METRICS:
        raise ValueError(f"metric {metric!r}: expected one of {', '.join(METRICS)}")
    v = _as_float(xy, "bc5 xy", ndim=3, lo=-1.0, hi=1.0, channels=(2,))
    from bumptool.gpu import _bc_kernels

    padded = _pad4(v)
    level = _effort(quality)
    if metric == "angle":
        from bumptool.row_bands import run_bands

        out = np.empty(padded.shape[0] // 4 * (padded.shape[1] // 4) * 16, np.uint8)
        run_bands(_bc_kernels.encode_bc5_angle_rows, (np.ascontiguousarray(padded[..., 0]),
                                                       np.ascontiguousarray(padded[..., 1]), level, out),
                  padded.shape[0] // 4, chunk=BAND_BLOCK_ROWS)
    else:
        unorm = padded * np.float32(0.5) + np.float32(0.5)
        x, y = (_bc4_blocks(np.ascontiguousarray(unorm[..., k]), level) for k in (0, 1))
        out = np.stack([x.reshape(-1, 8), y.reshape(-1, 8)], axis=1)  # per block: X's BC4 block, then Y's
    return out.tobytes()


def encode_blocks(image: np.ndarray, fmt: str, *, quality: str = "balanced", metric: str | None = None) -> bytes:
    """One level of ``image`` in ``fmt`` (a :data:`~bumptool.gpu.formats.FORMATS` name), as bytes.

    ``image`` is float in [0, 1] (UNORM values; for ``-srgb`` formats the sRGB-encoded values, no colour
    conversion is made here), shaped per format:

    * ``bc4``, ``r8``, ``r16``: (H, W) or (H, W, 1);
    * ``bc5``, ``rg8``: (H, W, 2). For ``bc5`` the channels are ``n*0.5+0.5`` of a unit normal's X and Y and
      ``metric`` (default ``"angle"``) is as in :func:`encode_bc5`; ``"channel"`` for other data;
    * ``bc1``, ``bc3``, ``bc7``, ``rgba8`` (and ``-srgb``): (H, W, 3) or (H, W, 4); a missing alpha is 1.
      ``bc1`` stores opaque colour only: an alpha below 1 is refused (use bc3 or bc7).

    Raw formats round ``v * 255`` (``v * 65535`` for r16, little-endian) to the nearest integer.
    """
    f = get_format(fmt)
    _check_quality(quality)
    base = f.name.removesuffix("-srgb")
    if base == "bc5":
        v = _as_float(image, "bc5 image", ndim=3, lo=0.0, hi=1.0, channels=(2,))
        return encode_bc5(v * 2.0 - 1.0, quality=quality, metric=metric or "angle")
    if metric is not None:
        raise ValueError(f"metric applies to bc5 only, not {f.name}")
    if base in ("bc4", "r8", "r16"):
        v = _as_float(image, f"{f.name} image", ndim=(2, 3), lo=0.0, hi=1.0, channels=(1,))
        v = v.reshape(v.shape[:2])
        if base == "bc4":
            return encode_bc4(v, quality=quality)
        return _unorm(v, 16 if base == "r16" else 8).tobytes()
    if base == "rg8":
        v = _as_float(image, "rg8 image", ndim=3, lo=0.0, hi=1.0, channels=(2,))
        return _unorm(v, 8).tobytes()
    v = _as_float(image, f"{f.name} image", ndim=3, lo=0.0, hi=1.0, channels=(3, 4))
    if v.shape[2] == 3:
        v = np.concatenate([v, np.ones(v.shape[:2] + (1,), np.float32)], axis=2)
    if base == "rgba8":
        return _unorm(v, 8).tobytes()
    if base == "bc1" and np.any(v[..., 3] < 1.0):
        raise BumptoolError(f"{f.name} stores opaque colour only, but the alpha channel is below 1 "
                            "(use bc3 or bc7 for alpha)")
    return _etcpak_encode(base, _unorm(_pad4(v), 8), quality)


EFFORT = {"fast": (1, 0, 0, 0, 0, 0, 0), "balanced": (1, 1, 1, 0, 0, 0, 0), "max": (4, 2, 8, 3, 1, 0, 0)}
"""quality -> the BC4/BC5 kernels' effort: (least-squares passes, endpoint search radius, search rounds, BC5
angle refit rounds, always try BC4's 6-value mode, search only one-endpoint moves, no search below this
error); see ``_bc_kernels``. Measured during development on a 2048^2 fBm normal map (16-bit, one thread,
loaded machine, exact-palette decode): fast 0.45 s CPU, 0.310 deg mean; balanced 0.83 s, 0.260 deg; the
angle refit rounds changed the mean by under 0.001 deg there (its normals are within 40 deg of +Z), so only
``max`` runs them."""


def _effort(quality: str) -> np.ndarray:
    return np.array(EFFORT[quality], dtype=np.int64)


def _etcpak_encode(base: str, rgba8: np.ndarray, quality: str) -> bytes:
    """etcpak's BC1/BC3/BC7 of a padded (H4, W4, 4) uint8 RGBA image (H4, W4 multiples of 4)."""
    import etcpak

    h, w = rgba8.shape[:2]
    data = np.ascontiguousarray(rgba8).tobytes()
    if base == "bc1":
        return etcpak.compress_bc1(data, w, h)
    if base == "bc3":
        return etcpak.compress_bc3(data, w, h)
    params = etcpak.BC7CompressBlockParams()
    params.m_uber_level, params.m_max_partitions = _BC7_SETTINGS[quality]
    return etcpak.compress_bc7(data, w, h, params)


def _check_quality(quality: str) -> None:
    if quality not in QUALITIES:
        raise ValueError(f"quality {quality!r}: expected one of {', '.join(QUALITIES)}")


def _as_float(a, what: str, *, ndim, lo: float, hi: float, channels: tuple[int, ...] = ()) -> np.ndarray:
    """``a`` as float32, shape-checked, refused if not finite or outside [lo, hi] by more than the tolerance."""
    arr = np.asarray(a)
    dims = ndim if isinstance(ndim, tuple) else (ndim,)
    if arr.ndim not in dims or arr.shape[0] < 1 or arr.shape[1] < 1 or (
            arr.ndim == 3 and channels and arr.shape[2] not in channels):
        want = " or ".join("(H, W)" if d == 2 else f"(H, W, {'|'.join(map(str, channels))})" for d in dims)
        raise ValueError(f"{what}: shape {arr.shape}, expected {want} with H, W >= 1")
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise ValueError(f"{what}: dtype {arr.dtype}, expected float")
    arr = arr.astype(np.float32, copy=False)
    low, high = float(arr.min()), float(arr.max())  # NaN propagates through min/max, inf shows in them
    if not (np.isfinite(low) and np.isfinite(high)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise BumptoolError(f"{what}: {bad} value(s) are NaN or infinite")
    if low < lo - _TOLERANCE or high > hi + _TOLERANCE:
        raise BumptoolError(f"{what}: values span [{low:g}, {high:g}], expected [{lo:g}, {hi:g}]")
    return np.clip(arr, lo, hi) if low < lo or high > hi else arr


def _pad4(a: np.ndarray) -> np.ndarray:
    """``a`` padded by edge replication to multiples of 4 in H and W (a contiguous copy when padded)."""
    h, w = a.shape[:2]
    ph, pw = -h % 4, -w % 4
    if ph or pw:
        a = np.pad(a, ((0, ph), (0, pw)) + ((0, 0),) * (a.ndim - 2), mode="edge")
    return np.ascontiguousarray(a)


def _unorm(v: np.ndarray, bits: int) -> np.ndarray:
    """UNORM codes of ``v`` in [0, 1]: floor(v * (2^bits - 1) + 0.5), uint8 or little-endian uint16."""
    scale = (1 << bits) - 1
    codes = np.floor(v.astype(np.float64) * scale + 0.5)
    return codes.astype(np.uint8 if bits == 8 else np.dtype("<u2"))
