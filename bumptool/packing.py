"""Packed relief textures: RGB = tangent-space normal, A = depth (or height).

The seed notes' parallax shaders read one RGBA texture whose RGB is the normal
map and whose A is the depth (0 = top, 1 = deepest), section 4.1. Pure array
functions; file handling lives in :mod:`bumptool.textures`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from bumptool.conventions import DEFAULT_DEPTH, META_ALPHA, META_CONVENTION, META_DEPTH, check_alpha_mode
from bumptool.errors import BumptoolError
from bumptool.names import ALPHA_MODES, NORMAL_CONVENTIONS


def relief_settings(metadata: Mapping[str, Any], path: str | os.PathLike, *, depth: float | None = None,
                    alpha: str | None = None, convention: str | None = None,
                    max_depth: float = math.inf,
                    keys: tuple[str, ...] = ("depth", "alpha", "convention")) -> dict[str, Any]:
    """The depth scale S, alpha mode and normal convention to use for a packed or normal texture.

    A value the caller gives (an option) wins and its metadata key is not read.
    Otherwise the file's ``bumptool:depth`` / ``bumptool:alpha`` / ``bumptool:convention``
    (``metadata`` holds them without the prefix, as :class:`bumptool.images.Image` does)
    is used if present, else the defaults (0.05, depth, opengl). A present but unusable
    value is a BumptoolError naming ``path`` and the key, never an option: S must be a
    finite number in (0, ``max_depth``], alpha one of depth/height, the convention
    opengl/directx. Only ``keys`` are resolved. Returns {"depth", "alpha", "convention"
    (those of ``keys``), "source": {key: "option" | "metadata" | "default"}}.
    """
    out: dict[str, Any] = {"source": {}}
    names = {"depth": META_DEPTH, "alpha": META_ALPHA, "convention": META_CONVENTION}
    given = {"depth": depth, "alpha": alpha, "convention": convention}
    defaults = {"depth": DEFAULT_DEPTH, "alpha": "depth", "convention": "opengl"}
    for name, key in names.items():
        if name not in keys:
            continue
        short = key.split(":", 1)[1]
        if given[name] is not None:
            out[name], out["source"][name] = given[name], "option"
            continue
        raw = metadata.get(short)
        if raw is None:
            out[name], out["source"][name] = defaults[name], "default"
            continue
        out[name], out["source"][name] = _metadata_value(name, key, raw, path, max_depth), "metadata"
    return out


def _metadata_value(name: str, key: str, raw: Any, path, max_depth: float):
    text = str(raw).strip()
    if name == "depth":
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and 0.0 < value <= max_depth):
            span = f"(0, {max_depth:g}]" if math.isfinite(max_depth) else "(0, inf)"
            raise BumptoolError(f"metadata {key} is {text!r}: not a depth scale in {span} "
                                "(a fraction of the texture width)", path)
        return value
    allowed = ALPHA_MODES if name == "alpha" else NORMAL_CONVENTIONS
    if text.lower() not in allowed:
        raise BumptoolError(f"metadata {key} is {text!r}, not one of {', '.join(allowed)}", path)
    return text.lower()


def quantize_codes(values: np.ndarray, bits: int) -> np.ndarray:
    """Round [0, 1] floats to ``bits``-bit codes (uint8 / uint16), clipping, round-half-even.

    A code c/(2**b - 1) read from a b-bit file comes back as exactly c, and an
    8-bit code c becomes 257 * c at 16 bits: re-encoding between bit depths is exact
    where it can be.
    """
    if bits not in (8, 16):
        raise ValueError(f"bits must be 8 or 16, got {bits}")
    maxv = (1 << bits) - 1
    x = np.clip(np.asarray(values, dtype=np.float64), 0.0, 1.0) * maxv
    return np.rint(x, out=x).astype(np.uint8 if bits == 8 else np.uint16)


def alpha_from_height(height: np.ndarray, *, alpha: str = "depth") -> np.ndarray:
    """The packed alpha of a height h in [0, 1]: depth D = 1 - h (default) or h itself.

    Returns float64 (H, W), values clipped to [0, 1].
    """
    h = np.clip(np.asarray(height, dtype=np.float64), 0.0, 1.0)
    return 1.0 - h if check_alpha_mode(alpha) == "depth" else h


def pack_rgba(rgb_codes: np.ndarray, alpha_codes: np.ndarray) -> np.ndarray:
    """Stack (H, W, 3) normal codes and (H, W) alpha codes of the same dtype into (H, W, 4).

    Raises ValueError if the shapes or dtypes differ. The RGB codes are copied
    unchanged: the packed RGB equals the normal map bit for bit at every alpha.
    """
    rgb = np.asarray(rgb_codes)
    a = np.asarray(alpha_codes)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"rgb must be (H, W, 3), got {rgb.shape}")
    if a.shape != rgb.shape[:2]:
        raise ValueError(f"alpha {a.shape} does not match rgb {rgb.shape[:2]}")
    if a.dtype != rgb.dtype:
        raise ValueError(f"alpha dtype {a.dtype} differs from rgb dtype {rgb.dtype}")
    out = np.empty(rgb.shape[:2] + (4,), dtype=rgb.dtype)
    out[..., :3] = rgb
    out[..., 3] = a
    return out


def fill_alpha(out: np.ndarray, height: np.ndarray, *, alpha: str = "depth") -> np.ndarray:
    """Write the packed alpha of ``height`` into ``out[..., 3]``, row block by row block.

    out : (H, W, 4) uint8 / uint16 (codes, rounded) or float32 (values in [0, 1]).
    Scratch memory is a few row blocks, not image-sized copies. Returns ``out``.
    """
    check_alpha_mode(alpha)
    for r0 in range(0, out.shape[0], _BLOCK):
        a = alpha_from_height(height[r0:r0 + _BLOCK], alpha=alpha)
        out[r0:r0 + _BLOCK, :, 3] = a if out.dtype.kind == "f" else quantize_codes(a, _bits_of(out))
    return out


def fill_rgb(out: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    """Write encoded RGB values in [0, 1] (H, W, >=3) into ``out[..., :3]``, re-encoded to out's bits.

    Integer ``out``: codes = round(value * (2**bits - 1)), so an 8-bit code c becomes 257 c at
    16 bits and a 16-bit code read back is itself. Float ``out``: copied. Row blocks. Returns ``out``.
    """
    for r0 in range(0, out.shape[0], _BLOCK):
        v = rgb[r0:r0 + _BLOCK, :, :3]
        out[r0:r0 + _BLOCK, :, :3] = v if out.dtype.kind == "f" else quantize_codes(v, _bits_of(out))
    return out


_BLOCK = 256


def _bits_of(out: np.ndarray) -> int:
    return 8 if out.dtype == np.uint8 else 16


def resize_bilinear(image: np.ndarray, shape: tuple[int, int], *, edges: str = "wrap") -> np.ndarray:
    """Resample (H, W) or (H, W, C) to ``shape`` = (H', W') bilinearly between texel centres.

    Texel centres map to texel centres in UV ((j + 0.5) / W); samples outside the
    first/last centre use ``edges`` (wrap, clamp, mirror). Returns float64.
    """
    from bumptool.heightfield import map_index

    img = np.asarray(image, dtype=np.float64)
    h0, w0 = img.shape[:2]
    h1, w1 = shape

    def axis(n0: int, n1: int):
        pos = (np.arange(n1) + 0.5) * (n0 / n1) - 0.5
        lo = np.floor(pos).astype(np.int64)
        t = pos - lo
        return map_index(lo, n0, edges), map_index(lo + 1, n0, edges), t

    r0, r1, tr = axis(h0, h1)
    c0, c1, tc = axis(w0, w1)
    extra = (None,) * (img.ndim - 2)
    tr = tr[(slice(None), None) + extra]
    tc = tc[(None, slice(None)) + extra]
    top = img[r0][:, c0] * (1 - tc) + img[r0][:, c1] * tc
    bottom = img[r1][:, c0] * (1 - tc) + img[r1][:, c1] * tc
    return top * (1 - tr) + bottom * tr
