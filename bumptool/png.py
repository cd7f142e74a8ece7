"""PNG encoding: the one PNG encoder of the project (deterministic bytes)."""

from __future__ import annotations

import struct
import zlib

import numpy as np


def encode_png(pixels: np.ndarray, *, bits: int = 8) -> bytes:
    """Encode (H, W) or (H, W, C) floats in [0, 1] (C = 1, 3 or 4) as PNG bytes (deterministic).

    Rounds to the nearest code; ``bits`` is 8 or 16. zlib level 6, no
    ancillary chunks: same pixels, same bytes.
    """
    px = np.asarray(pixels, dtype=np.float64)
    if px.ndim == 2:
        px = px[:, :, None]
    h, w, c = px.shape
    colour_type = {1: 0, 2: 4, 3: 2, 4: 6}[c]
    maxv = (1 << bits) - 1
    codes = np.rint(np.clip(px, 0.0, 1.0) * maxv).astype(">u2" if bits == 16 else np.uint8)
    rows = codes.reshape(h, w * c)
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rows.view(np.uint8).reshape(h, -1)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, bits, colour_type, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
