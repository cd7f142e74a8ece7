"""Benchmark subject ``io``: file formats, PNG deflate levels and encoders, end to end, whole commands.

Rows:

* series ``<height|normal> <write|read>``: a 4096^2 detailed height (1
  channel; 1024^2 in quick mode) and its normal map (3 channels, RGB in
  [0, 1] as ``bumptool normal`` writes them) stored as 8-bit PNG, 16-bit PNG,
  16-bit TIFF, float TIFF, half EXR and float EXR (:data:`FORMATS`; PNG at the
  ``bumptool.png``'s default, ISA-L level 1 / "up" filter, TIFF and EXR with ``write_image``'s zip
  compression) through ``bumptool.images.write_image`` and read back through
  ``read_image``. ``seconds`` per write or read, ``mb_per_s`` = decoded pixel
  MB (W x H x C x bytes per sample; MB = 2^20 bytes throughout) per second, ``mb`` file size,
  ``bytes_per_px``, ``ratio`` = file / decoded bytes; ``error`` = the max abs round-trip difference: in codes
  for the integer formats, which written codes must come back (0), and in
  float for the float formats against the float32 values written (0 for
  float, and at most ``bound`` = 2^-12, half of half's spacing in [0.5, 1],
  for half).

* series ``<content>, ISA-L``: a 4096^2 16-bit RGB normal map (1024^2 in
  quick mode) of a smooth or a detailed height, written through
  ``bumptool.images.write_image`` at each ISA-L level (0-3; 1 and 3 in quick
  mode) with the "up" row filter; ``seconds`` = encode + write, ``error`` =
  bytes per pixel (the cost of the setting), plus ``mb`` and ``read_seconds``.
* series ``end to end``: ``make_normal_map`` on a 16-bit PNG height of the
  same size (read, compute, write at the chosen level); ``seconds`` total,
  per-stage seconds, ``error`` = max code difference against the in-memory
  core on the same height (0 = the file path adds nothing).
* series ``encoder``: the 4096^2 8-bit normal map of each content (1024^2
  in quick mode) encoded by ``bumptool.png.encode_png`` (numpy "up" filter +
  ISA-L level 1) and, in the same run, by its peers on the same filtered
  rows: stdlib zlib level 1, libdeflate level 1 (the ``deflate`` package,
  when installed) and OIIO/libpng level 1 with libpng's "up" filter (what
  ``write_image`` used before); ``seconds`` = median of 3, ``error`` = bytes/px.
* series ``command``: whole processes (``python -m bumptool``, start-up
  included; median of 3): a 4096^2 16-bit height -> 8-bit normal PNG,
  20 x 512^2 heights in one call at -j 1 and at the default -j,
  ``bumptool --help``, and ``bumptool normal`` on one 512^2 file (quick mode:
  the last two, once). Each is timed against ``texconv -nmap`` in the same run when
  a ``texconv`` binary is on PATH (``texconv_seconds``, ``time_ratio``,
  ``size_ratio``); otherwise the row carries bumptool's figures and a note.
  ``error`` = output MB (0 for --help); ``target`` = the issue's bound.
  The one-file rows (4096^2, 512^2) also time NVTT 3, the substitute peer (texconv cannot run here), on the
  same file, as often: ``python -m bumptool.bench.nvtt_peer normal SRC OUT`` (:mod:`bumptool.bench.nvtt_peer`).
  ``nvtt_seconds``: median, as ``seconds``; ``best_seconds``, ``nvtt_best_seconds``: the fastest runs;
  ``time_ratio_nvtt`` = seconds / nvtt_seconds (``_best``: of the fastest), ``nvtt_mb``, ``size_ratio_nvtt`` =
  our MB / NVTT's; ``angle_nvtt_{mean,p99,max}_deg``: angle between the two files' normals (read by OIIO);
  ``nvtt_own_loader_*``: one run on NVTT's own PNG loader (8 bits of the height).
* series ``png check``: the PNG structure/CRC walk that ``read_image`` does
  before OIIO, in seconds, ``error`` = its share of the read time.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

SUBJECT = "io"
PLOTS = [{"name": "zlib", "x": "level", "y": "seconds", "xlabel": "ISA-L deflate level", "ylabel": "encode + write (s)",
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
    """File formats x heights/normals, ISA-L levels x content, the PNG check, the end-to-end conversion,
    encoders against their peers and whole commands."""
    from bumptool import images
    from bumptool.conventions import encode_normals
    from bumptool.heightfield import height_to_normal, height_to_normal_codes
    from bumptool.images import read_height, read_image, write_image
    from bumptool.png import check_png_structure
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
        check_png_structure(str(src))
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
        rows += encoder_rows(heights, progress=progress)
        del heights
        rows += command_rows(tmp, quick=quick, progress=progress)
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
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"memory probe failed: {proc.stderr.strip().splitlines()[-1:]}")
    out = proc.stdout
    seconds = time.perf_counter() - t0
    m = json.loads(out.strip().splitlines()[-1])
    copies = (m["peak_kib"] - m["base_kib"]) * 1024 / (n * n * 4)
    return {"series": "memory", "setting": f"{n}^2 16-bit PNG -> PNG, peak RSS growth", "seconds": seconds,
            "error": copies, "error_unit": "float32 image copies", "peak_mib": m["peak_kib"] / 1024,
            "base_mib": m["base_kib"] / 1024, "size": n}


def _median_time(fn, repeats: int) -> float:
    """Median wall seconds of ``repeats`` calls (the machine is shared: one slow run is not the code)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def encoder_rows(heights: dict[str, np.ndarray], *, repeats: int = 3, progress=None) -> list[dict]:
    """bumptool.png.encode_png against zlib, libdeflate and OIIO/libpng on each content's 8-bit normal map."""
    from bumptool.heightfield import height_to_normal_codes

    rows = []
    for cname, h in heights.items():
        rows += _encoder_rows_for(cname, height_to_normal_codes(h, bits=8), repeats, progress)
    return rows


