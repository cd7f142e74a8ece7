"""Benchmark subject ``normal``: height -> normal accuracy per kernel and bit depth, and core speed.

Accuracy rows: analytic periodic heightfields (a sum of sines, Gaussian bumps)
are written as 8-bit PNG, 16-bit PNG and float EXR, read back through
``bumptool.images``, turned into normals by every kernel, quantised to 8-bit,
16-bit or kept float (the output bits), decoded, and compared with the
analytic normal normalize(-S h_u, -S h_v, 1). ``error`` = mean angle (deg);
``p99`` and ``max`` too.

Speed rows: the compute core (``height_to_normal_codes``, 16-bit codes) on a
4096^2 float32 height (1024^2 in quick mode), one numba thread and all threads;
``mpix_per_s`` from the best wall time, and ``mpix_per_cpu_s`` from the best
process CPU time (on a loaded machine the wall figure includes waiting for a
core; for one thread the CPU figure is what the kernel costs). ``error`` there is the max code difference against the float
path re-encoded (0 or 1 = agreement).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

SUBJECT = "normal"
DEPTH = 0.05
PLOTS = [{"name": "kernels", "x": "case", "y": "error", "xlabel": "field, input -> output bits",
          "ylabel": "mean angle error (deg)", "aggregate": None, "pareto": False, "logy": True},
         {"name": "speed", "x": "kernel", "y": "mpix_per_s", "xlabel": "kernel",
          "ylabel": "core Mpix/s (16-bit codes)", "aggregate": None, "pareto": False, "logy": False}]


def texel_uv(n: int) -> tuple[np.ndarray, np.ndarray]:
    """u, v (n, n) at texel centres, v up (row 0 at the top)."""
    c = (np.arange(n) + 0.5) / n
    return np.meshgrid(c, 1.0 - c)


def sines(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(h, dh/du, dh/dv) of 0.5 + 0.2 sin 2pi(2u+v) + 0.15 cos 2pi(3v-u) + 0.1 sin 2pi 4u, float64."""
    u, v = texel_uv(n)
    t = 2 * np.pi
    a, b, c = t * (2 * u + v), t * (3 * v - u), t * 4 * u
    h = 0.5 + 0.2 * np.sin(a) + 0.15 * np.cos(b) + 0.1 * np.sin(c)
    hu = 0.2 * t * 2 * np.cos(a) + 0.15 * t * np.sin(b) + 0.1 * t * 4 * np.cos(c)
    hv = 0.2 * t * np.cos(a) - 0.15 * t * 3 * np.sin(b)
    return h, hu, hv


