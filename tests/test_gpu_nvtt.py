"""NVIDIA Texture Tools 3 as an independent reader of the DDS files ``bumptool compress`` writes, and our
reader on the DDS files NVTT writes.

NVTT 3 comes from pynvtt (the ``dev`` extra, so ``make setup`` installs it; a missing pynvtt fails these
tests, it does not skip them). Its loader (``nvtt::Surface::load``) decodes level 0 of a DDS to float RGBA,
and ``nvtt::SurfaceSet::loadDDS`` every level. Of the formats we write NVTT reads bc1, bc3, bc4, bc5 and bc7
(the ``-srgb`` variants too, returned sRGB-encoded as stored) and r8 (the legacy L8 pixel format). It does not
read the others, so they are not tested here (OpenImageIO reads every format, tests/test_gpu_dds.py):

- rgba8 and r16 (DXGI R8G8B8A8_UNORM and R16_UNORM in a DX10 header): NVTT 3.2.5 loads them as all zeros,
  without an error;
- rg8 (the legacy A8L8 pixel format, as DirectXTex writes R8G8_UNORM): NVTT takes its 16-bit texels for
  another layout.

The reference for our payloads is texture2ddecoder (BCn) or the bytes themselves (r8); "within 1 code":
the two round interpolated BC palette entries differently (texture2ddecoder truncates).
"""

from __future__ import annotations

import numpy as np
import pytest
import texture2ddecoder as t2d

from bumptool.bench import nvtt_peer
from bumptool.compress import CompressOptions, compress_texture
from bumptool.gpu.dds import read_dds
from bumptool.gpu.decode import decode_level, level_normals
from bumptool.gpu.formats import full_level_count, level_sizes
from bumptool.images import write_image

W, H = 40, 24
"""Level 0 of the test maps: whole 4x4 blocks (a DDS needs them), not square, not a power of two."""


