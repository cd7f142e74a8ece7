"""EXR through an independent codec: the OpenEXR library (the format's reference implementation) reads what
bumptool writes, and writes what bumptool reads, as pypng does for PNG."""

from __future__ import annotations

import numpy as np
import OpenEXR
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bumptool.errors import BumptoolError
from bumptool.images import FIXED_DATETIME, read_height, read_image, write_image

NAMES = {1: ("Y",), 2: ("Y", "A"), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}


def exr_channels(path) -> dict[str, np.ndarray]:
    """Channel name -> (H, W) pixels, as the OpenEXR library decodes them."""
    with OpenEXR.File(str(path), separate_channels=True) as f:
        return {name: np.array(ch.pixels) for name, ch in f.channels().items()}


def exr_header(path) -> dict:
    with OpenEXR.File(str(path)) as f:
        return dict(f.header())


def write_exr(path, channels: dict[str, np.ndarray]) -> None:
    """An EXR written by the OpenEXR library alone (scanlines, ZIP)."""
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {k: np.ascontiguousarray(v) for k, v in channels.items()}) as f:
        f.write(str(path))


pixel_arrays = st.tuples(st.integers(1, 9), st.integers(1, 9), st.sampled_from([1, 2, 3, 4]), st.integers(0, 2**32 - 1))


@settings(max_examples=40, deadline=None)
@given(shape=pixel_arrays, bits=st.sampled_from([16, 32]))
def test_written_exr_decodes_to_the_same_values(tmp_path_factory, shape, bits):
    """Any size and channel count, float or half: OpenEXR decodes exactly the values bumptool wrote
    (half: the float16 rounding of them), under the channel names Y[A] / RGB[A], row 0 at the top."""
    h, w, c, seed = shape
    rng = np.random.default_rng(seed)
    px = (rng.standard_normal((h, w, c)) * 4.0).astype(np.float32)
    path = tmp_path_factory.mktemp("exr") / "t.exr"
    assert write_image(path, px, bits=bits) == bits
    got = exr_channels(path)
    assert set(got) == set(NAMES[c])
    want = px.astype(np.float16) if bits == 16 else px
    for i, name in enumerate(NAMES[c]):
        assert got[name].dtype == want.dtype and got[name].shape == (h, w)
        np.testing.assert_array_equal(got[name], want[..., i])


def test_written_exr_header_is_fixed_and_carries_the_metadata(tmp_path):
    """ZIP compression, the fixed date (byte-identical reruns) and bumptool:<key> attributes, as OpenEXR reads them;
    two writes of the same pixels are the same bytes."""
    px = np.linspace(0.0, 1.0, 4 * 6 * 4, dtype=np.float32).reshape(4, 6, 4)
    write_image(tmp_path / "a.exr", px, metadata={"depth": 0.05, "alpha": "depth"})
    header = exr_header(tmp_path / "a.exr")
    assert header["compression"] == OpenEXR.ZIP_COMPRESSION
    assert header["capDate"] == FIXED_DATETIME
    assert header["bumptool:depth"] == "0.05" and header["bumptool:alpha"] == "depth"
    assert header["bumptool:colorspace"] == "raw"
    write_image(tmp_path / "b.exr", px, metadata={"depth": 0.05, "alpha": "depth"})
    assert (tmp_path / "a.exr").read_bytes() == (tmp_path / "b.exr").read_bytes()


@pytest.mark.parametrize("dtype", [np.float32, np.float16])
def test_exr_from_openexr_reads_back(tmp_path, dtype):
    """An EXR that only OpenEXR wrote (float or half, RGBA): bumptool reads the same values, in the same order
    and orientation, and reports its precision."""
    h, w = 5, 8
    ramp = (np.arange(h * w, dtype=np.float64).reshape(h, w) / (h * w)).astype(dtype)
    channels = {"R": ramp, "G": ramp * 2, "B": ramp * 3, "A": 1 - ramp}
    write_exr(tmp_path / "x.exr", channels)
    image = read_image(tmp_path / "x.exr")
    assert image.is_float and image.bits == (16 if dtype == np.float16 else 32)
    assert image.pixels.shape == (h, w, 4) and tuple(image.channel_names) == ("R", "G", "B", "A")
    for i, name in enumerate("RGBA"):
        np.testing.assert_array_equal(image.pixels[..., i], channels[name].astype(np.float32))


def test_single_channel_exr_height_from_openexr(tmp_path):
    """A one-channel (Y) float height written by OpenEXR is the height bumptool reads: no scaling, no clipping."""
    h = np.array([[0.0, 0.25, 1.5], [-0.5, 2.0, 0.125]], dtype=np.float32)
    write_exr(tmp_path / "h.exr", {"Y": h})
    height, image = read_height(tmp_path / "h.exr")
    assert image.nchannels == 1
    np.testing.assert_array_equal(height, h)


def test_nonfinite_exr_from_openexr_is_a_named_error(tmp_path):
    """NaN or inf in an EXR height is one clear error naming the file (and readable when allowed)."""
    h = np.ones((3, 3), dtype=np.float32)
    h[1, 1] = np.nan
    h[0, 2] = np.inf
    write_exr(tmp_path / "bad.exr", {"Y": h})
    with pytest.raises(BumptoolError, match="2 NaN/inf") as e:
        read_image(tmp_path / "bad.exr")
    assert e.value.path == str(tmp_path / "bad.exr")
    assert np.isnan(read_image(tmp_path / "bad.exr", allow_nonfinite=True).pixels[1, 1, 0])


def test_normal_command_exr_in_and_out(cli, tmp_path):
    """`bumptool normal` on a float EXR height from OpenEXR writes a float EXR normal map whose unit normals,
    decoded by OpenEXR, tilt the way the height rises."""
    n = 32
    x = (np.arange(n) + 0.5) / n
    height = np.tile(0.5 * x, (n, 1)).astype(np.float32)  # rises with u, flat along v
    write_exr(tmp_path / "h.exr", {"Y": height})
    r = cli("normal", tmp_path / "h.exr", "-o", tmp_path / "n.exr", "--depth", "0.1", "--edges", "clamp")
    assert r.code == 0, r.err
    ch = exr_channels(tmp_path / "n.exr")
    assert set(ch) == {"R", "G", "B"} and ch["R"].dtype == np.float32
    nrm = np.stack([ch[k] for k in "RGB"], axis=-1) * 2.0 - 1.0
    inner = nrm[1:-1, 1:-1]
    np.testing.assert_allclose(np.linalg.norm(inner, axis=-1), 1.0, atol=1e-5)
    slope = 0.1 * 0.5  # S * dh/du, in UV units
    np.testing.assert_allclose(inner[..., 0], -slope / np.hypot(slope, 1.0), atol=1e-5)
    np.testing.assert_allclose(inner[..., 1], 0.0, atol=1e-6)
