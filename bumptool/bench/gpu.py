"""Benchmark subject ``gpu``: the specular error of mip chains per level, the whole ``compress`` command,
and the block encoders (``bumptool.bench.gpu_blocks``).

The map family is issue 18's: a normal map as ``bumptool normal`` writes it at 8 bits from a detailed
height (:func:`bumptool.bench.io.detailed_height`, 2048^2; 128^2 in quick mode). For levels 1-6 of each
chain, ``error`` is the issue's specular error (:func:`bumptool.gpu.roughness.specular_error`: GGX,
alpha0 = 0.3, 256 half-vectors up to 50 deg from +Z, ``sum |D(N_k . H; alpha_k) - D_ref| / sum D_ref``
with ``D_ref`` the mean lobe of the level-0 normals under the texel), over up to 4096 texels drawn per
level (fixed seed; :func:`sample_size`), the same texels for every chain. The chains:

* ``box average, not renormalised, BC5`` - the texconv-like peer. texconv is not installed on this
  machine, so the peer is built here the way texconv builds its chain: each level the 2x2 box mean of
  the level above's stored RGB (not renormalised), X and Y stored as BC5 (our encoder, channel metric),
  Z rebuilt by the shader from X and Y; alpha0 kept. (Issue 18 measured texconv itself on its machine.)
* ``renormalised mean, float, alpha0 kept`` - :mod:`bumptool.gpu.mips`, float normals.
* ``renormalised + vMF roughness, float`` - plus :mod:`bumptool.gpu.roughness`'s widened alpha.
* ``renormalised + vMF roughness, BC5 + BC4`` - the same as ``bumptool compress`` stores it: normals
  BC5 (angle metric), perceptual roughness BC4, both decoded back.
* ``NVTT 3 normal-map chain ...`` - the measured peer: NVIDIA Texture Tools 3 on the CPU
  (:func:`bumptool.bench.nvtt_peer.chain_dds`: a normal-map surface, box mips each made from the level
  above and renormalised, BC5 written to a DDS), at NVTT's default quality ``normal`` and (full mode)
  ``production``, read back from that file with our DDS reader and decoded (Z rebuilt); alpha0 kept, as
  NVTT makes no roughness. Without pynvtt these chains are left out and one speed-only row says why.

``seconds`` of a chain row is the time to build and (for stored chains) encode that whole chain (NVTT's:
from the pixels in memory to the DDS on disk). The speed rows (``kind = "command"``) time, as a user runs
them (a new process, best of 2 after a warm-up run; 1 in quick mode), on the same 8-bit PNG:

* ``bumptool compress MAP -o OUT.ktx2 --roughness 0.548 --roughness-out R.ktx2`` (perceptual 0.548 =
  alpha0 0.3): BC5 chain + BC4 roughness chain;
* ``bumptool compress MAP -o OUT.dds``: the BC5 chain only, like NVTT's;
* ``python -m bumptool.bench.nvtt_peer MAP OUT.dds``: NVTT loading the PNG with its own loader and
  writing its chain at quality ``normal`` (the process start includes Python, numpy and loading libnvtt,
  as ours includes Python and numba's cache);

and NVTT's chains in-process (the chain rows' seconds again, as speed rows). The block-encoder rows come
from :func:`bumptool.bench.gpu_blocks.block_rows`.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SUBJECT = "gpu"
PLOTS = [{"name": "levels", "x": "level", "y": "error", "xlabel": "mip level", "ylabel": "specular error",
          "aggregate": None, "pareto": False, "logx": False, "logy": True}]

ALPHA0 = 0.3
LEVELS = 6
SAMPLE = 4096
DEPTH = 0.02
PEER = "box average, not renormalised, BC5 (texconv-like)"
CHAINS = (PEER, "renormalised mean, float, alpha0 kept", "renormalised + vMF roughness, float",
          "renormalised + vMF roughness, BC5 + BC4")
NVTT_QUALITIES = ("normal", "production")
"""NVTT's chain is built at its default quality and (full mode) at ``production``, its best for BC5."""


def nvtt_chain_name(quality: str) -> str:
    """The series name of NVTT's chain at ``quality``."""
    return f"NVTT 3 normal-map chain: box mips renormalised, BC5 (quality {quality}), alpha0 kept"


def test_map(n: int) -> np.ndarray:
    """(n, n, 3) uint8 RGB of the bench's normal map (8-bit, as ``bumptool normal --bits 8`` writes it)."""
    from bumptool.bench.io import detailed_height
    from bumptool.heightfield import height_to_normal_codes

    return height_to_normal_codes(detailed_height(n), bits=8, depth=DEPTH, kernel="sobel", edges="wrap")