def normal_codes(w: int, h: int, seed: int = 3) -> np.ndarray:
    """(h, w, 3) uint8 codes of random unit normals within 60 deg of +Z."""
    rng = np.random.default_rng(seed)
    n = np.concatenate([rng.uniform(-0.85, 0.85, (h, w, 2)), np.ones((h, w, 1))], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return np.floor((n * 0.5 + 0.5) * 255 + 0.5).astype(np.uint8)


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    """A normal map, a 16-bit height and an RGBA sRGB colour map, each with its ``bumptool:kind``."""
    d = tmp_path_factory.mktemp("maps")
    rng = np.random.default_rng(5)
    write_image(d / "normal.png", normal_codes(W, H), bits=8, metadata={"kind": "normal", "convention": "opengl"})
    height = np.cumsum(np.cumsum(rng.standard_normal((H, W)), 0), 1)
    height = (height - height.min()) / np.ptp(height)
    write_image(d / "height.png", (height * 65535 + 0.5).astype(np.uint16), bits=16, metadata={"kind": "height"})
    colour = rng.integers(0, 256, (H, W, 4), dtype=np.uint8)
    write_image(d / "colour.png", colour, bits=8, metadata={"kind": "color"}, colorspace="srgb")
    opaque = colour.copy()
    opaque[..., 3] = 255
    write_image(d / "opaque.png", opaque, bits=8, metadata={"kind": "color"}, colorspace="srgb")
    return d


CASES = [("normal", "bc5"), ("normal", "bc1"), ("normal", "bc3"), ("normal", "bc7"), ("height", "bc4"),
         ("height", "r8"), ("colour", "bc7"), ("colour", "bc3"), ("opaque", "bc1")]
"""(map, --format): every format NVTT's loader reads (module docstring); colour maps give the -srgb ones."""


def test_nvtt_is_installed_and_runs_on_the_cpu():
    """pynvtt loads NVTT 3.2.5; the bench's contexts have CUDA acceleration off (whether or not CUDA exists)."""
    assert nvtt_peer.missing() is None, nvtt_peer.missing()
    nv = nvtt_peer.api()
    assert nv.version == 30205
    assert not nvtt_peer.cpu_context().is_cuda_acceleration_enabled


def reference(payload: bytes, fmt: str, w: int, h: int) -> np.ndarray:
    """(h, w, C) float64 codes of one of our levels: texture2ddecoder for BCn (RGBA), the bytes for r8."""
    if fmt == "r8":
        return np.frombuffer(payload, np.uint8).reshape(h, w, 1).astype(np.float64)
    bw, bh = -(-w // 4) * 4, -(-h // 4) * 4
    bgra = np.frombuffer(getattr(t2d, f"decode_{fmt}")(payload, bw, bh), np.uint8).reshape(bh, bw, 4)
    return bgra[:h, :w, [2, 1, 0, 3]].astype(np.float64)


def assert_within_one_code(got: np.ndarray, ref: np.ndarray, fmt: str, what: str) -> None:
    """NVTT's decode (float in [0, 1]) equals ``ref`` (codes) within 1 code in the channels ``fmt`` stores."""
    channels = {"bc4": 1, "r8": 1, "bc5": 2}.get(fmt, 4)
    assert got.shape[:2] == ref.shape[:2], (what, got.shape, ref.shape)
    diff = np.abs(got[..., :channels] * 255 - ref[..., :channels])
    assert diff.max() <= 1.0 + 1e-3, (what, float(diff.max()))


@pytest.mark.parametrize(("source", "fmt"), CASES)
def test_nvtt_reads_our_files(maps, tmp_path, source, fmt):
    """NVTT decodes our DDS to what texture2ddecoder (or, for r8, the stored bytes) gives for our payloads,
    within 1 code, in every channel the format stores: level 0 through ``Surface::load``; for the BC formats
    also every level through ``SurfaceSet::loadDDS`` except the 1x1 one (NVTT 3.2.5's SurfaceSet decodes a
    1x1 level to garbage, in the files NVTT writes itself too; it reads legacy L8 levels wrongly and
    BC7_UNORM_SRGB as zeros, so r8 and bc7-srgb are checked at level 0 only)."""
    out = tmp_path / f"{source}.{fmt}.dds"
    compress_texture(maps / f"{source}.png", out, CompressOptions(fmt=fmt))
    tex = read_dds(out.read_bytes(), path=str(out))
    assert tex.fmt.removesuffix("-srgb") == fmt and len(tex.levels) == full_level_count(W, H)
    sizes = level_sizes(W, H, len(tex.levels))
    ref0 = reference(tex.levels[0], fmt, W, H)
    assert np.ptp(ref0[..., 0]) > 50  # the map is not flat: a reader that returns a constant fails
    assert_within_one_code(nvtt_peer.read_level0(out), ref0, fmt, "level 0, Surface::load")
    if tex.fmt in ("r8", "bc7-srgb"):
        return
    levels = nvtt_peer.read_dds_levels(out)
    assert len(levels) == len(tex.levels)
    for k, ((w, h), got) in enumerate(zip(sizes, levels, strict=True)):
        if (w, h) != (1, 1):
            assert_within_one_code(got, reference(tex.levels[k], fmt, w, h), fmt, f"level {k}, SurfaceSet")


def smooth_codes(w: int, h: int) -> np.ndarray:
    """(h, w, 3) uint8 codes of a smooth periodic normal field (tilts up to about 27 deg)."""
    u = 2 * np.pi * (np.arange(w) + 0.5) / w
    v = 2 * np.pi * (np.arange(h) + 0.5) / h
    gx = 0.5 * np.cos(2 * u)[None, :] * np.cos(v)[:, None]
    gy = -0.5 * np.sin(2 * u)[None, :] * np.sin(v)[:, None]
    n = np.stack([gx, gy, np.ones_like(gx)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return np.floor((n * 0.5 + 0.5) * 255 + 0.5).astype(np.uint8)


def test_our_reader_reads_nvtts_chain(tmp_path):
    """NVTT's BC5 normal-map chain DDS (its own header: the NVTT signature, DDPF_NORMAL, alpha mode 1):
    read_dds takes it with every level down to 1x1, each level decodes to what NVTT's SurfaceSet decodes
    (within 1 code; not the 1x1, see above), and level 0 is near the map (BC5 error only, < 2 deg)."""
    w, h = 64, 32
    codes = smooth_codes(w, h)
    out = tmp_path / "nvtt.dds"
    count = nvtt_peer.chain_dds(codes, str(out))
    tex = read_dds(out.read_bytes(), path=str(out))
    assert (tex.fmt, tex.width, tex.height, len(tex.levels)) == ("bc5", w, h, count)
    assert count == full_level_count(w, h)
    for k, ((lw, lh), got) in enumerate(zip(level_sizes(w, h, count), nvtt_peer.read_dds_levels(out), strict=True)):
        if (lw, lh) != (1, 1):
            ours = decode_level(tex, k).astype(np.float64) * 255
            assert_within_one_code(got, ours, "bc5", f"level {k}")
    n = level_normals(decode_level(tex, 0), "bc5")
    truth = codes / 255.0 * 2 - 1
    truth /= np.linalg.norm(truth, axis=-1, keepdims=True)
    cos = (n * truth).sum(-1) / np.linalg.norm(n, axis=-1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 2.0