def _encoder_rows_for(cname: str, codes: np.ndarray, repeats: int, progress) -> list[dict]:
    import zlib

    from bumptool.png import LEVEL, encode_png, filter_up

    n = codes.shape[0]
    filtered = filter_up(codes)
    peers = [("bumptool (numpy up + ISA-L 1)", lambda: encode_png(codes, bits=8, level=LEVEL), None),
             ("zlib 1 (deflate only)", lambda: zlib.compress(filtered, 1), None)]
    try:
        import deflate as libdeflate
    except ImportError:
        peers.append(("libdeflate 1 (deflate only)", None, "the deflate package is not installed"))
    else:
        peers.append(("libdeflate 1 (deflate only)", lambda: libdeflate.zlib_compress(filtered.tobytes(), 1), None))
    peers.append(("OIIO/libpng 1, up filter", lambda: _oiio_png(codes), None))
    rows = []
    for label, fn, note in peers:
        row = {"series": "encoder", "setting": f"{label}, {cname} {n}^2 8-bit RGB", "error_unit": "bytes/px",
               "encoder": label, "content": cname, "size": n}
        if fn is None:
            rows.append({**row, "seconds": 0.0, "error": 0.0, "note": f"skipped: {note}"})
            continue
        size = len(fn())
        seconds = _median_time(fn, repeats)
        rows.append({**row, "seconds": seconds, "error": size / (n * n), "mb": size / 2**20,
                     "ratio": size / codes.nbytes, "mb_per_s": codes.nbytes / 2**20 / seconds})
        if progress:
            progress()
    return rows


def _oiio_png(codes: np.ndarray) -> bytes:
    """The previous writer, as a peer: OIIO/libpng, zlib level 1, libpng's "up" filter; returns the file's bytes."""
    import OpenImageIO as oiio

    h, w, c = codes.shape
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "o.png")
        spec = oiio.ImageSpec(w, h, c, oiio.UINT8)
        spec.attribute("png:compressionLevel", 1)
        spec.attribute("png:filter", 32)
        out = oiio.ImageOutput.create(path)
        if out is None or not out.open(path, spec) or not out.write_image(codes):
            raise RuntimeError(f"OIIO could not write the peer PNG: {oiio.geterror()}")
        out.close()
        return Path(path).read_bytes()


TARGETS = {"4096^2 end to end": "<= 0.6x texconv's time, file <= 1/4 of texconv's",
           "20 x 512^2 batch": "<= 2x texconv's time", "--help": "< 0.3 s", "one 512^2 file": "<= 0.6 s",
           "NVTT": "substitute peer, not the issue's bound: texconv cannot run here, so NVTT 3's whole process "
                   "(toNormalMap, 3x3 Sobel) is timed beside bumptool; the 0.6x and 1/4 bounds are against texconv"}
