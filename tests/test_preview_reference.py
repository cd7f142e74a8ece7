"""The exact ray/bilinear-heightfield intersection against an independent dense-march + bisection solver."""

from __future__ import annotations

import numpy as np
import pytest
from preview_helpers import slow_bilinear, smooth_depth, unit

from bumptool.preview.reference import reference_hit
from bumptool.preview.render import trace_rays


def _march_bisect(depth, tu, tv, ou, ov, steps=4000):
    """First root of D(t - k*o) - k on k in [0, 1] by dense marching then 60 bisections (numpy).

    Returns (k, well_conditioned): well conditioned means the slope at the root is
    steep and no earlier grid sample comes close to the surface.
    """
    k = np.linspace(0.0, 1.0, steps + 1)
    f = slow_bilinear(depth, tu - k * ou, tv - k * ov) - k
    below = np.nonzero(f <= 0.0)[0]
    i = int(below[0])
    if i == 0:
        return 0.0, False
    a, b = k[i - 1], k[i]
    for _ in range(60):
        m = 0.5 * (a + b)
        fm = slow_bilinear(depth, tu - m * ou, tv - m * ov) - m
        if fm > 0.0:
            a = m
        else:
            b = m
    root = 0.5 * (a + b)
    h = 1e-4
    slope = (slow_bilinear(depth, tu - (root + h) * ou, tv - (root + h) * ov) - (root + h)
             - (slow_bilinear(depth, tu - (root - h) * ou, tv - (root - h) * ov) - (root - h))) / (2 * h)
    early = k < root - 0.02
    clear = bool(f[early].min() > 2e-3) if early.any() else True
    return root, bool(abs(slope) > 0.2 and clear)


@pytest.mark.parametrize("shape", [(64, 64), (32, 64), (48, 40)])
def test_reference_agrees_with_march_and_bisection(shape, rng):
    """On random well-conditioned rays the closed-form cell walk and a dense march + bisection find the same hit."""
    h, w = shape
    depth = smooth_depth(w, h)
    scale = 0.08
    n = 150
    theta = rng.uniform(0.0, 75.0, n)
    phi = rng.uniform(0.0, 360.0, n)
    view = unit(np.stack([np.sin(np.radians(theta)) * np.cos(np.radians(phi)),
                          np.sin(np.radians(theta)) * np.sin(np.radians(phi)), np.cos(np.radians(theta))], -1))
    uv = rng.uniform(0.0, 1.0, (n, 2))
    checked = 0
    for (tu, tv), (vx, vy, vz) in zip(uv, view, strict=True):
        ou, ov = scale * vx / vz, scale * vy / vz * (w / h)
        k_ref, good = _march_bisect(depth, tu, tv, ou, ov)
        if not good:
            continue
        u, v, k, cells = reference_hit(depth, tu, tv, -scale * w * vx / vz, scale * w * vy / vz)
        assert k == pytest.approx(k_ref, abs=1e-9)
        err = np.hypot((u - (tu - k_ref * ou)) * w, (v - (tv - k_ref * ov)) * h)
        assert err < 1e-6
        assert cells >= 1
        checked += 1
    assert checked > n // 2  # most random rays are well conditioned on this field


def test_reference_head_on_hits_below_the_entry(rng):
    """Looking straight down, the ray hits where it enters, at k = D(t) (the bilinear depth there)."""
    depth = smooth_depth(32, 32)
    uv = rng.uniform(0.0, 1.0, (50, 2))
    r = trace_rays("reference", depth, uv, np.tile([0.0, 0.0, 1.0], (50, 1)), scale=0.05)
    assert np.allclose(r.uv[0], uv, atol=1e-12)
    assert np.all(r.fetches[0] == 3)  # one cell + normal + diffuse


def test_reference_finds_grazing_hit_a_coarse_march_misses():
    """A one-texel spike at grazing incidence is hit by the exact walk; a 12-step march (the seed's layer counts)
    steps over it."""
    w = 64
    depth = np.ones((w, w), np.float32)
    depth[32, 20] = 0.0  # a spike one texel wide
    tu, tv = (40 + 0.5) / w, 1.0 - (32 + 0.5) / w  # same row, to the right of the spike
    view = unit([0.995, 0.0, 0.0998])  # ~84 degrees, looking from +u: the ray walks toward -u
    scale = 0.05
    u, v, k, _ = reference_hit(depth, tu, tv, -scale * w * view[0] / view[2], 0.0)
    assert 19.0 / w < u < 21.5 / w  # stopped at the spike
    ks = np.linspace(0, 1, 13)
    ou = scale * view[0] / view[2]
    f = slow_bilinear(depth, tu - ks * ou, np.full_like(ks, tv)) - ks
    first = np.nonzero(f <= 0)[0][0]
    assert abs(tu - ks[first] * ou - u) * w > 4  # the coarse march lands many texels away
