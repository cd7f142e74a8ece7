"""bumptool.png: the one PNG encoder, decoded by two independent decoders (pypng and libpng through OIIO).

Truth: the integer codes that went in. pypng is a pure-Python decoder that
shares no code with ISA-L, numpy's filter or libpng; OIIO decodes with libpng.
Metadata written by ``images.write_image`` is read back by ``images.read_image``
(OIIO) and the raw chunks are listed by pypng.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import png as pypng
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bumptool import __version__
from bumptool.images import FIXED_DATETIME, read_image, write_image
from bumptool.png import encode_png, filter_up


def pypng_decode(data: bytes) -> tuple[np.ndarray, int]:
    """(H, W, C) int64 codes and bit depth, decoded by pypng."""
    w, h, rows, info = pypng.Reader(bytes=data).read()
    c = info["planes"]
    return np.array([np.asarray(r, dtype=np.int64) for r in rows]).reshape(h, w, c), info["bitdepth"]


def chunks(data: bytes) -> list[tuple[bytes, bytes]]:
    """Every chunk as (type, data), listed by pypng (which also checks each CRC)."""
    return [(kind, body) for kind, body in pypng.Reader(bytes=data).chunks()]


@st.composite
def images(draw):
    h = draw(st.integers(1, 24))
    w = draw(st.integers(1, 24))
    c = draw(st.integers(1, 4))
    bits = draw(st.sampled_from([8, 16]))
    dtype = np.uint8 if bits == 8 else np.uint16
    kind = draw(st.sampled_from(["random", "constant", "extremes", "ramp"]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    maxv = (1 << bits) - 1
    if kind == "random":
        codes = rng.integers(0, maxv + 1, (h, w, c))
    elif kind == "constant":
        codes = np.full((h, w, c), draw(st.integers(0, maxv)))
    elif kind == "extremes":  # 0 / max next to each other: every filter difference wraps
        codes = rng.integers(0, 2, (h, w, c)) * maxv
    else:
        codes = (np.arange(h * w * c).reshape(h, w, c) * 37) % (maxv + 1)
    return codes.astype(dtype), bits


@settings(max_examples=150, deadline=None)
@given(images())
def test_pypng_decodes_the_codes(image):
    """pypng decodes exactly the codes encoded, for 1-4 channels, 8/16 bits, 1xN and Nx1 shapes, constants."""
    codes, bits = image
    got, depth = pypng_decode(encode_png(codes, bits=bits))
    assert depth == bits
    np.testing.assert_array_equal(got, codes.astype(np.int64))


@settings(max_examples=60, deadline=None)
@given(images())
def test_libpng_decodes_the_codes(tmp_path_factory, image):
    """libpng (OIIO, through read_image) decodes the same codes; write_image and encode_png agree."""
    codes, bits = image
    folder = tmp_path_factory.mktemp("png")
    path = folder / "a.png"
    path.write_bytes(encode_png(codes, bits=bits))
    img = read_image(path)
    assert img.bits == bits and img.format == "png" and img.nchannels == codes.shape[2]
    maxv = (1 << bits) - 1
    np.testing.assert_array_equal(np.rint(img.pixels * maxv).astype(np.int64), codes.astype(np.int64))
    write_image(folder / "b.png", codes, bits=bits)
    got, _ = pypng_decode((folder / "b.png").read_bytes())
    np.testing.assert_array_equal(got, codes.astype(np.int64))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 9), st.integers(1, 9), st.integers(1, 4), st.sampled_from([8, 16]), st.integers(0, 2**32 - 1))
def test_float_input_rounds_to_nearest_code(h, w, c, bits, seed):
    """Floats (out of range included) are clipped to [0, 1] and rounded to the nearest code."""
    x = np.random.default_rng(seed).uniform(-0.2, 1.2, (h, w, c))
    maxv = (1 << bits) - 1
    got, _ = pypng_decode(encode_png(x, bits=bits))
    np.testing.assert_array_equal(got, np.rint(np.clip(x, 0, 1) * maxv).astype(np.int64))


def test_up_filter_is_png_up_filter():
    """filter_up against the PNG definition, written out byte by byte (big-endian 16-bit, zero prior row)."""
    codes = np.random.default_rng(5).integers(0, 65536, (4, 3, 2)).astype(np.uint16)
    raw = [[(int(v) >> 8, int(v) & 255) for v in row] for row in codes.reshape(4, 6)]
    raw = [[b for pair in row for b in pair] for row in raw]
    want = [[2] + [(raw[y][x] - (raw[y - 1][x] if y else 0)) % 256 for x in range(12)] for y in range(4)]
    np.testing.assert_array_equal(filter_up(codes), np.array(want, np.uint8))


def test_metadata_chunks_read_back(tmp_path):
    """write_image's metadata: bumptool:* keys, the ImageDescription JSON, the colour tag, Software, DateTime."""
    import OpenImageIO as oiio

    meta = {"depth": 0.05, "convention": "opengl", "note": "ünïcode ✓"}
    for colorspace in ("raw", "srgb"):
        path = tmp_path / f"{colorspace}.png"
        write_image(path, np.full((3, 5, 4), 0.25, np.float32), bits=8, metadata=meta, colorspace=colorspace)
        img = read_image(path)
        assert img.metadata == {"colorspace": colorspace, "depth": "0.05", "convention": "opengl",
                                "note": "ünïcode ✓"}
        inp = oiio.ImageInput.open(str(path))
        spec = inp.spec()
        inp.close()
        assert spec.get_string_attribute("Software") == f"bumptool {__version__}"
        assert spec.get_string_attribute("DateTime") == FIXED_DATETIME
        assert spec.get_string_attribute("ImageDescription").startswith('bumptool {"colorspace": ')
        if colorspace == "srgb":  # (an untagged PNG is sRGB to OIIO too: raw is told by bumptool:colorspace)
            assert "srgb" in spec.get_string_attribute("oiio:ColorSpace").lower()
        kinds = [k for k, _ in chunks(path.read_bytes())]
        assert kinds[0] == b"IHDR" and kinds[-1] == b"IEND" and kinds.count(b"IDAT") == 1
        assert (b"sRGB" in kinds) == (colorspace == "srgb") and b"tIME" in kinds
        assert kinds.index(b"tEXt") < kinds.index(b"IDAT")


