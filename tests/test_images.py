"""bumptool.images: OIIO reads/writes checked against an independent decoder (pypng) and exact codes."""

from __future__ import annotations

import numpy as np
import png
import pytest

from bumptool.errors import BumptoolError, UsageError
from bumptool.images import output_bits, quantize, read_height, read_image, select_channel, write_image


def pypng_read(path):
    """Decode with pypng (not OIIO): (H, W, C) integer array and the bit depth."""
    w, h, rows, info = png.Reader(filename=str(path)).asDirect()
    arr = np.vstack([np.asarray(r, dtype=np.int64) for r in rows]).reshape(h, w, info["planes"])
    return arr, info["bitdepth"]


@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_png_codes_round_trip_exactly(tmp_path, rng, bits, channels):
    """Integer codes written as PNG are what pypng decodes, and what read_image scales back to."""
    maxv = (1 << bits) - 1
    codes = rng.integers(0, maxv + 1, size=(9, 7, channels)).astype(np.uint8 if bits == 8 else np.uint16)
    path = tmp_path / "x.png"
    assert write_image(path, codes, bits=bits) == bits
    arr, depth = pypng_read(path)
    assert depth == bits
    np.testing.assert_array_equal(arr, codes)
    img = read_image(path)
    assert img.bits == bits and not img.is_float
    np.testing.assert_array_equal(quantize(img.pixels, bits), codes)


def test_alpha_is_unassociated(tmp_path):
    """RGB survives alpha 0 and small alpha in a write/read cycle (no premultiplication), per pypng and OIIO."""
    rgba = np.zeros((1, 4, 4), dtype=np.uint16)
    rgba[0, :, :3] = [[40000, 20000, 65535], [1, 2, 3], [65535, 0, 30000], [12345, 54321, 111]]
    rgba[0, :, 3] = [0, 1, 32768, 65535]
    path = tmp_path / "a.png"
    write_image(path, rgba, bits=16)
    arr, _ = pypng_read(path)
    np.testing.assert_array_equal(arr, rgba)
    np.testing.assert_array_equal(quantize(read_image(path).pixels, 16), rgba)


def test_float_formats_round_trip(tmp_path, rng):
    """EXR and TIFF float keep float32 values exactly; EXR half keeps them to half precision."""
    px = rng.random((5, 6, 3)).astype(np.float32) * 4 - 1
    for name, bits, tol in (("f.exr", 32, 0), ("f.tif", 32, 0), ("h.exr", 16, 1e-3)):
        write_image(tmp_path / name, px, bits=bits)
        img = read_image(tmp_path / name)
        assert img.is_float and img.bits == bits
        np.testing.assert_allclose(img.pixels, px, atol=tol * 4, rtol=tol)


def test_rounding_not_truncation():
    """quantize rounds: 0.5/255 -> 1 code at 8 bits (truncation would give 0), and clips out of range."""
    assert quantize(np.array([0.51 / 255, 1.49 / 255, -0.2, 1.7]), 8).tolist() == [1, 1, 0, 255]


def test_metadata_round_trip(tmp_path):
    """bumptool:* metadata survives PNG, TIFF and EXR."""
    for name in ("m.png", "m.tif", "m.exr"):
        write_image(tmp_path / name, np.full((2, 2, 3), 0.5, np.float32), metadata={"depth": "0.07", "alpha": "height"})
        meta = read_image(tmp_path / name).metadata
        assert meta["depth"] == "0.07" and meta["alpha"] == "height", name


def test_same_pixels_same_bytes(tmp_path, rng):
    """Writing the same pixels twice gives byte-identical files (fixed DateTime, no wall clock)."""
    px = rng.random((16, 16, 4)).astype(np.float32)
    for name in ("a.png", "a.tif", "a.exr"):
        write_image(tmp_path / ("1" + name), px)
        write_image(tmp_path / ("2" + name), px)
        assert (tmp_path / ("1" + name)).read_bytes() == (tmp_path / ("2" + name)).read_bytes(), name