"""The issue's bounds for the ``command`` rows (issue 10, "Done when"); ``NVTT``: the rows' ``target_nvtt``."""
NVTT_CASES = ("4096^2 end to end", "one 512^2 file")
"""The rows that time NVTT's height -> normal process on the same file."""


def _bumptool_cmd(*args: str) -> list[str]:
    import sys

    return [sys.executable, "-m", "bumptool", *args]


def _run(cmd: list[str], cwd: Path) -> float:
    """Run a command to completion (RuntimeError if it fails); return its CPU seconds (user + system)."""
    import os
    import resource
    import subprocess

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600, check=False)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[2:])} failed: {(proc.stderr.strip().splitlines() or ['?'])[-1]}")
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _median_command(cmds: list[list[str]], cwd: Path, repeats: int) -> tuple[float, float, float]:
    """Median wall s, median CPU s and fastest wall s of running ``cmds`` one after the other, ``repeats`` times."""
    walls, cpus = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        cpus.append(sum(_run(c, cwd) for c in cmds))
        walls.append(time.perf_counter() - t0)
    return float(np.median(walls)), float(np.median(cpus)), float(min(walls))


def _nvtt_cmd(src: Path, out: Path, *options: str) -> list[str]:
    return [_bumptool_cmd()[0], "-m", "bumptool.bench.nvtt_peer", "normal", str(src), str(out), *options]


def nvtt_fields(src: Path, ours: Path, repeats: int, seconds: float, best: float) -> dict:
    """NVTT 3's whole height -> normal process on ``src`` (bumptool wrote ``ours`` from it in ``seconds``, median,
    ``best``, fastest), run ``repeats`` times; the fields of the module docstring (``nvtt_seconds``, ...)."""
    from bumptool.bench.nvtt_peer import normal_png_angles

    work = ours.parent.parent
    out = work / "nvtt" / f"{src.stem}.png"
    nv, nv_cpu, nv_best = _median_command([_nvtt_cmd(src, out)], work, repeats)
    own = out.with_name(f"{src.stem}_own_loader.png")
    own_seconds = _median_command([_nvtt_cmd(src, own, "loader=nvtt")], work, 1)[0]
    angles, own_angles = normal_png_angles(out, ours), normal_png_angles(own, ours)
    mb, nv_mb = ours.stat().st_size / 2**20, out.stat().st_size / 2**20
    return {"nvtt_seconds": nv, "nvtt_cpu_seconds": nv_cpu, "best_seconds": best, "nvtt_best_seconds": nv_best,
            "time_ratio_nvtt": seconds / nv, "time_ratio_nvtt_best": best / nv_best, "nvtt_mb": nv_mb,
            "size_ratio_nvtt": mb / nv_mb, **{f"angle_nvtt_{k}_deg": v for k, v in angles.items()},
            "nvtt_own_loader_seconds": own_seconds, "angle_nvtt_own_loader_mean_deg": own_angles["mean"],
            "target_nvtt": TARGETS["NVTT"]}


def _texconv_cmd(src: Path, outdir: Path) -> list[str] | None:
    """texconv -nmap (DirectXTex): height luminance -> 8-bit RGBA normal map PNG, or None if not on PATH."""
    import shutil

    exe = shutil.which("texconv")
    if exe is None:
        return None
    return [exe, "-nologo", "-y", "-nmap", "l", "-nmapamp", "4", "-f", "R8G8B8A8_UNORM", "-ft", "png",
            "-o", str(outdir), str(src)]


TEXCONV_NOTE = ("texconv not on PATH (no registry offers a Linux DirectXTex build: apt, PyPI and npm "
                "were searched); bumptool's figures only")


