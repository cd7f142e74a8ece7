"""Bench rows for the block encoders: BC5 normal maps and BC4 heights, bumptool's encoder against etcpak's.

Not a subject by itself: :func:`block_rows` gives the rows that the ``gpu`` subject includes.

Maps: the normal maps are what ``bumptool normal`` writes (``height_to_normal_codes``, 8-bit and 16-bit
codes, default depth and kernel, wrap edges) from two heights: ``fbm``, a periodic fractional-Brownian
surface (power spectrum k^-4.25, seed 7; etcpak's BC5 error on it is near the 0.565 deg that issue 18 measured
on its map) and ``bricks``, ``samples/textures/bricks_height.png`` resampled (cubic, wrap) to the size. Each
map's normals (codes decoded and renormalised) are the truth. BC4 rows encode the fbm height itself.

Encoders: ``bumptool`` (``encode_bc5`` with the angle metric, or ``encode_bc4``, at each quality) and the
peers, ``etcpak`` (``compress_bc5`` / ``compress_bc4`` of the same values rounded to 8 bits, as it takes them)
and, for BC5, ``nvtt`` (NVIDIA Texture Tools 3 on the CPU, :mod:`bumptool.bench.nvtt_peer`: the same X, Y
as float ``xy * 0.5 + 0.5``, at each of its quality levels ``NVTT_QUALITIES``; without pynvtt each setting
gets one speed-only row whose series says it was skipped), timed in the same run on the same input: best
wall time of ``REPEATS`` runs after a warm-up (numba's compile excluded), and the process CPU time of that
run (one run for bumptool ``max`` and NVTT ``production``, the slow settings; NVTT's without a warm-up, as
it compiles nothing). numba uses all its threads; etcpak is single-threaded; NVTT's CPU path runs threads of
its own (``cpu_seconds`` above ``seconds``), so its rows carry no ``threads``.

Errors: ``error`` is the mean angle (deg) between the truth and the normal decoded with the exact D3D palette
(``(a*e0 + b*e1)/7`` in float, as the D3D10 spec and DirectXTex decode BC4/BC5), Z rebuilt as
sqrt(1 - x^2 - y^2); ``p99`` and ``max`` too. ``t2d_*`` are the same figures decoded by texture2ddecoder,
which truncates the interpolated entries to 8 bits (a software decoder's shortcut; GPUs interpolate at
higher precision). BC4 rows give the mean and max absolute error in 8-bit codes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bumptool.names import COMPRESS_QUALITIES

REPEATS = 3
SIZE, QUICK_SIZE = 2048, 512
QUALITIES_FULL = COMPRESS_QUALITIES
NVTT_QUALITIES = ("fastest", "normal", "production")
"""NVTT's quality levels in full mode (quick: ``normal``, its default); ``highest`` adds nothing for BC5."""
BRICKS = Path(__file__).resolve().parents[2] / "samples" / "textures" / "bricks_height.png"


def fbm_height(n: int, *, beta: float = 4.25, seed: int = 7) -> np.ndarray:
    """(n, n) float32 in [0, 1]: periodic fractional-Brownian height, power spectrum |k|^-beta."""
    rng = np.random.default_rng(seed)
    f = np.fft.fftfreq(n) * n
    k = np.hypot(f[:, None], f[None, :])
    k[0, 0] = 1.0
    spec = (rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))) / k ** (beta / 2)
    spec[0, 0] = 0.0
    h = np.fft.ifft2(spec).real
    return ((h - h.min()) / (h.max() - h.min())).astype(np.float32)


def bricks_height(n: int) -> np.ndarray | None:
    """The sample bricks height resampled to (n, n) float32 in [0, 1], or None where the sample is absent."""
    if not BRICKS.exists():
        return None
    from scipy import ndimage

    from bumptool.images import read_image

    img = np.asarray(read_image(BRICKS).pixels, np.float32)
    h = img.reshape(img.shape[0], img.shape[1], -1)[..., 0]
    out = ndimage.zoom(h, (n / h.shape[0], n / h.shape[1]), order=3, mode="grid-wrap")
    return np.clip(out, 0.0, 1.0).astype(np.float32)


