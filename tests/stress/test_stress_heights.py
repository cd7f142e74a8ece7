"""Stress: height -> normal on degenerate shapes, extreme values and depths, and an 8192^2 field.

Every property is the documented guarantee of ``bumptool.heightfield``:
unit normals with z > 0, never NaN for finite input, along a one-texel axis
the derivative is 0, and NaN/inf heights are rejected with an error naming
the file at the read path.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from bumptool.errors import BumptoolError
from bumptool.heightfield import EDGE_MODES, KERNELS, height_to_normal, height_to_normal_codes, kernel_taps

pytestmark = pytest.mark.stress

F32_EPS = float(np.finfo(np.float32).eps)
SPECIAL = [float(np.float32(x)) for x in (0.0, 1.0, 0.5, 1e-40, 1.4e-45, np.finfo(np.float32).tiny,
                                          1.0 - F32_EPS / 2)]
"""Heights at exactly 0 and 1, float32 denormals (1e-40, the smallest 1.4e-45), the smallest normal.

Each is the float32 value itself: hypothesis refuses array elements that a float32 cannot hold exactly."""

shapes = st.tuples(st.integers(1, 9), st.integers(1, 9))
depths = st.one_of(
    st.sampled_from([1e-6, 1e-3, 0.05, 1.0, 1e3, -1e-6, -0.05, -1e3]),
    st.floats(-6, 3).map(lambda e: 10.0 ** e),
)


def heights(shape):
    values = st.one_of(st.sampled_from(SPECIAL), st.floats(0.0, 1.0, width=32, allow_subnormal=True))
    return hnp.arrays(np.float32, shape, elements=values)


@st.composite
def height_fields(draw):
    return draw(heights(draw(shapes)))


def _check_unit_up(n: np.ndarray, shape: tuple[int, int]) -> None:
    assert n.shape == shape + (3,) and n.dtype == np.float32
    assert np.isfinite(n).all()
    length = np.linalg.norm(n.astype(np.float64), axis=-1)
    assert np.abs(length - 1.0).max() <= 4 * F32_EPS
    assert (n[..., 2] > 0).all()


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(h=height_fields(), depth=depths, kernel=st.sampled_from(KERNELS), edges=st.sampled_from(EDGE_MODES),
       invert=st.booleans())
def test_normals_unit_with_positive_z(h, depth, kernel, edges, invert):
    """Any finite height (1x1, 1xN, Nx1, 0, 1, denormals), depth 1e-6..1e3: unit normals, z > 0, no NaN."""
    n = height_to_normal(h, depth=depth, kernel=kernel, edges=edges, invert=invert)
    _check_unit_up(n, h.shape)
    if h.shape[1] == 1:  # one texel wide: the derivative along u is defined as 0
        assert (n[..., 0] == 0).all()
    if h.shape[0] == 1:
        assert (n[..., 1] == 0).all()


@settings(max_examples=60, deadline=None)
@given(h=height_fields(), depth=depths, kernel=st.sampled_from(KERNELS), edges=st.sampled_from(EDGE_MODES))
def test_invert_and_negative_depth_mirror_the_relief(h, depth, kernel, edges):
    """invert=True and depth -S both give (-nx, -ny, nz) of the plain normal, to float32 rounding."""
    n = height_to_normal(h, depth=depth, kernel=kernel, edges=edges).astype(np.float64)
    flipped = n * (-1.0, -1.0, 1.0)
    for other in (height_to_normal(h, depth=depth, kernel=kernel, edges=edges, invert=True),
                  height_to_normal(h, depth=-depth, kernel=kernel, edges=edges)):
        assert np.abs(other - flipped).max() <= 8 * F32_EPS


@settings(max_examples=60, deadline=None)
@given(shape=shapes, value=st.sampled_from(SPECIAL), depth=depths, kernel=st.sampled_from(KERNELS),
       edges=st.sampled_from(EDGE_MODES))
def test_constant_height_is_flat(shape, value, depth, kernel, edges):
    """A constant height (0, 1, denormal, ...) gives +Z up to the rounding of its taps: |n.xy| <= 8 eps S W h."""
    h = np.full(shape, value, dtype=np.float32)
    n = height_to_normal(h, depth=depth, kernel=kernel, edges=edges)
    _check_unit_up(n, shape)
    diff, _ = kernel_taps(kernel)
    tol = 8 * F32_EPS * abs(depth) * shape[1] * np.abs(diff).sum() * value + 1e-30
    assert np.abs(n[..., :2]).max() <= tol


@settings(max_examples=60, deadline=None)
@given(h=height_fields(), depth=depths, kernel=st.sampled_from(KERNELS), bits=st.sampled_from([8, 16]),
       convention=st.sampled_from(["opengl", "directx"]))
def test_integer_codes_in_range_and_up(h, depth, kernel, bits, convention):
    """The fused 8/16-bit encoder gives codes in range whose blue half is >= mid-grey (z > 0), matching the float
    path."""
    codes = height_to_normal_codes(h, bits=bits, depth=depth, kernel=kernel, convention=convention)
    m = (1 << bits) - 1
    assert codes.dtype == (np.uint8 if bits == 8 else np.uint16) and codes.shape == h.shape + (3,)
    assert (codes[..., 2] >= m // 2 + 1).all()  # z > 0 encodes above 0.5 (rounding)
    n = height_to_normal(h, depth=depth, kernel=kernel).astype(np.float64)
    if convention == "directx":
        n[..., 1] = -n[..., 1]
    want = n * (m / 2) + m / 2
    # rounding, never truncation: within half a code of the float normal, plus float32 rounding of n
    assert np.abs(codes - want).max() <= 0.5 + 4 * F32_EPS * m / 2


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_heights_rejected_at_read(tmp_path, bad):
    """A float height holding NaN/inf is rejected with one error naming the file; no output is left behind."""
    from bumptool.images import write_image
    from bumptool.textures import make_normal_map, make_packed

    h = np.full((4, 5), 0.5, dtype=np.float32)
    h[2, 3] = bad
    src = tmp_path / "bad.exr"
    write_image(src, h, bits=32)
    for fn, out in ((make_normal_map, tmp_path / "n.png"), (make_packed, tmp_path / "p.png")):
        with pytest.raises(BumptoolError) as err:
            fn(src, out)
        assert err.value.path == str(src) and "NaN/inf" in err.value.message
        assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.exr"]


@pytest.mark.parametrize("depth", [math.nan, math.inf, -math.inf])
def test_nonfinite_depth_rejected(tmp_path, depth):
    """A NaN/inf depth is an error: ValueError from the array API, a usage error naming the file from the file API."""
    from bumptool.errors import UsageError
    from bumptool.images import write_image
    from bumptool.textures import make_normal_map

    h = np.zeros((3, 3), dtype=np.float32)
    with pytest.raises(ValueError, match="finite"):
        height_to_normal(h, depth=depth)
    src = tmp_path / "h.png"
    write_image(src, h, bits=16)
    with pytest.raises(UsageError):
        make_normal_map(src, tmp_path / "n.png", depth=depth)


MEMORY_SCRIPT = textwrap.dedent("""
    import json, resource, sys
    import numpy as np
    from bumptool.heightfield import height_to_normal, height_to_normal_codes

    def rss():  # current resident set, bytes
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * resource.getpagesize()

    n, variant, stencil = int(sys.argv[1]), sys.argv[2], sys.argv[3]
    if stencil == "numba":
        import numba  # noqa: F401  (loaded: the heightfield then uses its kernel at every size)
    else:
        import bumptool.heightfield as hf
        hf.NUMPY_BUDGET_PIXELS = 1 << 40  # numpy's stencil for the warm-up and the measured call
    fn = {"codes16": lambda a: height_to_normal_codes(a, bits=16), "float": height_to_normal}[variant]
    fn(np.random.default_rng(0).random((64, 64), dtype=np.float32))  # load the compiled kernel / numpy's code
    h = np.empty((n, n), dtype=np.float32)
    for i in range(0, n, 512):  # a smooth field, written in slabs (no second image-sized temporary)
        y = np.arange(i, min(i + 512, n), dtype=np.float32)[:, None]
        x = np.arange(n, dtype=np.float32)[None, :]
        h[i:i + 512] = 0.5 + 0.25 * np.sin(x * 0.01) * np.cos(y * 0.013)
    before = rss()
    r = fn(h)
    with open("/proc/self/status") as f:  # VmHWM: this process's own peak (ru_maxrss keeps the forking parent's)
        peak = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmHWM:"))
    finite = bool(np.isfinite(r).all()) if r.dtype.kind == "f" else True
    z_up = bool((r[..., 2] > (0 if r.dtype.kind == "f" else 32767)).all())
    # peak - before bounds the call's own peak from above (exact when the high-water mark rose)
    print(json.dumps({"extra": peak - before, "output": r.nbytes, "finite": finite, "z_up": z_up,
                      "numba_loaded": "numba" in sys.modules, "before": before, "peak": peak}))
""")

MEMORY_SLACK_BYTES = 64 * 2**20
"""Bound on memory beyond the output array: 64 MiB (row buffers, numba threads or numpy's bands)."""


@pytest.mark.parametrize("variant", ["codes16", "float"])
@pytest.mark.parametrize(("stencil", "n"), [("numba", 8192), ("numpy", 4096)])
def test_height_memory_bound(variant, stencil, n):
    """A large float32 height -> normals needs at most the output array + 64 MiB (no image-sized temporaries).

    numba's kernel at 8192^2; numpy's stencil at 4096^2, the largest image its budget takes in a fresh process.
    """
    proc = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT, str(n), variant, stencil],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    r = json.loads(proc.stdout)
    assert r["finite"] and r["z_up"]
    assert r["output"] == n * n * (6 if variant == "codes16" else 12)
    assert r["extra"] <= r["output"] + MEMORY_SLACK_BYTES, json.dumps(r)
