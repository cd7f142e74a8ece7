"""The one shared sampler: bilinear, wrapped, level 0, texel centres at (i + 0.5)/W, v up."""

from __future__ import annotations

import numpy as np
from preview_helpers import slow_bilinear

from bumptool.preview.sampler import from_texel, sample, sample3, to_texel


def test_sample_matches_slow_bilinear_everywhere(rng):
    """The compiled sampler equals a direct numpy bilinear lookup, including far outside [0, 1] (wrap)."""
    tex = rng.random((13, 21)).astype(np.float32)
    uv = rng.uniform(-3.0, 4.0, (500, 2))
    got = np.array([sample(tex, u, v) for u, v in uv])
    assert np.allclose(got, slow_bilinear(tex, uv[:, 0], uv[:, 1]), atol=1e-12)


def test_texel_centres_return_texel_values(rng):
    """At (j + 0.5)/W, 1 - (i + 0.5)/H the sampler returns texel (row i, column j) exactly."""
    tex = rng.random((8, 5)).astype(np.float32)
    for i in range(8):
        for j in range(5):
            assert sample(tex, (j + 0.5) / 5, 1.0 - (i + 0.5) / 8) == float(tex[i, j])


def test_sample3_matches_per_channel_sampling(rng):
    """The RGB sampler is the scalar sampler applied to each channel."""
    tex = rng.random((9, 7, 3)).astype(np.float32)
    for u, v in rng.uniform(-1, 2, (50, 2)):
        rgb = sample3(tex, u, v)
        for c in range(3):
            assert abs(rgb[c] - sample(np.ascontiguousarray(tex[..., c]), u, v)) < 1e-12


def test_texel_space_round_trip(rng):
    """to_texel and from_texel invert each other; row 0 (top) is v close to 1."""
    for u, v in rng.uniform(0, 1, (20, 2)):
        c, r = to_texel(u, v, 64, 32)
        assert np.allclose(from_texel(c, r, 64, 32), (u, v))
    assert to_texel(0.5 / 64, 1.0 - 0.5 / 32, 64, 32) == (0.0, 0.0)
