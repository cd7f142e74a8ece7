"""The one texture sampler every preview technique and the exact reference share.

Bilinear, wrap (repeat) addressing, level 0 only, texel centres at
``(i + 0.5) / W``: the bilinear surface a GPU samples with ``GL_REPEAT`` and
``GL_LINEAR`` and no mipmaps. Coordinates follow docs/conventions.md: v grows
up the image, so row ``r`` (row 0 at the top) has centre ``v = 1 - (r + 0.5)/H``.

Texel space, used by the reference walker, is ``c = u*W - 0.5`` (columns) and
``r = (1 - v)*H - 0.5`` (rows): integer ``(c, r)`` are texel centres, and the
cell ``[c0, c0+1] x [r0, r0+1]`` is one bilinear patch.

These are numba ``njit`` functions meant to be called from compiled kernels;
they also run (slowly) from Python, which the tests use.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def wrap_index(i, n):
    """``i mod n`` for any integer ``i`` (negative too), in [0, n)."""
    j = i % n
    return j + n if j < 0 else j


@njit(cache=True, inline="always")
def to_texel(u, v, width, height):
    """UV (v up) -> texel-space (c, r) floats; integer values are texel centres."""
    return u * width - 0.5, (1.0 - v) * height - 0.5


@njit(cache=True, inline="always")
def from_texel(c, r, width, height):
    """Texel-space (c, r) -> UV (v up); the inverse of :func:`to_texel`."""
    return (c + 0.5) / width, 1.0 - (r + 0.5) / height


@njit(cache=True, inline="always")
def cell_corners(ix, iy, width, height):
    """The wrapped columns and rows ``(c0, c1, r0, r1)`` of the bilinear cell whose top-left texel is the integer
    ``(ix, iy)`` (any sign): c1 = c0 + 1 and r1 = r0 + 1, wrapped."""
    c0 = wrap_index(ix, width)
    r0 = wrap_index(iy, height)
    c1 = c0 + 1 if c0 + 1 < width else 0
    r1 = r0 + 1 if r0 + 1 < height else 0
    return c0, c1, r0, r1


@njit(cache=True, inline="always")
def texel_cell(c, r, width, height):
    """The bilinear cell under texel-space ``(c, r)``: ``(c0, c1, r0, r1, fx, fy)``, its wrapped columns and rows
    (:func:`cell_corners` of ``floor(c), floor(r)``) and the fractions ``c - floor(c)``, ``r - floor(r)`` in [0, 1)."""
    c0f = math.floor(c)
    r0f = math.floor(r)
    c0, c1, r0, r1 = cell_corners(int(c0f), int(r0f), width, height)
    return c0, c1, r0, r1, c - c0f, r - r0f


@njit(cache=True, inline="always")
def texel_bilinear(tex, c, r):
    """Bilinear value of 2-D ``tex`` (H, W) at texel-space ``(c, r)``, wrap addressing."""
    h, w = tex.shape
    c0, c1, r0, r1, fx, fy = texel_cell(c, r, w, h)
    a = np.float64(tex[r0, c0])  # float64 arithmetic whatever the texture dtype
    b = np.float64(tex[r0, c1])
    cc = np.float64(tex[r1, c0])
    d = np.float64(tex[r1, c1])
    top = a + (b - a) * fx
    bottom = cc + (d - cc) * fx
    return top + (bottom - top) * fy


@njit(cache=True, inline="always")
def sample(tex, u, v):
    """Bilinear, wrapped, level-0 value of 2-D ``tex`` (H, W) at UV ``(u, v)`` (v up)."""
    h, w = tex.shape
    c, r = to_texel(u, v, w, h)
    return texel_bilinear(tex, c, r)


@njit(cache=True, inline="always")
def sample3(tex, u, v):
    """Bilinear, wrapped, level-0 value of (H, W, C>=3) ``tex`` at ``(u, v)``: channels 0..2."""
    h, w = tex.shape[0], tex.shape[1]
    c, r = to_texel(u, v, w, h)
    c0, c1, r0, r1, fx, fy = texel_cell(c, r, w, h)
    w00 = (1.0 - fx) * (1.0 - fy)
    w10 = fx * (1.0 - fy)
    w01 = (1.0 - fx) * fy
    w11 = fx * fy
    t00 = tex[r0, c0]
    t10 = tex[r0, c1]
    t01 = tex[r1, c0]
    t11 = tex[r1, c1]
    x = w00 * np.float64(t00[0]) + w10 * np.float64(t10[0]) + w01 * np.float64(t01[0]) + w11 * np.float64(t11[0])
    y = w00 * np.float64(t00[1]) + w10 * np.float64(t10[1]) + w01 * np.float64(t01[1]) + w11 * np.float64(t11[1])
    z = w00 * np.float64(t00[2]) + w10 * np.float64(t10[2]) + w01 * np.float64(t01[2]) + w11 * np.float64(t11[2])
    return x, y, z