def command_rows(tmp: Path, *, quick: bool, progress=None) -> list[dict]:
    """Whole ``bumptool`` processes, each against texconv in the same run when it is on PATH."""
    import glob

    from bumptool.bench.nvtt_peer import missing
    from bumptool.images import write_image

    repeats = 1 if quick else 3
    big = 256 if quick else 4096
    small = 64 if quick else 512
    work = tmp / "commands"
    (work / "batch").mkdir(parents=True)
    (work / "out").mkdir()
    (work / "tex").mkdir()
    (work / "nvtt").mkdir()
    write_image(work / "big.png", detailed_height(big), bits=16)
    write_image(work / "one.png", detailed_height(512, seed=3), bits=16)
    for i in range(20):
        write_image(work / "batch" / f"h{i:02d}.png", detailed_height(small, seed=100 + i), bits=16)
    cases = [
        ("4096^2 end to end", f"{big}^2 16-bit height -> 8-bit normal PNG",
         _bumptool_cmd("normal", "big.png", "-o", "out/big_n.png", "--bits", "8"), "out/big_n.png",
         [work / "big.png"]),
        ("20 x 512^2 batch", f"20 x {small}^2, one call, default -j",
         _bumptool_cmd("normal", "batch/*.png", "-o", "out/{stem}_n.png", "--bits", "8"), "out/h00_n.png",
         sorted(Path(p) for p in glob.glob(str(work / "batch" / "*.png")))),
        ("20 x 512^2 batch", f"20 x {small}^2, one call, -j 1",
         _bumptool_cmd("normal", "batch/*.png", "-o", "out/{stem}_n.png", "--bits", "8", "-j", "1"),
         "out/h00_n.png", None),
        ("--help", "bumptool --help", _bumptool_cmd("--help"), None, None),
        ("one 512^2 file", "bumptool normal, one 512^2 16-bit height -> 8-bit PNG",
         _bumptool_cmd("normal", "one.png", "-o", "out/one_n.png", "--bits", "8"), "out/one_n.png",
         [work / "one.png"]),
    ]
    # bytecode compiled, as a (non-editable) pip install does: an editable checkout under
    # PYTHONDONTWRITEBYTECODE=1 would compile about 40 modules from source in every process (~40 ms)
    import sys

    _run([sys.executable, "-m", "compileall", "-q", str(Path(__file__).resolve().parents[1])], work)
    # numba's cache filled, the inputs in the page cache:
    _run(_bumptool_cmd("normal", "one.png", "-o", "out/warm.png"), work)
    _run(_bumptool_cmd("normal", "big.png", "-o", "out/warm.png", "--bits", "8"), work)
    nvtt_missing = missing()
    if nvtt_missing is None:  # NVTT's library and modules read once, as bumptool's were
        _run(_nvtt_cmd(work / "one.png", work / "nvtt" / "warm.png"), work)
    if quick:  # the CI smoke run: start-up and one small file only (the 10 s budget)
        cases = [c for c in cases if c[0] in ("--help", "one 512^2 file")]
    rows = []
    for case, setting, cmd, out, tex_inputs in cases:
        seconds, cpu, best = _median_command([cmd], work, repeats)
        mb = (work / out).stat().st_size / 2**20 if out else 0.0
        size = {"4096^2 end to end": big, "20 x 512^2 batch": small, "one 512^2 file": 512}.get(case, 0)
        row = {"series": "command", "setting": setting, "seconds": seconds, "error": mb, "error_unit": "MB out",
               "case": case, "target": TARGETS[case], "repeats": repeats, "size": size, "cpu_seconds": cpu}
        if case.startswith("20 x"):
            row["mb_out_total"] = sum(p.stat().st_size for p in (work / "out").glob("h*_n.png")) / 2**20
        tex_cmds = None
        if tex_inputs:
            tex_cmds = [_texconv_cmd(p, work / "tex") for p in tex_inputs]
            if any(c is None for c in tex_cmds):
                tex_cmds = None
        if tex_cmds:
            tex, tex_cpu, _ = _median_command(tex_cmds, work, repeats)
            tex_mb = (work / "tex" / (tex_inputs[0].stem + ".png")).stat().st_size / 2**20
            row.update({"texconv_seconds": tex, "texconv_cpu_seconds": tex_cpu, "time_ratio": seconds / tex,
                        "texconv_mb": tex_mb,
                        "size_ratio": mb / tex_mb if tex_mb else None})
        elif tex_inputs is not None or case != "--help":
            row["note"] = TEXCONV_NOTE if tex_inputs is not None else "texconv: compared on the default -j row"
        if case in NVTT_CASES:
            row.update(nvtt_fields(tex_inputs[0], work / out, repeats, seconds, best) if nvtt_missing is None
                       else {"nvtt_note": nvtt_missing})
        rows.append(row)
        if progress:
            progress()
    return rows
