"""Benchmark subject ``io``: file formats, PNG zlib level trade-off, and end-to-end 16-bit PNG height -> PNG normal.

Rows:

* series ``<height|normal> <write|read>``: a 4096^2 detailed height (1
  channel; 1024^2 in quick mode) and its normal map (3 channels, RGB in
  [0, 1] as ``bumptool normal`` writes them) stored as 8-bit PNG, 16-bit PNG,
  16-bit TIFF, float TIFF, half EXR and float EXR (:data:`FORMATS`; PNG at the
  default zlib level 1 / "up" filter, TIFF and EXR with ``write_image``'s zip
  compression) through ``bumptool.images.write_image`` and read back through
  ``read_image``. ``seconds`` per write or read, ``mb_per_s`` = decoded pixel
  MB (W x H x C x bytes per sample; MB = 2^20 bytes throughout) per second, ``mb`` file size,
  ``bytes_per_px``, ``ratio`` = file / decoded bytes; ``error`` = the max abs round-trip difference: in codes
  for the integer formats, which written codes must come back (0), and in
  float for the float formats against the float32 values written (0 for
  float, and at most ``bound`` = 2^-12, half of half's spacing in [0.5, 1],
  for half).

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


FORMATS = (("PNG 8", "png", 8), ("PNG 16", "png", 16), ("TIFF 16", "tif", 16), ("TIFF float", "tif", 32),
           ("EXR half", "exr", 16), ("EXR float", "exr", 32))
"""(label, suffix, bits) of the format rows; bits 32 = float, EXR 16 = half."""

HALF_BOUND = 2.0 ** -12
"""Max round-trip error of [0, 1] values through half floats (half the spacing 2^-11 in [0.5, 1))."""

PLOTS.extend([
    {"name": "formats", "x": "format", "y": "seconds", "xlabel": "file format (4096^2, detailed content)",
     "ylabel": "seconds per write / read", "aggregate": None, "pareto": False, "logy": False, "logx": False},
    {"name": "formats_size", "x": "format", "y": "write_bytes_per_px",
     "xlabel": "file format (4096^2, detailed content)", "ylabel": "file bytes per pixel", "aggregate": None,
     "pareto": False, "logy": False, "logx": False}])


def format_rows(kind: str, values: np.ndarray, tmp: Path, *, progress=None) -> list[dict]:
    """Write then read ``values`` ((n, n) or (n, n, 3) float32 in [0, 1]) in every format of :data:`FORMATS`."""
    from bumptool.images import quantize, read_image, write_image

    n = values.shape[0]
    channels = 1 if values.ndim == 2 else values.shape[2]
    rows = []
    for label, suffix, bits in FORMATS:
        is_float = bits == 32 or suffix == "exr"
        data = values if is_float else quantize(values, bits)
        path = tmp / f"{kind}_{bits}.{suffix}"
        write_image(path, data[:16, :16], bits=bits)  # warm up: the format's plugin and codec are loaded
        read_image(path)
        t0 = time.perf_counter()
        write_image(path, data, bits=bits)
        w_seconds = time.perf_counter() - t0
        t0 = time.perf_counter()
        image = read_image(path)
        r_seconds = time.perf_counter() - t0
        back = image.pixels.reshape(data.shape)
        if is_float:
            err, unit = float(np.abs(back - values).max()), "float"
        else:
            maxv = (1 << bits) - 1
            err = float(np.abs(np.rint(back * np.float32(maxv)).astype(np.int64) - data).max())
            unit = "codes"
        size = path.stat().st_size
        sample_bytes = 1 if bits == 8 else 2 if bits == 16 else 4
        raw_mb = n * n * channels * sample_bytes / 2**20
        common = {"mb": size / 2**20, "bytes_per_px": size / (n * n), "ratio": size / (raw_mb * 2**20),
                  "bound": HALF_BOUND if (suffix == "exr" and bits == 16) else 0.0, "format": label, "kind": kind,
                  "bits": bits, "float": is_float, "channels": channels, "size": n}
        for op, seconds in (("write", w_seconds), ("read", r_seconds)):
            row = {"series": f"{kind} {op}", "setting": f"{label}, {n}^2 x {channels}", "seconds": seconds,
                   "error": err, "error_unit": unit, "mb_per_s": raw_mb / seconds, **common}
            if op == "write":
                row["write_bytes_per_px"] = common["bytes_per_px"]  # the size plot: one point per format
            rows.append(row)
            if progress:
                progress()
        path.unlink()
        del image, back, data
    return rows


def contents(n: int) -> dict[str, np.ndarray]:
    """Two heights: smooth (a procedural sum of sines) and detailed (texel-scale noise, like a scan)."""
    from bumptool.bench.normal import sines

    return {"smooth": sines(n)[0].astype(np.float32), "detailed": detailed_height(n)}


def sweep(*, quick: bool, progress=None) -> list[dict]:
    """File formats x heights/normals, zlib levels x row filters x content, the PNG check, and the end-to-end
    conversion."""
    from bumptool import images
    from bumptool.conventions import encode_normals
    from bumptool.heightfield import height_to_normal, height_to_normal_codes
    from bumptool.images import read_height, read_image, write_image
    from bumptool.textures import make_normal_map

    n = 1024 if quick else 4096
    levels = (1, 3) if quick else (0, 1, 2, 3)  # ISA-L's levels
    rows = []
    heights = contents(n)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fh = heights["detailed"][:512, :512] if quick else heights["detailed"]  # quick: keep it < 10 s
        rows += format_rows("height", fh, tmp, progress=progress)
        rows += format_rows("normal", encode_normals(height_to_normal(fh)), tmp, progress=progress)
        del fh
        for cname, h in heights.items():
            codes = height_to_normal_codes(h, bits=16)
            for level in levels:
                out = tmp / f"n{level}.png"
                t0 = time.perf_counter()
                write_image(out, codes, bits=16, compression_level=level)
                seconds = time.perf_counter() - t0
                t0 = time.perf_counter()
                read_image(out)
                read_seconds = time.perf_counter() - t0
                size = out.stat().st_size
                rows.append({"series": f"{cname}, ISA-L", "setting": f"level {level}, {n}^2 16-bit RGB",
                             "seconds": seconds, "error": size / (n * n), "error_unit": "bytes/px",
                             "level": level, "filter": "up", "content": cname, "mb": size / 2**20,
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
                         "png_level": images.PNG_COMPRESSION_LEVEL, "png_filter": "up", "content": cname,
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