def test_select_channel(tmp_path):
    """auto = luma of RGB with Rec.709 weights, the only channel of gray; r/g/b/a pick one."""
    px = np.zeros((1, 1, 4), np.float32)
    px[0, 0] = [0.2, 0.4, 0.6, 0.8]
    write_image(tmp_path / "c.exr", px)
    img = read_image(tmp_path / "c.exr")
    assert select_channel(img, "auto")[0, 0] == pytest.approx(0.2126 * 0.2 + 0.7152 * 0.4 + 0.0722 * 0.6, abs=1e-6)
    assert [select_channel(img, c)[0, 0] for c in "rgba"] == pytest.approx([0.2, 0.4, 0.6, 0.8])
    write_image(tmp_path / "g.png", np.full((2, 3), 0.25, np.float32), bits=16)
    h, gimg = read_height(tmp_path / "g.png")
    assert h.shape == (2, 3) and h[0, 0] == pytest.approx(round(0.25 * 65535) / 65535)
    with pytest.raises(BumptoolError, match="alpha"):
        select_channel(gimg, "a")


@pytest.mark.parametrize("content, message", [
    (None, "not found"),
    (b"", "empty"),
    (b"hello, I am text\n", "not a readable image"),
])
def test_bad_files_named(tmp_path, content, message):
    """Missing, empty and text-as-PNG files raise BumptoolError naming the file."""
    path = tmp_path / "bad.png"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(BumptoolError, match=message) as e:
        read_image(path)
    assert e.value.path == str(path)


def test_truncated_png(tmp_path, rng):
    """A PNG cut in half raises BumptoolError naming it (never returns garbage pixels)."""
    good = tmp_path / "good.png"
    write_image(good, rng.random((64, 64, 3)).astype(np.float32), bits=16)
    bad = tmp_path / "cut.png"
    bad.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(BumptoolError) as e:
        read_image(bad)
    assert e.value.path == str(bad)


def test_nan_exr_rejected_unless_allowed(tmp_path):
    """NaN/inf in float data is an error naming the file, unless allow_nonfinite."""
    px = np.full((3, 3, 1), 0.5, np.float32)
    px[1, 1] = np.nan
    px[0, 0] = np.inf
    write_image(tmp_path / "n.exr", px)
    with pytest.raises(BumptoolError, match="2 NaN/inf"):
        read_image(tmp_path / "n.exr")
    assert np.isnan(read_image(tmp_path / "n.exr", allow_nonfinite=True).pixels).sum() == 1


def test_output_bits_per_format():
    """Format defaults (PNG 16, EXR 32, TGA 8) and impossible combinations are usage errors."""
    assert output_bits("x.png", None) == 16 and output_bits("x.exr", None) == 32 and output_bits("x.tga", None) == 8
    with pytest.raises(UsageError):
        output_bits("x.png", 32)
    with pytest.raises(UsageError):
        output_bits("x.jpg", None)


def test_failed_write_leaves_nothing(tmp_path):
    """Writing into a missing folder fails naming the output and leaves no file or temp file."""
    with pytest.raises(BumptoolError):
        write_image(tmp_path / "nope" / "x.png", np.zeros((2, 2)))
    assert list(tmp_path.rglob("*")) == []


def test_jpeg_reads_as_height(tmp_path):
    """JPEG is readable (not writable): an 8-bit gray JPEG of a flat 0.5 reads back as about 0.5."""
    import OpenImageIO as oiio

    path = tmp_path / "h.jpg"
    buf = oiio.ImageBuf(oiio.ImageSpec(16, 16, 1, oiio.UINT8))
    oiio.ImageBufAlgo.fill(buf, (0.5,))
    assert buf.write(str(path))
    h, img = read_height(path)
    assert img.bits == 8 and h.shape == (16, 16)
    np.testing.assert_allclose(h, 0.5, atol=2 / 255)


def test_colour_textures_can_be_tagged_srgb(tmp_path):
    """colorspace='srgb' tags a colour texture (PNG sRGB chunk, bumptool:colorspace) without changing values."""
    import numpy as np

    from bumptool.images import read_image, write_image

    px = np.linspace(0, 1, 4 * 5 * 3, dtype=np.float32).reshape(4, 5, 3)
    write_image(tmp_path / "c.png", px, bits=8, colorspace="srgb")
    write_image(tmp_path / "d.png", px, bits=8)
    assert b"sRGB" in (tmp_path / "c.png").read_bytes()[:256]
    assert b"sRGB" not in (tmp_path / "d.png").read_bytes()[:256]
    a, b = read_image(tmp_path / "c.png"), read_image(tmp_path / "d.png")
    assert a.metadata["colorspace"] == "srgb" and b.metadata["colorspace"] == "raw"
    assert np.array_equal(a.pixels, b.pixels)
