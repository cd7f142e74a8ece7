"""Stress: the error that 8-bit versus 16-bit storage adds to normals and to heights, against stated bounds.

Normals. A unit normal stored as b-bit codes c = round(n m/2 + m/2), m = 2^b - 1,
decodes as 2c/m - 1: each component is off by at most 1/m, the vector by at
most sqrt(3)/m, so the decoded (renormalised) normal is within
asin(sqrt(3)/m) of the true one: 0.389 deg at 8 bits, 0.00151 deg at 16 bits.

Heights. A height stored as b-bit codes is off by at most q = 0.5/m per texel.
A kernel with normalised taps (sum |smooth| = 1) turns that into a gradient
error of at most sqrt(2) S W q sum|diff| (S = depth, W = width in texels), and
since n = normalize(-g, 1) moves by no more angle than g moves (the gnomonic
projection only stretches), the normal is within that many radians: for
S W = 3.2 and the central kernel, 0.51 deg at 8 bits and 0.002 deg at 16 bits.
Both bounds are also shown to be nearly reached (so rounding, not truncation,
is what the code does).
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import png
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bumptool.conventions import decode_normals
from bumptool.heightfield import KERNELS, height_to_normal, height_to_normal_codes, kernel_taps

pytestmark = pytest.mark.stress

F32_SLACK_RAD = 2e-6
"""float32 arithmetic in the kernels, on top of the quantisation bounds."""


def normal_bound_rad(bits: int) -> float:
    """Largest angle between a unit normal and its b-bit stored-and-decoded value."""
    return math.asin(math.sqrt(3.0) / ((1 << bits) - 1))


def height_bound_rad(bits: int, *, depth: float, width: int, kernel: str) -> float:
    """Largest angle b-bit storage of the height can add to its normal (see the module docstring)."""
    diff, smooth = kernel_taps(kernel)
    q = 0.5 / ((1 << bits) - 1)
    return math.sqrt(2.0) * abs(depth) * width * q * float(np.abs(diff).sum()) * float(np.abs(smooth).sum())


def angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in radians between unit vectors (..., 3), robust near 0."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return 2.0 * np.arcsin(np.clip(np.linalg.norm(a - b, axis=-1) / 2.0, 0.0, 1.0))


def smooth_field(size: int, fx: int, fy: int, phase: float) -> np.ndarray:
    """A tileable smooth height in [0.1, 0.9] (float32)."""
    u = (np.arange(size) + 0.5) / size
    x, y = np.meshgrid(u, u)
    h = 0.5 + 0.2 * np.sin(2 * np.pi * (fx * x + phase)) + 0.2 * np.cos(2 * np.pi * (fy * y - phase))
    return h.astype(np.float32)


@settings(max_examples=40, deadline=None)
@given(fx=st.integers(1, 6), fy=st.integers(1, 6), phase=st.floats(0, 1),
       depth=st.sampled_from([0.005, 0.05, 0.2, 1.0]), kernel=st.sampled_from(KERNELS),
       bits=st.sampled_from([8, 16]))
def test_normal_storage_error_bound(fx, fy, phase, depth, kernel, bits):
    """Normals stored as 8/16-bit codes decode within asin(sqrt(3)/m) of the float normals."""
    h = smooth_field(48, fx, fy, phase)
    n = height_to_normal(h, depth=depth, kernel=kernel)
    codes = height_to_normal_codes(h, bits=bits, depth=depth, kernel=kernel)
    decoded = decode_normals(codes.astype(np.float64) / ((1 << bits) - 1))
    err = angles(n, decoded)
    assert np.isfinite(err).all()
    assert err.max() <= normal_bound_rad(bits) + F32_SLACK_RAD


def test_normal_storage_bound_is_nearly_reached_through_files():
    """Through real PNG files (decoded by pypng) the worst 8-bit error is 40-100% of the bound and 16-bit is ~257x
    smaller."""
    from bumptool.images import write_image
    from bumptool.textures import make_normal_map

    h = smooth_field(128, 3, 5, 0.17)
    worst = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        write_image(tmp / "h.exr", h, bits=32)
        n = height_to_normal(h, depth=0.3)
        for bits in (8, 16):
            make_normal_map(tmp / "h.exr", tmp / f"n{bits}.png", depth=0.3, bits=bits)
            w, hh, rows, info = png.Reader(filename=str(tmp / f"n{bits}.png")).read()
            assert info["bitdepth"] == bits
            codes = np.array([list(r) for r in rows], dtype=np.float64).reshape(hh, w, 3)
            worst[bits] = angles(n, decode_normals(codes / ((1 << bits) - 1))).max()
    for bits in (8, 16):
        assert worst[bits] <= normal_bound_rad(bits) + F32_SLACK_RAD
    assert worst[8] >= 0.4 * normal_bound_rad(8)
    assert 100 < worst[8] / worst[16] < 600


@settings(max_examples=25, deadline=None)
@given(fx=st.integers(1, 4), fy=st.integers(1, 4), phase=st.floats(0, 1),
       depth=st.sampled_from([0.01, 0.05, 0.2]), kernel=st.sampled_from(KERNELS))
def test_height_storage_error_bound(fx, fy, phase, depth, kernel):
    """Storing the height in 8 or 16 bits (PNG, read back by bumptool) moves normals by at most the stated bound."""
    from bumptool.images import read_height, write_image

    size = 64
    h = smooth_field(size, fx, fy, phase)
    exact = height_to_normal(h, depth=depth, kernel=kernel)
    err = {}
    with tempfile.TemporaryDirectory() as tmp:
        for bits in (8, 16):
            path = Path(tmp) / f"h{bits}.png"
            write_image(path, h, bits=bits)
            stored, image = read_height(path)
            assert image.bits == bits
            assert np.abs(stored - h).max() <= 0.5 / ((1 << bits) - 1) + 1e-7  # rounding
            err[bits] = angles(exact, height_to_normal(stored, depth=depth, kernel=kernel)).max()
            assert err[bits] <= height_bound_rad(bits, depth=depth, width=size, kernel=kernel) + F32_SLACK_RAD
    assert err[8] > 20 * err[16]  # 16 bits is what removes the error, not luck