def bumps(n: int, *, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(h, dh/du, dh/dv) of 12 periodic Gaussian bumps (sigma 0.04-0.08 UV) scaled into [0.1, 0.9]."""
    rng = np.random.default_rng(seed)
    u, v = texel_uv(n)
    h = np.zeros_like(u)
    hu = np.zeros_like(u)
    hv = np.zeros_like(u)
    for cu, cv, s, a in zip(rng.random(12), rng.random(12), rng.uniform(0.04, 0.08, 12), rng.uniform(-1, 1, 12)):
        du = (u - cu + 0.5) % 1.0 - 0.5
        dv = (v - cv + 0.5) % 1.0 - 0.5
        g = a * np.exp(-(du * du + dv * dv) / (2 * s * s))
        h += g
        hu += -g * du / (s * s)
        hv += -g * dv / (s * s)
    lo, hi = h.min(), h.max()
    k = 0.8 / (hi - lo)
    return 0.1 + (h - lo) * k, hu * k, hv * k


FIELDS = {"sines": sines, "bumps": bumps}


def analytic_normal(hu: np.ndarray, hv: np.ndarray, depth: float) -> np.ndarray:
    """normalize(-S h_u, -S h_v, 1), (n, n, 3) float64 (square texture: y = v)."""
    n = np.stack([-depth * hu, -depth * hv, np.ones_like(hu)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees between unit vectors (..., 3), via atan2 (accurate near 0)."""
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.degrees(np.arctan2(cross, np.sum(a * b, axis=-1)))


def accuracy_rows(n: int, *, kernels=None, fields=None, progress=None) -> list[dict]:
    """One row per field x input format x kernel x output bits (see the module docstring)."""
    from bumptool.conventions import decode_normals, encode_normals
    from bumptool.heightfield import KERNELS, height_to_normal
    from bumptool.images import quantize, read_height, write_image

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for fname in fields or FIELDS:
            h, hu, hv = FIELDS[fname](n)
            truth = analytic_normal(hu, hv, DEPTH)
            for fmt, bits in (("png8", 8), ("png16", 16), ("exr32", 32)):
                path = Path(tmp) / f"{fname}_{fmt}.{'exr' if fmt == 'exr32' else 'png'}"
                write_image(path, h.astype(np.float32), bits=bits)
                height, _ = read_height(path)
                for kernel in kernels or KERNELS:
                    t0 = time.perf_counter()
                    normals = height_to_normal(height, depth=DEPTH, kernel=kernel, parallel=False)
                    seconds = time.perf_counter() - t0
                    for out_bits in (8, 16, 32):
                        if out_bits == 32:
                            got = normals
                        else:
                            codes = quantize(encode_normals(normals), out_bits)
                            got = decode_normals(codes / np.float32((1 << out_bits) - 1))
                        ang = angles_deg(got.astype(np.float64), truth)
                        rows.append({"series": kernel, "setting": f"{fname} {fmt} -> {out_bits}-bit",
                                     "seconds": seconds, "error": float(ang.mean()), "error_unit": "deg",
                                     "p99": float(np.percentile(ang, 99)), "max": float(ang.max()),
                                     "field": fname, "input": fmt, "output_bits": out_bits, "size": n,
                                     "case": f"{fname} {fmt}->{out_bits}"})
                        if progress:
                            progress()
    return rows


def speed_rows(n: int, *, kernels, repeats: int, progress=None) -> list[dict]:
    """Core throughput at n x n, one thread and all threads, 16-bit codes."""
    import numba

    from bumptool.conventions import encode_normals
    from bumptool.heightfield import height_to_normal, height_to_normal_codes
    from bumptool.images import quantize

    h = FIELDS["sines"](n)[0].astype(np.float32)
    rows = []
    threads_all = numba.config.NUMBA_NUM_THREADS
    for kernel in kernels:
        ref = quantize(encode_normals(height_to_normal(h[:256, :256], kernel=kernel)), 16).astype(np.int64)
        for threads in sorted({1, threads_all}):
            numba.set_num_threads(threads)
            try:
                height_to_normal_codes(h[:64, :64], bits=16, kernel=kernel, parallel=threads > 1)  # compile/load
                best = best_cpu = np.inf
                for _ in range(repeats):
                    t0, c0 = time.perf_counter(), time.process_time()
                    codes = height_to_normal_codes(h, bits=16, kernel=kernel, parallel=threads > 1)
                    best = min(best, time.perf_counter() - t0)
                    best_cpu = min(best_cpu, time.process_time() - c0)
            finally:
                numba.set_num_threads(threads_all)
            sub = height_to_normal_codes(h[:256, :256], bits=16, kernel=kernel)
            agree = int(np.abs(sub.astype(np.int64) - ref).max())
            del codes
            rows.append({"series": f"core {threads} thread{'s' if threads > 1 else ''}",
                         "setting": f"{kernel} {n}^2", "seconds": float(best), "error": float(agree),
                         "error_unit": "codes", "mpix_per_s": n * n / best / 1e6, "threads": threads,
                         "cpu_seconds": float(best_cpu), "mpix_per_cpu_s": n * n / max(best_cpu, 1e-6) / 1e6,
                         "kernel": kernel, "size": n})
            if progress:
                progress()
    return rows


def numpy_row(n: int, *, progress=None) -> dict:
    """Context: a plain vectorised numpy version (central differences, wrap, 16-bit encode)."""
    from bumptool.heightfield import height_to_normal_codes

    h = FIELDS["sines"](n)[0].astype(np.float32)
    s = np.float32(DEPTH * n)
    t0, c0 = time.perf_counter(), time.process_time()
    gx = (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1)) * (np.float32(0.5) * s)
    gy = (np.roll(h, 1, axis=0) - np.roll(h, -1, axis=0)) * (np.float32(0.5) * s)
    inv = 1.0 / np.sqrt(gx * gx + gy * gy + np.float32(1.0))
    rgb = np.stack([-gx * inv, -gy * inv, inv], axis=-1)
    codes = np.rint(rgb * np.float32(32767.5) + np.float32(32767.5)).astype(np.uint16)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    fast = height_to_normal_codes(h, bits=16, kernel="central")
    agree = int(np.abs(codes.astype(np.int64) - fast).max())
    if progress:
        progress()
    return {"series": "numpy (naive)", "setting": f"central {n}^2", "seconds": seconds, "error": float(agree),
            "error_unit": "codes", "mpix_per_s": n * n / seconds / 1e6, "mpix_per_cpu_s": n * n / max(cpu, 1e-6) / 1e6,
            "threads": 1, "kernel": "central (numpy)", "size": n}


def sweep(*, quick: bool, progress=None) -> list[dict]:
    """Accuracy (all kernels, 3 input formats, 3 output bits, 2 fields) and core speed."""
    from bumptool.heightfield import DEFAULT_KERNEL, KERNELS

    if quick:
        rows = accuracy_rows(128, kernels=tuple(dict.fromkeys((DEFAULT_KERNEL, "central"))), progress=progress)
        return rows + speed_rows(1024, kernels=(DEFAULT_KERNEL,), repeats=2, progress=progress) + [numpy_row(1024)]
    rows = accuracy_rows(256, progress=progress)
    return rows + speed_rows(4096, kernels=KERNELS, repeats=5, progress=progress) + [numpy_row(4096)]