def test_text_chunk_encoding():
    """ASCII values are tEXt, others iTXt in UTF-8 (pypng's view of the chunks); bad keys and NULs refuse."""
    data = encode_png(np.zeros((1, 1), np.uint8), text=[("a", "plain"), ("b", "é")])
    body = {k: v for k, v in chunks(data) if k in (b"tEXt", b"iTXt")}
    assert body[b"tEXt"] == b"a\x00plain"
    assert body[b"iTXt"] == b"b\x00\x00\x00\x00\x00" + "é".encode()
    for bad in ([("", "x")], [("k" * 80, "x")], [("ké", "x")], [("k", "a\x00b")]):
        with pytest.raises(ValueError):
            encode_png(np.zeros((1, 1), np.uint8), text=bad)


def test_refuses_what_png_cannot_hold():
    """Bits other than 8/16, 5 channels, empty images, mismatched integer dtypes, levels outside 0-3."""
    for kwargs in ({"bits": 12}, {"level": 4}):
        with pytest.raises(ValueError):
            encode_png(np.zeros((2, 2), np.uint8), **kwargs)
    for px in (np.zeros((2, 2, 5), np.uint8), np.zeros((0, 2), np.uint8), np.zeros((2, 2), np.uint16)):
        with pytest.raises(ValueError):
            encode_png(px, bits=8)


def test_same_input_same_bytes(tmp_path):
    """Two encodes, two write_image calls: identical bytes (no clock, no randomness)."""
    x = np.random.default_rng(2).random((33, 17, 3)).astype(np.float32)
    assert encode_png(x, bits=16) == encode_png(x.copy(), bits=16)
    write_image(tmp_path / "a.png", x, metadata={"k": "v"})
    write_image(tmp_path / "b.png", x, metadata={"k": "v"})
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


def _cli(*args: str, cwd: Path) -> None:
    subprocess.run([sys.executable, "-m", "bumptool", *args], cwd=cwd, check=True, capture_output=True)


def test_cli_outputs_byte_identical_across_jobs_and_batch(tmp_path):
    """`bumptool normal` writes the same bytes in batch -j 1, batch -j 2 and one file at a time, run twice."""
    from bumptool.bench.io import detailed_height

    names = []
    for i in range(4):
        name = f"h{i}.png"
        write_image(tmp_path / name, detailed_height(64, seed=i), bits=16)
        names.append(name)
    runs = {}
    for label, jobs in (("j1", "1"), ("j2", "2"), ("j2again", "2")):
        (tmp_path / label).mkdir()
        _cli("normal", "h*.png", "-o", f"{label}/{{stem}}.png", "-j", jobs, cwd=tmp_path)
        runs[label] = {n: (tmp_path / label / n).read_bytes() for n in names}
    (tmp_path / "single").mkdir()
    for n in names:
        _cli("normal", n, "-o", f"single/{n}", cwd=tmp_path)
    runs["single"] = {n: (tmp_path / "single" / n).read_bytes() for n in names}
    first = runs["j1"]
    assert len(set(first.values())) == len(names)  # the files differ from each other (the check can fail)
    for label, got in runs.items():
        assert got == first, label
