"""bumptool.inspection: convention from the curl, unit length, tiling, agreement with a height."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from bumptool.conventions import decode_normals, encode_normals
from bumptool.heightfield import height_to_normal
from bumptool.inspection import (
    angle_degrees,
    compare_with_height,
    describe_pixels,
    guess_convention,
    looks_like_normal_map,
    non_unit_share,
    tiling,
    unit_tolerance,
)


def smooth_periodic(n=64, seed=0):
    """A random smooth periodic height (low-frequency Fourier series), in [0, 1]."""
    rng = np.random.default_rng(seed)
    c = (np.arange(n) + 0.5) / n
    u, v = np.meshgrid(c, 1 - c)
    h = np.zeros((n, n))
    for _ in range(12):
        fu, fv = rng.integers(-4, 5, 2)
        h += rng.normal() * np.sin(2 * np.pi * (fu * u + fv * v) + rng.uniform(0, 6.3))
    return (h - h.min()) / (h.max() - h.min())


def quantised(normals, bits, convention="opengl"):
    m = (1 << bits) - 1
    return np.rint(encode_normals(normals, convention=convention) * m) / m


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("bits", [8, 16])
def test_guess_convention_from_curl(seed, bits):
    """Maps from a height are guessed OpenGL; the same maps stored DirectX are guessed DirectX, with a high score."""
    n = height_to_normal(smooth_periodic(seed=seed), depth=0.3)
    gl = guess_convention(decode_normals(quantised(n, bits)))
    dx = guess_convention(decode_normals(quantised(n, bits, "directx")))
    assert gl["convention"] == "opengl" and dx["convention"] == "directx"
    assert gl["score"] > 0.5 and dx["score"] > 0.5


def test_flat_map_convention_unknown():
    """A flat map carries no evidence: 'unknown' with score 0."""
    g = guess_convention(np.broadcast_to([0.0, 0.0, 1.0], (8, 8, 3)).copy())
    assert g["convention"] == "unknown" and g["score"] == 0


def test_non_unit_share():
    """Quantised unit normals count as unit; vectors scaled by 0.8 do not."""
    n = height_to_normal(smooth_periodic(), depth=0.3)
    rgb = quantised(n, 8)
    assert non_unit_share(rgb, tolerance=unit_tolerance(8, False)) == 0.0
    half = rgb.copy()
    half[:32] = encode_normals(n[:32] * 0.8)
    assert non_unit_share(half, tolerance=unit_tolerance(8, False)) == pytest.approx(0.5)


def test_tiling_detects_a_seam():
    """A periodic field tiles; a ramp across the image does not (the seam jump is the whole range)."""
    assert tiling(smooth_periodic())["tiles"]
    ramp = np.tile(np.linspace(0, 1, 64), (64, 1))
    t = tiling(ramp)
    assert not t["tiles"] and t["ratio_u"] > 10 and t["ratio_v"] == 0


def test_compare_with_height():
    """A map agrees with its own height at its depth (~0 deg) and disagrees at another depth."""
    h = smooth_periodic()
    rgb = quantised(height_to_normal(h, depth=0.2), 16)
    same = compare_with_height(rgb, h, depth=0.2)
    other = compare_with_height(rgb, h, depth=0.4)
    assert same["p95_deg"] < 0.01 and other["mean_deg"] > 1.0
    with pytest.raises(ValueError, match="sizes differ"):
        compare_with_height(rgb, h[:10], depth=0.2)


def test_angle_degrees_accurate_near_zero():
    """atan2 angles resolve 1e-6 rad where acos would round to 0."""
    a = np.array([[0.0, 0.0, 1.0]])
    b = np.array([[np.sin(1e-6), 0.0, np.cos(1e-6)]])
    assert angle_degrees(a, b)[0] == pytest.approx(np.degrees(1e-6), rel=1e-6)


def test_describe_and_detect():
    """describe_pixels counts NaN/inf and ignores them in ranges; a height is not a normal map."""
    px = np.zeros((2, 2, 1), np.float32)
    px[0, 0] = np.nan
    px[1, 1] = 2.0
    d = describe_pixels(px)
    assert d["nan"] == 1 and d["inf"] == 0 and d["channel_stats"][0]["max"] == 2.0
    assert not looks_like_normal_map(np.random.default_rng(0).random((8, 8, 3)))
    assert looks_like_normal_map(quantised(height_to_normal(smooth_periodic()), 8))


def test_row_blocks_equal_whole_array():
    """Row-block processing (600 rows > one block) gives the whole-array results: curl, tiling, non-unit share."""
    from bumptool import inspection

    rng = np.random.default_rng(9)
    n = decode_normals(rng.random((600, 40, 3)).astype(np.float32))
    p, q = -n[..., 0] / np.maximum(n[..., 2], 1e-3), -n[..., 1] / np.maximum(n[..., 2], 1e-3)
    dp_dy = (np.roll(p, 1, axis=0) - np.roll(p, -1, axis=0)) / 2
    dq_dx = (np.roll(q, -1, axis=1) - np.roll(q, 1, axis=1)) / 2
    want = (np.mean((dp_dy - dq_dx) ** 2), np.mean((dp_dy + dq_dx) ** 2))
    assert inspection.BLOCK_ROWS < 600
    np.testing.assert_allclose(inspection.curl_energies(n), want, rtol=1e-5)
    x = n.astype(np.float64)
    ru = np.abs(x[:, 0] - x[:, -1]).sum(-1).mean() / np.abs(np.diff(x, axis=1)).sum(-1).mean()
    rv = np.abs(x[0] - x[-1]).sum(-1).mean() / np.abs(np.diff(x, axis=0)).sum(-1).mean()
    t = inspection.tiling(n)
    assert t["ratio_u"] == pytest.approx(ru, abs=2e-3) and t["ratio_v"] == pytest.approx(rv, abs=2e-3)
    rgb = rng.random((600, 40, 3))
    length = np.linalg.norm(rgb * 2 - 1, axis=-1)
    assert inspection.non_unit_share(rgb, tolerance=0.1) == pytest.approx(np.mean(np.abs(length - 1) > 0.1))


def test_inspect_json_of_float_data_with_nan_is_strict_json(cli, tmp_path):
    """`inspect --json` on an EXR holding NaN/inf counts them and stays valid JSON (no NaN tokens)."""
    import json

    from bumptool.images import write_image

    h = np.linspace(0, 1, 64, dtype=np.float32).reshape(8, 8)
    h[2, 3], h[5, 5] = np.nan, np.inf
    write_image(tmp_path / "h.exr", h, bits=32)
    res = cli("inspect", tmp_path / "h.exr", "--json")
    assert res.code == 0
    report = json.loads(res.out, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
    assert report["results"]["nan"] == 1 and report["results"]["inf"] == 1


def test_compare_with_height_ignores_nan_texels():
    """A normal map with a NaN texel compares on its finite texels: finite angles, strict-JSON-safe."""
    h = np.full((16, 16), 0.5, np.float32)
    rgb = encode_normals(height_to_normal(h, depth=0.05)).astype(np.float32)
    rgb[3, 3, 0] = np.nan
    r = compare_with_height(rgb, h, depth=0.05)
    assert all(np.isfinite(r[k]) and r[k] < 0.01 for k in ("mean_deg", "p95_deg", "max_deg")), r


@settings(max_examples=80, deadline=None)
@given(arrays(dtype=st.sampled_from([np.float32, np.float64]), shape=st.tuples(st.integers(1, 5), st.integers(1, 5),
                                                                             st.just(3)),
              elements=st.floats(allow_nan=True, allow_infinity=True, width=32)))
def test_vector_lengths_are_the_bits_of_numpy_norm(v):
    """conventions.vector_lengths (used on whole images) gives exactly np.linalg.norm(v, axis=-1), NaN, inf,
    huge and subnormal components included, in float32 and float64."""
    from bumptool.conventions import vector_lengths

    with np.errstate(over="ignore", invalid="ignore"):
        got, ref = vector_lengths(v), np.linalg.norm(v, axis=-1)
    assert got.dtype == ref.dtype
    np.testing.assert_array_equal(got, ref)