def _bc5_normals(xy: np.ndarray, *, metric: str) -> np.ndarray:
    """Unit normals after BC5 (our encoder, ``metric``) and decoding with Z rebuilt, from xy in [-1, 1]."""
    from bumptool.gpu.blocks import encode_bc5
    from bumptool.gpu.decode import bc4_decode, level_normals

    h, w = xy.shape[:2]
    data = encode_bc5(np.clip(xy, -1, 1), metric=metric)
    px = np.stack([bc4_decode(data, w, h, stride=16), bc4_decode(data, w, h, offset=8, stride=16)], -1)
    n = level_normals(px, "bc5")
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def nvtt_chain(rgb: np.ndarray, out: Path, quality: str = "normal") -> tuple[list[np.ndarray], float]:
    """NVTT's BC5 chain of ``rgb`` at ``quality`` written to the DDS ``out`` (in-process wall seconds), read
    back with our reader: (unit normals per level 0..LEVELS, seconds)."""
    from bumptool.bench.nvtt_peer import chain_dds
    from bumptool.gpu.dds import read_dds
    from bumptool.gpu.decode import decode_level, level_normals

    t0 = time.perf_counter()
    chain_dds(rgb, str(out), quality=quality)
    seconds = time.perf_counter() - t0
    tex = read_dds(out.read_bytes(), path=str(out))
    if tex.fmt != "bc5" or (tex.width, tex.height) != rgb.shape[1::-1] or len(tex.levels) <= LEVELS:
        raise RuntimeError(f"{out}: NVTT wrote {tex.fmt} {tex.width}x{tex.height}, {len(tex.levels)} levels")
    normals = []
    for k in range(LEVELS + 1):
        n = level_normals(decode_level(tex, k), "bc5")
        normals.append(n / np.linalg.norm(n, axis=-1, keepdims=True))
    return normals, seconds