def map_normals(height: np.ndarray, bits: int) -> np.ndarray:
    """(H, W, 3) float64 unit normals of the ``bits``-bit normal map ``bumptool normal`` writes of ``height``."""
    from bumptool.heightfield import height_to_normal_codes

    codes = height_to_normal_codes(height, bits=bits)
    n = codes.astype(np.float64) / ((1 << bits) - 1) * 2.0 - 1.0
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def decoded_bc4(data: bytes, width: int, height: int, *, offset: int = 0, stride: int = 8) -> np.ndarray:
    """(height, width) float64 in [0, 1]: BC4 blocks (at ``offset`` of ``stride``-byte blocks) decoded with
    the exact D3D palette, no rounding."""
    bx, by = -(-width // 4), -(-height // 4)
    raw = np.frombuffer(data, np.uint8).reshape(by * bx, stride)[:, offset:offset + 8]
    e0 = raw[:, 0].astype(np.float64)[:, None]
    e1 = raw[:, 1].astype(np.float64)[:, None]
    bits = np.zeros(len(raw), np.uint64)
    for k in range(6):
        bits |= raw[:, 2 + k].astype(np.uint64) << np.uint64(8 * k)
    idx = ((bits[:, None] >> (np.uint64(3) * np.arange(16, dtype=np.uint64))) & np.uint64(7)).astype(np.intp)
    i = np.arange(8)
    pal8 = np.where(i == 0, e0, np.where(i == 1, e1, ((8 - i) * e0 + (i - 1) * e1) / 7))
    pal6 = np.where(i == 0, e0, np.where(i == 1, e1, ((6 - i) * e0 + (i - 1) * e1) / 5))
    pal6 = np.where(i == 6, 0.0, np.where(i == 7, 255.0, pal6))
    vals = np.take_along_axis(np.where(e0 > e1, pal8, pal6), idx, 1) / 255.0
    return vals.reshape(by, bx, 4, 4).transpose(0, 2, 1, 3).reshape(by * 4, bx * 4)[:height, :width]


def _angles(x: np.ndarray, y: np.ndarray, truth: np.ndarray) -> np.ndarray:
    dec = np.stack([x, y, np.sqrt(np.maximum(0.0, 1.0 - x * x - y * y))], axis=-1)
    return np.degrees(np.arccos(np.clip(np.sum(dec * truth, axis=-1), -1.0, 1.0)))


def bc5_figures(data: bytes, truth: np.ndarray) -> dict[str, float]:
    """Angle error figures (deg) of BC5 ``data`` against unit normals ``truth``: exact palette and t2d."""
    import texture2ddecoder

    h, w = truth.shape[:2]
    x = decoded_bc4(data, w, h, offset=0, stride=16) * 2 - 1
    y = decoded_bc4(data, w, h, offset=8, stride=16) * 2 - 1
    exact = _angles(x, y, truth)
    bw, bh = -(-w // 4) * 4, -(-h // 4) * 4
    bgra = np.frombuffer(texture2ddecoder.decode_bc5(data, bw, bh), np.uint8).reshape(bh, bw, 4)[:h, :w]
    trunc = _angles(bgra[..., 2] / 255.0 * 2 - 1, bgra[..., 1] / 255.0 * 2 - 1, truth)
    return {"error": float(exact.mean()), "p99": float(np.percentile(exact, 99)), "max": float(exact.max()),
            "t2d_mean": float(trunc.mean()), "t2d_p99": float(np.percentile(trunc, 99)),
            "t2d_max": float(trunc.max())}


def _timed(fn: Callable[[], bytes], repeats: int = REPEATS, *, warm: bool = True) -> tuple[bytes, float, float]:
    """(result, best wall seconds, CPU seconds of that run) over ``repeats`` runs after one warm-up (none when
    not ``warm``: NVTT has no compile step)."""
    out = fn() if warm else b""
    best, cpu = float("inf"), float("inf")
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall = time.perf_counter() - t0
        if wall < best:
            best, cpu = wall, time.process_time() - c0
    return out, best, cpu


def _rgba8(channels: list[np.ndarray]) -> bytes:
    """etcpak's input: RGBA8 with the given channels (values in [0, 1]) rounded, the rest 0, alpha 255."""
    h, w = channels[0].shape
    rgba = np.zeros((h, w, 4), np.uint8)
    for c, v in enumerate(channels):
        rgba[..., c] = np.floor(np.clip(v, 0, 1) * 255 + 0.5)
    rgba[..., 3] = 255
    return rgba.tobytes()


def block_rows(quick: bool, progress: Callable[[], None] | None = None) -> list[dict]:
    """The block-encoder rows (see the module docstring): BC5 per field, bit depth and encoder; BC4 on fbm.

    ``quick``: 512^2, fbm only, balanced, etcpak and NVTT normal, one timed run. Full: 2048^2, both fields,
    every quality, best of REPEATS (one run for ``max`` and NVTT ``production``, about 7 CPU-seconds a map).
    """
    import etcpak
    import numba

    from bumptool.bench import nvtt_peer
    from bumptool.gpu.blocks import encode_bc4, encode_bc5

    n = QUICK_SIZE if quick else SIZE
    qualities = ("balanced",) if quick else QUALITIES_FULL
    fields = {"fbm": fbm_height(n)}
    if not quick:
        bricks = bricks_height(n)
        if bricks is not None:
            fields["bricks"] = bricks
    threads = numba.get_num_threads()
    repeats = 1 if quick else REPEATS
    nvtt_missing = nvtt_peer.missing()
    nvtt_qualities = ("normal",) if quick else NVTT_QUALITIES
    rows: list[dict] = []

    def row(series, setting, seconds, cpu, figures, **extra):
        rows.append({"series": series, "setting": setting, "seconds": seconds, "cpu_seconds": cpu,
                     **figures, "size": n, **extra})
        if progress:
            progress()

    for name, height in fields.items():
        for bits in (16, 8):
            truth = map_normals(height, bits)
            xy = np.ascontiguousarray(truth[..., :2], dtype=np.float32)
            setting = f"{name} {bits}-bit {n}^2"
            for q in qualities:
                data, wall, cpu = _timed(lambda q=q, xy=xy: encode_bc5(xy, quality=q), 1 if q == "max" else repeats)
                row(f"bc5 bumptool {q}", setting, wall, cpu, {**bc5_figures(data, truth), "error_unit": "deg"},
                    format="bc5", encoder="bumptool", quality=q, field=name, bits=bits, threads=threads)
            rgba = _rgba8([xy[..., 0] * 0.5 + 0.5, xy[..., 1] * 0.5 + 0.5])
            data, wall, cpu = _timed(lambda rgba=rgba: etcpak.compress_bc5(rgba, n, n), repeats)
            row("bc5 etcpak", setting, wall, cpu, {**bc5_figures(data, truth), "error_unit": "deg"},
                format="bc5", encoder="etcpak", quality="", field=name, bits=bits, threads=1)
            if nvtt_missing:
                row(f"bc5 nvtt (skipped: {nvtt_missing})", setting, 0.0, 0.0, {}, format="bc5", encoder="nvtt",
                    field=name, bits=bits, note=f"skipped: {nvtt_missing}")
            for q in () if nvtt_missing else nvtt_qualities:
                data, wall, cpu = _timed(lambda q=q, xy=xy: nvtt_peer.bc5_level0(xy, q),
                                         1 if q == "production" else repeats, warm=q != "production")
                row(f"bc5 nvtt {q}", setting, wall, cpu, {**bc5_figures(data, truth), "error_unit": "deg"},
                    format="bc5", encoder="nvtt", quality=q, field=name, bits=bits)
    height = fields["fbm"]
    for encoder in (*(f"bumptool {q}" for q in qualities), "etcpak"):
        if encoder == "etcpak":
            rgba = _rgba8([height])
            data, wall, cpu = _timed(lambda rgba=rgba: etcpak.compress_bc4(rgba, n, n), repeats)
        else:
            q = encoder.split()[1]
            data, wall, cpu = _timed(lambda q=q: encode_bc4(height, quality=q), 1 if q == "max" else repeats)
        err = np.abs(decoded_bc4(data, n, n) - height) * 255
        row(f"bc4 {encoder}", f"fbm height {n}^2", wall, cpu,
            {"error": float(err.mean()), "error_unit": "codes (8-bit)", "max": float(err.max())},
            format="bc4", encoder=encoder.split()[0], quality=encoder.split()[1] if " " in encoder else "",
            field="fbm", bits=32, threads=threads if encoder != "etcpak" else 1)
    return rows
