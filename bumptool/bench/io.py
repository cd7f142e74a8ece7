"""Benchmark subject ``io``: PNG zlib level trade-off, and end-to-end 16-bit PNG height -> PNG normal.

Rows:

* series ``<content>, filter <up|adaptive>``: a 4096^2 16-bit RGB normal map
  (1024^2 in quick mode) of a smooth or a detailed height, written through
  ``bumptool.images.write_image`` at each zlib level with libpng's "up" row
  filter or its adaptive choice; ``seconds`` = encode + write, ``error`` =
  bytes per pixel (the cost of the setting), plus ``mb`` and ``read_seconds``.
* series ``end to end``: ``make_normal_map`` on a 16-bit PNG height of the
  same size (read, compute, write at the chosen level); ``seconds`` total,
  per-stage seconds, ``error`` = max code difference against the in-memory
  core on the same height (0 = the file path adds nothing).
* series ``png check``: the PNG structure/CRC walk that ``read_image`` does
  before OIIO, in seconds, ``error`` = its share of the read time.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

SUBJECT = "io"
PLOTS = [{"name": "zlib", "x": "level", "y": "seconds", "xlabel": "zlib level", "ylabel": "encode + write (s)",
          "aggregate": None, "pareto": False, "logy": False, "logx": False}]


def detailed_height(n: int, *, seed: int = 11) -> np.ndarray:
    """(n, n) float32 in [0, 1]: periodic sines plus blurred noise (texel-scale detail, like a scan)."""
    rng = np.random.default_rng(seed)
    c = (np.arange(n, dtype=np.float32) + 0.5) / n
    h = 0.5 + 0.2 * np.sin(2 * np.pi * 3 * c)[None, :] * np.cos(2 * np.pi * 2 * c)[:, None]
    noise = rng.random((n, n), dtype=np.float32)
    for axis in (0, 1):  # 3-tap box blur, twice per axis
        for _ in range(2):
            noise = (np.roll(noise, 1, axis) + noise + np.roll(noise, -1, axis)) / 3
    h += 0.1 * (noise - 0.5)
    return np.clip(h, 0, 1).astype(np.float32)


FILTERS = {"up": 32, "adaptive": 248}


def contents(n: int) -> dict[str, np.ndarray]:
    """Two heights: smooth (a procedural sum of sines) and detailed (texel-scale noise, like a scan)."""
    from bumptool.bench.normal import sines

    return {"smooth": sines(n)[0].astype(np.float32), "detailed": detailed_height(n)}


def sweep(*, quick: bool, progress=None) -> list[dict]:
    """zlib levels x row filters x content, the PNG check, and the end-to-end conversion."""
    from bumptool import images
    from bumptool.heightfield import height_to_normal_codes
    from bumptool.images import read_height, read_image, write_image
    from bumptool.textures import make_normal_map

    n = 1024 if quick else 4096
    levels = (1, 6) if quick else (1, 3, 6)  # 9: measured 5x slower than 6, same size
    rows = []
    heights = contents(n)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for cname, h in heights.items():
            codes = height_to_normal_codes(h, bits=16)
            for fname, filt in FILTERS.items():
                for level in levels:
                    out = tmp / f"n{level}.png"
                    t0 = time.perf_counter()
                    write_image(out, codes, bits=16, compression_level=level, png_filter=filt)
                    seconds = time.perf_counter() - t0
                    t0 = time.perf_counter()
                    read_image(out)
                    read_seconds = time.perf_counter() - t0
                    size = out.stat().st_size
                    rows.append({"series": f"{cname}, filter {fname}", "setting": f"level {level}, {n}^2 16-bit RGB",
                                 "seconds": seconds, "error": size / (n * n), "error_unit": "bytes/px",
                                 "level": level, "filter": filt, "content": cname, "mb": size / 2**20,
                                 "read_seconds": read_seconds, "mpix_per_s": n * n / seconds / 1e6, "size": n})
                    out.unlink()
                    if progress:
                        progress()
            del codes

        h = heights["detailed"]
        src = tmp / "h.png"
        write_image(src, h, bits=16)
        t0 = time.perf_counter()
        images._check_png_structure(str(src))
        check = time.perf_counter() - t0
        t0 = time.perf_counter()
        read_image(src)
        read_total = time.perf_counter() - t0
        rows.append({"series": "png check", "setting": f"{n}^2 16-bit gray", "seconds": check,
                     "error": check / read_total, "error_unit": "share of read", "size": n})
        if progress:
            progress()

        for cname, h in heights.items():
            src = tmp / f"{cname}.png"
            write_image(src, h, bits=16)
            want = height_to_normal_codes(read_height(src)[0], bits=16)  # the core on what the file holds
            dst = tmp / "n.png"
            t0 = time.perf_counter()
            res = make_normal_map(src, dst)
            seconds = time.perf_counter() - t0
            got = read_image(dst).pixels
            diff = int(np.abs(np.rint(got * 65535).astype(np.int64) - want).max())
            rows.append({"series": "end to end", "setting": f"{cname} {n}^2 16-bit PNG -> 16-bit PNG",
                         "seconds": seconds, "error": float(diff), "error_unit": "codes",
                         "png_level": images.PNG_COMPRESSION_LEVEL, "png_filter": images.PNG_FILTER, "content": cname,
                         **{f"{k}_seconds": v for k, v in res["seconds"].items()},
                         "mb_out": dst.stat().st_size / 2**20, "size": n})
            if progress:
                progress()
        rows.append(memory_row(tmp / "detailed.png", tmp / "m.png", n))
        if progress:
            progress()
    return rows


_MEMORY_SCRIPT = """
import resource, sys, json


def hwm_kib():  # this process's own high-water mark (VmHWM; ru_maxrss would include the forking parent)
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


import numpy as np
from bumptool.heightfield import height_to_normal_codes
from bumptool.images import read_image, write_image
from bumptool.textures import make_normal_map
tiny = sys.argv[2] + ".tiny.png"
write_image(tiny, np.zeros((16, 16), np.float32), bits=16)
make_normal_map(tiny, tiny + ".n.png")  # load every library on a tiny image: the baseline is the warm process
base = hwm_kib()
make_normal_map(sys.argv[1], sys.argv[2])
peak = hwm_kib()
print(json.dumps({"base_kib": base, "peak_kib": peak}))
"""


def memory_row(src: Path, dst: Path, n: int) -> dict:
    """Peak resident memory of one make_normal_map run in a fresh process, in float32 image copies.

    The baseline is taken after the same call on a 16x16 image (libraries and
    numba code loaded), so the growth is what the image itself costs.
    """
    import json
    import subprocess
    import sys

    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _MEMORY_SCRIPT, str(src), str(dst)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"memory probe failed: {proc.stderr.strip().splitlines()[-1:]}")
    out = proc.stdout
    seconds = time.perf_counter() - t0
    m = json.loads(out.strip().splitlines()[-1])
    copies = (m["peak_kib"] - m["base_kib"]) * 1024 / (n * n * 4)
    return {"series": "memory", "setting": f"{n}^2 16-bit PNG -> PNG, peak RSS growth", "seconds": seconds,
            "error": copies, "error_unit": "float32 image copies", "peak_mib": m["peak_kib"] / 1024,
            "base_mib": m["base_kib"] / 1024, "size": n}
