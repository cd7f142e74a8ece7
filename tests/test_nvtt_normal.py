"""NVTT 3's height -> normal map path, the peer of the ``io`` bench's whole-command rows, does the job it is timed on.

The truth is the slope of analytic heights, worked out here from the height codes with numpy (not through
bumptool): a plane tilted in x and a sine periodic in y (which also checks the wrap at the edges and the green
direction). NVTT 3 comes from pynvtt (the ``dev`` extra, so ``make setup`` installs it); a missing pynvtt fails
these tests, it does not skip them. The output PNG is decoded with pypng, independently of bumptool's reader.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import png
import pytest

from bumptool.bench import nvtt_peer
from bumptool.images import write_image

S = 0.05
"""The relief depth the tests use (bumptool's default ``--depth``): the slope is S * W per unit height per texel."""


@pytest.fixture(scope="module", autouse=True)
def nvtt_present():
    assert nvtt_peer.missing() is None, nvtt_peer.missing()


def unit(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(..., 3) unit normals normalize(x, y, 1)."""
    n = np.stack([x, y, np.ones_like(x)], axis=-1).astype(np.float64)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def read_png_codes(path) -> tuple[np.ndarray, int, int]:
    """(h, w, planes) integer codes of a PNG decoded by pypng, its bit depth and its plane count."""
    w, h, rows, info = png.Reader(filename=str(path)).read()
    codes = np.array([np.frombuffer(bytes(r) if info["bitdepth"] == 8 else np.asarray(r, np.uint16).tobytes(),
                                    np.uint8 if info["bitdepth"] == 8 else np.uint16) for r in rows])
    return codes.reshape(h, w, info["planes"]), info["bitdepth"], info["planes"]


def write_height(path, codes: np.ndarray) -> np.ndarray:
    """Write 16-bit ``codes`` as a gray PNG; the height they stand for, code / 65535."""
    write_image(path, codes.astype(np.uint16), bits=16)
    return codes.astype(np.float64) / 65535


def test_plane_tilted_in_x_gives_the_slope(tmp_path):
    """h = a + g x: inside the map every normal is normalize(-D W g, 0, 1); NVTT writes it as 8-bit RGB codes.

    D = 0.5 (not the default) so that the depth is seen to scale the slope: a 26 degree tilt here."""
    w, h = 32, 20
    step = 2000  # codes per texel: g = 2000 / 65535
    depth = 0.5
    codes = np.tile(1000 + step * np.arange(w), (h, 1))
    write_height(tmp_path / "h.png", codes)
    nvtt_peer.height_png_to_normal_png(tmp_path / "h.png", tmp_path / "n.png", depth=depth)
    got, bits, planes = read_png_codes(tmp_path / "n.png")
    assert (bits, planes, got.shape[:2]) == (8, 4, (h, w))
    assert (got[..., 3] == 255).all()
    want = unit(np.full((h, w), -depth * w * step / 65535), np.zeros((h, w)))
    inner = np.s_[:, 1:-1]  # the wrap joins the two ends of a plane: its edge columns are not the slope
    assert want[0, 0, 0] < -0.4  # the slope is big enough for a wrong sign or scale to show
    # NVTT's writer truncates: code = floor(v * 255), so the decoded value is at most one code below
    n = got[..., :3].astype(np.float64) / 255 * 2 - 1
    diff = (want * 0.5 + 0.5) * 255 - got[..., :3]
    assert diff[inner].min() > -1e-3 and diff[inner].max() < 1 + 1e-3, (diff[inner].min(), diff[inner].max())
    angle = np.degrees(np.arccos(np.clip((unit(n[..., 0] / n[..., 2], n[..., 1] / n[..., 2]) * want).sum(-1), -1, 1)))
    assert angle[inner].max() < 0.7
    # the float surface, before encoding, is the slope to float precision
    rgb = nvtt_peer.height_normal_map((codes / 65535).astype(np.float32), depth=depth)
    assert np.abs(rgb[inner] * 2 - 1 - want[inner]).max() < 1e-5


def test_sine_in_y_wraps_and_green_is_up(tmp_path):
    """h = 0.5 + A sin(2 pi r / H) down the rows: green is -S W dh/dy with y up the image, i.e. +S W (h[r+1] -
    h[r-1]) / 2 in rows, the rows taken around the edge (wrap); red is 0. Checked on every texel."""
    w, h = 64, 40
    codes = np.rint((0.5 + 0.3 * np.sin(2 * np.pi * np.arange(h) / h)) * 65535).astype(np.int64)
    height = write_height(tmp_path / "h.png", np.tile(codes[:, None], (1, w)))
    slope_rows = (np.roll(height, -1, 0) - np.roll(height, 1, 0)) / 2  # dh per row, rows going down
    want = unit(np.zeros((h, w)), S * w * slope_rows)
    assert np.abs(want[..., 1]).max() > 0.04
    rgb = nvtt_peer.height_normal_map(height.astype(np.float32), depth=S)
    assert np.abs(rgb * 2 - 1 - want).max() < 1e-5
    nvtt_peer.height_png_to_normal_png(tmp_path / "h.png", tmp_path / "n.png", depth=S)
    got, _, _ = read_png_codes(tmp_path / "n.png")
    assert (got[..., :3] == np.floor((want * 0.5 + 0.5) * 255 + 1e-4)).mean() > 0.99


def test_nvtt_own_loader_reads_16_bit_png_as_8_bits(tmp_path):
    """Why the peer decodes heights with libpng: NVTT's loader keeps only the high byte of a 16-bit PNG."""
    codes = np.arange(0, 65536, 97, dtype=np.int64)[:640].reshape(20, 32)
    height = write_height(tmp_path / "h.png", codes)
    got = nvtt_peer.read_level0(tmp_path / "h.png")[..., 0]
    assert np.abs(got - (codes >> 8) / 255).max() < 1e-6
    assert np.abs(got - height).max() > 1 / 1024
    assert np.abs(nvtt_peer.read_height_png(tmp_path / "h.png") - height).max() < 1e-6


def test_process_entry_point_writes_the_same_file(tmp_path):
    """``python -m bumptool.bench.nvtt_peer normal SRC OUT`` (what the bench times) writes the library call's bytes."""
    rng = np.random.default_rng(4)
    write_height(tmp_path / "h.png", rng.integers(0, 65536, (24, 24)))
    nvtt_peer.height_png_to_normal_png(tmp_path / "h.png", tmp_path / "a.png")
    proc = subprocess.run([sys.executable, "-m", "bumptool.bench.nvtt_peer", "normal", str(tmp_path / "h.png"),
                           str(tmp_path / "b.png")], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


def test_normal_png_angles_measures_a_known_tilt(tmp_path):
    """The bench's angle figure: +Z against normals tilted by 0 and 12 degrees (16-bit codes), RGB against RGBA."""
    h, w = 10, 12
    tilt = np.where(np.arange(w) < 4, 0.0, np.radians(12.0))[None, :].repeat(h, 0)
    n = np.stack([np.sin(tilt), np.zeros_like(tilt), np.cos(tilt)], axis=-1)
    write_image(tmp_path / "a.png", np.rint((n * 0.5 + 0.5) * 65535).astype(np.uint16), bits=16)
    flat = np.full((h, w, 4), 255, np.uint8)
    flat[..., :2] = 128  # 0.3 degrees off +Z, towards +x and +y
    write_image(tmp_path / "b.png", flat, bits=8)
    got = nvtt_peer.normal_png_angles(tmp_path / "a.png", tmp_path / "b.png", band=3)
    m = unit(np.full((h, w), 1 / 255), np.full((h, w), 1 / 255))  # b: 128 / 255 * 2 - 1 = 1 / 255, z = 1
    want = np.degrees(np.arccos(np.clip((n * m).sum(-1), -1, 1)))
    assert 11 < want.max() < 13
    assert abs(got["max"] - want.max()) < 0.01 and abs(got["mean"] - want.mean()) < 0.01
    assert nvtt_peer.normal_png_angles(tmp_path / "a.png", tmp_path / "a.png")["max"] < 0.01
