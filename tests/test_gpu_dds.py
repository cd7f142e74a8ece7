"""DDS: the DX10 header field by field, round trips for every format and size (NPOT, 1x1 tails), OIIO reading
our files back level by level, and hostile files refused in one line."""

from __future__ import annotations

import struct

import numpy as np
import pytest
import texture2ddecoder as t2d
from gpu_reference import sample_levels
from hypothesis import given, settings
from hypothesis import strategies as st

from bumptool.errors import BumptoolError
from bumptool.gpu.dds import dds_bytes, read_dds
from bumptool.gpu.formats import FORMATS, full_level_count, level_bytes, level_sizes

OIIO_FORMATS = list(FORMATS)
"""Every format: OIIO's DDS reader opens them all (rg8 and r8 because they are written with the legacy
luminance pixel formats; OIIO 3.2 refuses DXGI R8G8_UNORM and R8_UNORM in a DX10 header)."""
LUMINANCE = {"r8": (0x20000, 8, (0xFF, 0, 0, 0)), "rg8": (0x20001, 16, (0xFF, 0, 0, 0xFF00))}
"""The DDS_PIXELFORMAT (flags, RGB bit count, R/G/B/A masks) that DirectXTex writes for R8_UNORM (L8) and
R8G8_UNORM (A8L8), which DirectX's DDSTextureLoader reads back as those DXGI formats."""


def test_header_fields_as_texconv_writes_them():
    """Magic, DDS_HEADER (flags, size, linear size / pitch, mip count, pixel format 'DX10', caps) and
    DDS_HEADER_DXT10 (dxgiFormat, TEXTURE2D, arraySize 1), then the levels packed in order."""
    levels = sample_levels("bc5", 20, 12, 3)
    data = dds_bytes(levels, width=20, height=12, fmt="bc5")
    assert data[:4] == b"DDS "
    size, flags, height, width, linear, depth, mips = struct.unpack_from("<7I", data, 4)
    assert (size, height, width, depth, mips) == (124, 12, 20, 0, 3)
    assert flags == 0x1 | 0x2 | 0x4 | 0x1000 | 0x20000 | 0x80000
    assert linear == 5 * 3 * 16 == len(levels[0])
    assert struct.unpack_from("<II4s", data, 76) == (32, 0x4, b"DX10")
    assert struct.unpack_from("<I", data, 108)[0] == 0x1000 | 0x8 | 0x400000
    assert struct.unpack_from("<5I", data, 128) == (83, 3, 0, 1, 0)
    assert data[148:] == b"".join(levels)
    raw = dds_bytes(sample_levels("rgba8", 5, 3, 1), width=5, height=3, fmt="rgba8")
    flags, pitch = struct.unpack_from("<I", raw, 8)[0], struct.unpack_from("<I", raw, 20)[0]
    assert flags & 0x8 and not flags & 0x80000 and pitch == 20
    assert struct.unpack_from("<I", raw, 108)[0] == 0x1000


@pytest.mark.parametrize("fmt", list(FORMATS))
@pytest.mark.parametrize("size", [(1, 1), (3, 7), (20, 12), (64, 5)])
def test_round_trip_every_format(fmt, size):
    """read_dds gives back the format, size and every level's bytes of a full chain."""
    w, h = size
    n = full_level_count(w, h)
    levels = sample_levels(fmt, w, h, n)
    tex = read_dds(dds_bytes(levels, width=w, height=h, fmt=fmt))
    assert (tex.fmt, tex.width, tex.height, tex.levels) == (fmt, w, h, levels)
    assert tex.metadata["dxgi_format"] == (None if fmt in LUMINANCE else FORMATS[fmt].dxgi)


@pytest.mark.parametrize("fmt", sorted(LUMINANCE))
def test_luminance_formats_have_the_legacy_pixel_format(fmt):
    """r8 and rg8: no DX10 header; DDS_PIXELFORMAT is L8 / A8L8; the levels follow the 128-byte header."""
    levels = sample_levels(fmt, 6, 5, 3)
    data = dds_bytes(levels, width=6, height=5, fmt=fmt)
    flags, fourcc, bits, *masks = struct.unpack_from("<I4s5I", data, 80)
    assert (flags, bits, tuple(masks)) == LUMINANCE[fmt] and fourcc == b"\0\0\0\0"
    assert struct.unpack_from("<I", data, 20)[0] == 6 * FORMATS[fmt].block_bytes  # pitch of level 0
    assert data[128:] == b"".join(levels)


