"""Analytic test fields and an independent (slow, obviously correct) bilinear sampler for the preview tests."""

from __future__ import annotations

import numpy as np


def texel_grid(width: int, height: int):
    """(H, W) u and v of texel centres, v up (row 0 = top)."""
    u = (np.arange(width) + 0.5) / width
    v = 1.0 - (np.arange(height) + 0.5) / height
    return np.meshgrid(u, v)


def smooth_depth(width: int = 64, height: int = 64) -> np.ndarray:
    """A smooth, periodic depth field in [0.1, 0.9]: low-frequency sines."""
    u, v = texel_grid(width, height)
    d = 0.5 + 0.25 * np.sin(2 * np.pi * u) * np.cos(2 * np.pi * v) + 0.15 * np.sin(2 * np.pi * (u + 2 * v))
    return d.astype(np.float32)


def raised_square_depth(width: int = 64, lo: int = 24, hi: int = 40) -> np.ndarray:
    """Depth 1 everywhere except a raised square (depth 0) over texels [lo, hi)^2."""
    d = np.ones((width, width), np.float32)
    d[lo:hi, lo:hi] = 0.0
    return d


def bump_depth(width: int = 64, sigma: float = 0.08) -> np.ndarray:
    """A single raised Gaussian bump at the centre: depth = 1 - exp(-r^2 / 2 sigma^2)."""
    u, v = texel_grid(width, width)
    r2 = (u - 0.5) ** 2 + (v - 0.5) ** 2
    return (1.0 - np.exp(-r2 / (2 * sigma * sigma))).astype(np.float32)


def slow_bilinear(tex: np.ndarray, u, v) -> np.ndarray:
    """Bilinear, wrapped lookup written directly from the definition (texel centres at (i+0.5)/W, v up)."""
    h, w = tex.shape
    x = np.asarray(u, np.float64) * w - 0.5
    y = (1.0 - np.asarray(v, np.float64)) * h - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = x - x0
    fy = y - y0
    x0 = x0.astype(np.int64)
    y0 = y0.astype(np.int64)
    t = tex.astype(np.float64)

    def at(yy, xx):
        return t[np.mod(yy, h), np.mod(xx, w)]

    return ((1 - fx) * (1 - fy) * at(y0, x0) + fx * (1 - fy) * at(y0, x0 + 1)
            + (1 - fx) * fy * at(y0 + 1, x0) + fx * fy * at(y0 + 1, x0 + 1))


def unit(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def view_at(theta_deg, phi_deg=0.0) -> np.ndarray:
    """Unit tangent-space eye vector at polar angle theta from +Z and azimuth phi from +u."""
    th = np.radians(theta_deg)
    ph = np.radians(phi_deg)
    return np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th) * np.ones_like(ph)], axis=-1)