def chains(rgb: np.ndarray, work: Path | None = None,
           nvtt_qualities: tuple[str, ...] = NVTT_QUALITIES) -> dict[str, tuple[list[np.ndarray], list, float]]:
    """Per chain name: (normals per level 0..LEVELS, alpha per level, seconds to build it). NVTT's chains (one
    per quality) are included when ``work`` (a folder for their DDS) is given and pynvtt is installed."""
    from bumptool.gpu.blocks import encode_bc4
    from bumptool.gpu.decode import bc4_decode
    from bumptool.gpu.mips import normal_chain, unit_normals
    from bumptool.gpu.roughness import roughness_chain, widened_alpha

    px = rgb.astype(np.float32) / 255
    out = {}
    t0 = time.perf_counter()
    levels, cur = [], px
    for k in range(LEVELS + 1):
        if k:
            cur = cur.reshape(cur.shape[0] // 2, 2, cur.shape[1] // 2, 2, 3).mean(axis=(1, 3))
        levels.append(_bc5_normals(cur[..., :2] * 2 - 1, metric="channel"))
    out[PEER] = (levels, [ALPHA0] * (LEVELS + 1), time.perf_counter() - t0)
    t0 = time.perf_counter()
    units, lengths = normal_chain(unit_normals(px), LEVELS + 1)
    t_mips = time.perf_counter() - t0
    out[CHAINS[1]] = (units, [ALPHA0] * (LEVELS + 1), t_mips)
    t0 = time.perf_counter()
    alphas = [widened_alpha(ALPHA0 ** 2, r) for r in lengths]
    out[CHAINS[2]] = (units, alphas, t_mips + time.perf_counter() - t0)
    t0 = time.perf_counter()
    rough = roughness_chain(np.full(px.shape[:2], np.sqrt(ALPHA0), np.float32), lengths)
    stored_n, stored_a = [], []
    for u, r in zip(units, rough, strict=True):
        stored_n.append(_bc5_normals(u[..., :2], metric="angle"))
        h, w = r.shape
        stored_a.append(bc4_decode(encode_bc4(r), w, h).astype(np.float64) ** 2)
    out[CHAINS[3]] = (stored_n, stored_a, t_mips + time.perf_counter() - t0)
    from bumptool.bench.nvtt_peer import missing

    for q in nvtt_qualities if work is not None and missing() is None else ():
        normals, seconds = nvtt_chain(rgb, work / f"nvtt_chain_{q}.dds", q)
        out[nvtt_chain_name(q)] = (normals, [ALPHA0] * (LEVELS + 1), seconds)
    return out


def _best_process_seconds(cmd: list[str], repeats: int) -> float:
    """Best wall seconds of ``cmd`` run as a new process ``repeats`` times, after one warm-up run (numba's
    cache, the page cache)."""
    subprocess.run(cmd, check=True, capture_output=True)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        best = min(best, time.perf_counter() - t0)
    return round(best, 4)


def command_rows(rgb: np.ndarray, work: Path, *, repeats: int, nvtt_seconds: dict[str, float]) -> list[dict]:
    """The speed rows (module docstring): bumptool compress with and without the roughness chain, NVTT's
    chain as a process (default quality) and in-process (``nvtt_seconds``, per quality); one skipped row
    when pynvtt is missing."""
    from bumptool.bench.nvtt_peer import missing
    from bumptool.images import write_image

    src = work / "n.png"
    write_image(src, rgb, bits=8, metadata={"kind": "normal", "convention": "opengl"})
    n = rgb.shape[0]
    tool = [sys.executable, "-m", "bumptool", "compress", str(src), "-q"]
    runs = {"bumptool compress: BC5 chain + BC4 roughness chain, KTX2":
            [*tool, "-o", str(work / "n.ktx2"), "--roughness", str(np.sqrt(ALPHA0)), "--roughness-out",
             str(work / "r.ktx2")],
            "bumptool compress: BC5 chain, DDS": [*tool, "-o", str(work / "n.dds")]}
    why = missing()
    if why is None:
        runs["NVTT 3: BC5 normal-map chain, DDS, quality normal"] = [
            sys.executable, "-m", "bumptool.bench.nvtt_peer", str(src), str(work / "nvtt.dds")]
    rows = [{"series": series, "setting": f"{n} px, whole command", "seconds": _best_process_seconds(cmd, repeats),
             "kind": "command", "size": n} for series, cmd in runs.items()]
    for q, seconds in nvtt_seconds.items():
        rows.append({"series": f"NVTT 3: BC5 normal-map chain, DDS, quality {q}, in-process",
                     "setting": f"{n} px, in-process", "seconds": round(seconds, 4), "kind": "command", "size": n})
    if why is not None:
        rows.append({"series": f"NVTT 3 (skipped: {why})", "setting": f"{n} px", "seconds": 0.0,
                     "kind": "command", "size": n, "note": f"skipped: {why}"})
    return rows


def sample_size(k: int, directions: int) -> int:
    """Texels the error of level k is summed over: 4096, fewer at deep levels so that each level costs
    about 2^25 lobe evaluations (texels x footprint x half-vectors)."""
    return max(64, min(SAMPLE, (1 << 25) // ((4 ** k) * directions)))


def sweep(*, quick: bool, progress=None) -> list[dict]:
    """Chain rows (4 chains, and NVTT's, x levels 1-6), the speed rows and the block-encoder rows."""
    from bumptool.bench.gpu_blocks import block_rows
    from bumptool.gpu.blocks import encode_bc4, encode_bc5
    from bumptool.gpu.roughness import half_vectors

    encode_bc5(np.zeros((4, 4, 2), np.float32))  # numba's kernels loaded before anything is timed
    encode_bc4(np.zeros((4, 4), np.float32))
    n = 128 if quick else 2048
    rgb = test_map(n)
    n0 = rgb.astype(np.float64) / 255 * 2 - 1
    n0 /= np.linalg.norm(n0, axis=-1, keepdims=True)
    half = half_vectors()
    with tempfile.TemporaryDirectory() as tmp:
        rows = _chain_and_command_rows(rgb, n0, half, Path(tmp), quick=quick, progress=progress)
    rows += block_rows(quick, progress)
    return rows


def _chain_and_command_rows(rgb, n0, half, work: Path, *, quick: bool, progress) -> list[dict]:
    """The chain rows (levels 1-6) and the speed rows, with ``work`` as the scratch folder."""
    from bumptool.gpu.roughness import lobe_error, reference_lobes, sample_texels

    n = rgb.shape[0]
    nvtt_qualities = NVTT_QUALITIES[:1] if quick else NVTT_QUALITIES
    built = chains(rgb, work, nvtt_qualities)
    nvtt_names = {q: nvtt_chain_name(q) for q in nvtt_qualities}
    rows = []
    for k in range(1, LEVELS + 1):
        shape = (n >> k, n >> k)
        texels = sample_texels(*shape, sample_size(k, len(half)))
        ref = reference_lobes(n0, ALPHA0, shape, texels, half)
        for name, (normals, alphas, seconds) in built.items():
            err = lobe_error(ref, normals[k], alphas[k], texels, half)
            rows.append({"series": name, "setting": f"level {k}", "level": k, "seconds": round(seconds, 4),
                         "error": round(err, 5), "error_unit": "specular L1 (relative)", "size": n,
                         "texels": int(len(texels)), "kind": "chain",
                         "peer": name == PEER or name in nvtt_names.values()})
            if progress:
                progress()
    rows += command_rows(rgb, work, repeats=1 if quick else 2,
                         nvtt_seconds={q: built[name][2] for q, name in nvtt_names.items() if name in built})
    if progress:
        progress()
    return rows