@pytest.mark.parametrize("fmt", OIIO_FORMATS)
def test_oiio_reads_our_levels(fmt, tmp_path):
    """OIIO opens our DDS, sees every mip level at its size, and decodes each level to what the independent
    decoder (texture2ddecoder for BCn, the bytes themselves for raw formats) gives: exactly for BC7 and raw
    formats, within 1 code for BC1/BC3/BC4/BC5 (the two round the interpolated palette entries differently:
    texture2ddecoder truncates BC4's), and r16 within one 8-bit code (OIIO reads it at 8 bits)."""
    import OpenImageIO as oiio

    w, h = 24, 10
    n = full_level_count(w, h)
    levels = sample_levels(fmt, w, h, n)
    path = tmp_path / f"t_{fmt}.dds"
    path.write_bytes(dds_bytes(levels, width=w, height=h, fmt=fmt))
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(str(path), config)
    assert inp is not None, oiio.geterror()
    try:
        f = FORMATS[fmt]
        for k, (lw, lh) in enumerate(level_sizes(w, h, n)):
            assert inp.seek_subimage(0, k), f"level {k}: {inp.geterror()}"
            spec = inp.spec()
            assert (spec.width, spec.height) == (lw, lh)
            got = inp.read_image(0, k, 0, spec.nchannels, oiio.UINT16 if f.channel_bits == 16 else oiio.UINT8)
            got = np.asarray(got).reshape(lh, lw, spec.nchannels).astype(np.int64)
            if f.compressed:
                base = fmt.removesuffix("-srgb")
                bw, bh = -(-lw // 4) * 4, -(-lh // 4) * 4
                bgra = np.frombuffer(getattr(t2d, "decode_" + base)(levels[k], bw, bh), np.uint8)
                ref = bgra.reshape(bh, bw, 4)[:lh, :lw][..., [2, 1, 0, 3]].astype(np.int64)
                ref = ref[..., :spec.nchannels]
                tol = 0 if base == "bc7" else 1
                assert np.abs(got - ref).max() <= tol, (k, np.abs(got - ref).max())
            elif f.channel_bits == 16:  # OIIO 3.2 reads R16_UNORM at 8 bits (spec.format uint8)
                ref = np.frombuffer(levels[k], "<u2").reshape(lh, lw, 1) / 257.0
                assert np.abs(got / 257.0 - ref).max() <= 1.0
            else:
                ref = np.frombuffer(levels[k], np.uint8).reshape(lh, lw, f.channels).astype(np.int64)
                np.testing.assert_array_equal(got, ref)
    finally:
        inp.close()


def _valid_file() -> bytes:
    return dds_bytes(sample_levels("bc4", 8, 8, 4), width=8, height=8, fmt="bc4")


def test_hostile_files_are_one_line_errors():
    """Wrong magic, cut headers, huge sizes, too many levels, unknown formats, cubes, arrays, trailing
    bytes: each a BumptoolError naming the file and the problem."""
    good = _valid_file()

    def patched(offset: int, fmt: str, *values) -> bytes:
        b = bytearray(good)
        struct.pack_into(fmt, b, offset, *values)
        return bytes(b)

    cases = {
        b"PNG " + good[4:]: "magic",
        good[:100]: "only 100 bytes",
        patched(4, "<I", 100): "header size",
        patched(8 + 4, "<I", 1 << 20): "size",
        patched(12, "<I", 0): "size",
        patched(28, "<I", 9): "levels",
        patched(128, "<I", 2): "DXGI format 2",
        patched(84, "<4s", b"DXT3"): "DXT3",
        patched(112, "<I", 0x200): "cube map",
        patched(140, "<I", 6): "array",
        good + b"\0": "after the last level",
        good[:-1]: "cut short",
        good[:140]: "DX10 header",
    }
    for data, what in cases.items():
        with pytest.raises(BumptoolError, match=what) as info:
            read_dds(data, path="x.dds")
        assert str(info.value).startswith("x.dds: not a DDS texture") and "\n" not in str(info.value)


@settings(max_examples=60, deadline=None)
@given(cut=st.integers(0, 300))
def test_every_truncation_is_refused(cut):
    """Any prefix of a valid file is refused with a BumptoolError, never an exception of another kind."""
    good = _valid_file()
    if cut < len(good):
        with pytest.raises(BumptoolError):
            read_dds(good[:cut])


def test_legacy_fourcc_headers_are_read():
    """A texconv file without -dx10 (FourCC ATI2 / DXT5) reads as bc5 / bc3 with the same levels."""
    levels = sample_levels("bc5", 8, 8, 2)
    data = bytearray(dds_bytes(levels, width=8, height=8, fmt="bc5"))
    struct.pack_into("<4s", data, 84, b"ATI2")
    legacy = bytes(data[:128]) + b"".join(levels)
    tex = read_dds(legacy)
    assert tex.fmt == "bc5" and tex.levels == levels and tex.metadata["dxgi_format"] is None


def test_writer_refuses_wrong_level_sizes():
    """dds_bytes checks each level's length and the level count against the size."""
    levels = sample_levels("bc1", 8, 8, 2)
    with pytest.raises(ValueError, match="level 1"):
        dds_bytes([levels[0], levels[1] + b"\0"], width=8, height=8, fmt="bc1")
    with pytest.raises(ValueError, match="levels"):
        dds_bytes(levels * 3, width=8, height=8, fmt="bc1")
    assert level_bytes("bc1", 8, 8) == len(levels[0])
