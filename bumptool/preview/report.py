"""Error statistics against the reference, error heat maps and the labelled contact sheet."""

from __future__ import annotations

import math

import numpy as np

from bumptool.preview.font import GLYPH_H, draw_text, text_mask

HEAT_MAX_TEXELS = 16.0
"""Heat maps run from 0 (black) to HEAT_MAX_TEXELS texels (white) on a log2(1 + e) scale."""
_HEAT_STOPS = np.array([  # position, r, g, b: black, indigo, red, orange, yellow, white
    [0.00, 0.00, 0.00, 0.00],
    [0.15, 0.20, 0.05, 0.45],
    [0.35, 0.70, 0.10, 0.40],
    [0.55, 0.95, 0.40, 0.05],
    [0.80, 1.00, 0.85, 0.20],
    [1.00, 1.00, 1.00, 1.00],
])


def error_texels(uv: np.ndarray, ref_uv: np.ndarray, mask: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W) float64 distance in texels between two UV images; NaN where ``mask`` is False.

    uv, ref_uv : (H, W, 2) UV (v up), not wrapped; width, height : the depth texture's size.
    A NaN in ``uv`` where the mask is set stays NaN (counted by :func:`error_stats`).
    """
    du = (uv[..., 0] - ref_uv[..., 0]) * width
    dv = (uv[..., 1] - ref_uv[..., 1]) * height
    err = np.sqrt(du * du + dv * dv)
    err[~mask] = np.nan
    return err


def error_stats(err: np.ndarray, mask: np.ndarray) -> dict:
    """Mean, p50, p95, p99, max (texels), share over 1 texel and NaN count over the masked pixels."""
    vals = err[mask]
    nan = int(np.count_nonzero(~np.isfinite(vals)))
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return {"pixels": 0, "nan": nan, "mean": None, "p50": None, "p95": None, "p99": None, "max": None,
                "over_1_texel": None}
    p50, p95, p99 = np.percentile(vals, [50, 95, 99])
    return {
        "pixels": int(vals.size + nan),
        "nan": nan,
        "mean": round(float(vals.mean()), 6),
        "p50": round(float(p50), 6),
        "p95": round(float(p95), 6),
        "p99": round(float(p99), 6),
        "max": round(float(vals.max()), 6),
        "over_1_texel": round(float(np.count_nonzero(vals > 1.0) / vals.size), 6),
    }


def heat_map(err: np.ndarray, mask: np.ndarray, *, max_texels: float = HEAT_MAX_TEXELS) -> np.ndarray:
    """(H, W, 4) float32 RGBA heat map of a texel-error image; transparent outside ``mask``.

    Colour is ``log2(1 + e) / log2(1 + max_texels)`` through a black-red-yellow-white
    ramp; NaN pixels are drawn pure cyan so they cannot be mistaken for errors.
    """
    e = np.where(np.isfinite(err), err, 0.0)
    t = np.clip(np.log2(1.0 + e) / math.log2(1.0 + max_texels), 0.0, 1.0)
    out = np.zeros(err.shape + (4,), np.float32)
    for c in range(3):
        out[..., c] = np.interp(t, _HEAT_STOPS[:, 0], _HEAT_STOPS[:, c + 1])
    nan = mask & ~np.isfinite(err)
    out[nan, :3] = (0.0, 1.0, 1.0)
    out[..., 3] = mask
    return out


def downscale(rgba: np.ndarray, factor: int) -> np.ndarray:
    """Box-filter (H, W, 4) RGBA by an integer factor, averaging colour weighted by alpha."""
    if factor <= 1:
        return rgba
    h, w = rgba.shape[0] // factor * factor, rgba.shape[1] // factor * factor
    x = rgba[:h, :w].reshape(h // factor, factor, w // factor, factor, 4).astype(np.float64)
    a = x[..., 3:4]
    alpha = a.mean(axis=(1, 3))
    rgb = (x[..., :3] * a).sum(axis=(1, 3)) / np.maximum(a.sum(axis=(1, 3)), 1e-12)
    return np.concatenate([rgb, alpha], axis=-1).astype(np.float32)


def contact_sheet(tiles: list[tuple[str, str, np.ndarray]], *, columns: int = 4, tile: int = 256,
                  background=(0.13, 0.13, 0.15)) -> np.ndarray:
    """Labelled grid of images: tiles are (title, subtitle, (H, W, 4) RGBA).

    Each image is shrunk by an integer factor to at most ``tile`` pixels wide,
    composited over ``background`` and labelled above with the built-in font.
    Returns (H, W, 4) float32, opaque.
    """
    scale = 2
    label_h = 2 * (GLYPH_H * scale + 4) + 4
    shrunk = []
    for title, sub, img in tiles:
        factor = max(1, math.ceil(img.shape[1] / tile))
        shrunk.append((title, sub, downscale(img, factor)))
    label_w = max(text_mask(text, scale=scale).shape[1] for t in tiles for text in t[:2])
    cell_w = max(max(s[2].shape[1] for s in shrunk) + 8, label_w + 16)  # labels never run into the next cell
    cell_h = max(s[2].shape[0] for s in shrunk) + label_h + 8
    rows = math.ceil(len(shrunk) / columns)
    cols = min(columns, len(shrunk))
    sheet = np.empty((rows * cell_h, cols * cell_w, 4), np.float32)
    sheet[..., :3] = background
    sheet[..., 3] = 1.0
    for k, (title, sub, img) in enumerate(shrunk):
        r0 = (k // columns) * cell_h
        c0 = (k % columns) * cell_w
        draw_text(sheet, title, r0 + 4, c0 + 4, scale=scale)
        draw_text(sheet, sub, r0 + 4 + GLYPH_H * scale + 4, c0 + 4, color=(0.7, 0.75, 0.8, 1.0), scale=scale)
        y = r0 + label_h
        h, w = img.shape[:2]
        a = img[..., 3:4]
        region = sheet[y:y + h, c0 + 4:c0 + 4 + w]
        region[..., :3] = img[..., :3] * a + region[..., :3] * (1.0 - a)
    return sheet
