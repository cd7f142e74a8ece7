"""Benchmark subject ``tangents``: speed (corners/s) and accuracy of :func:`bumptool.tangents.compute_tangents`.

Meshes are procedural UV spheres (nu x nv cells, seam and poles included),
from 1k to 1M triangles. Per mesh size, rows for each weighting
(``angle``, ``area``) and each input precision:

* ``<weighting>`` (``precision: "float64"``): float64 positions, normals, UVs.
* ``<weighting> f32``: the same mesh with positions, normals and UVs rounded
  to float32 (what a glTF buffer stores), run through the same code (which
  computes in float64), and the tangents rounded to float32 on output (what
  the glTF TANGENT accessor stores). So the row measures what float32
  *storage* of the input and output costs, not a float32 kernel.
* ``<weighting> vs MikkTSpace``: the float64 result compared per corner with
  MikkTSpace (npm ``mikktspace``, the reference C code in WebAssembly, float32,
  fed v-up UVs) when ``.npm-oracles/node_modules/mikktspace`` exists and
  ``node`` is on PATH, for meshes up to :data:`MIKK_MAX_TRIANGLES`. When the
  oracle is absent these rows are left out and every other row carries a
  ``note`` saying so.

``error`` = the 99th-percentile angle (deg) on interior vertices (away from
the UV seam and the pole rows, where a one-sided discrete tangent is off by
half a cell by design, and where MikkTSpace treats the zero-area pole
triangles its own way); ``mean`` and ``max`` too. Against the analytic
tangent the reference is dP/du = (-sin th, cos th, 0). ``seconds`` is the
best of 3 runs of ``compute_tangents`` after a warm-up (numba compile
excluded), ``corners_per_s`` = 3 F / seconds; MikkTSpace rows also give
``mikktspace_seconds`` (node start-up and file I/O included).
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from bumptool.names import WEIGHTINGS

SUBJECT = "tangents"
PLOTS = [{"name": "speed", "x": "triangles", "y": "corners_per_s", "xlabel": "triangles",
          "ylabel": "corners per second", "aggregate": None, "pareto": False, "logx": True, "logy": False},
         {"name": "error", "x": "triangles", "y": "error", "xlabel": "triangles",
          "ylabel": "p99 angle error, interior (deg)", "aggregate": None, "pareto": False, "logx": True,
          "logy": True}]
MIKK_MAX_TRIANGLES = 1_000_000
"""Largest mesh compared with MikkTSpace (its WebAssembly run is the slow part)."""
MIKK_DIR = Path(__file__).resolve().parents[2] / ".npm-oracles" / "node_modules" / "mikktspace"
"""Where the dev-only npm oracle is installed (``make setup``); absent in a plain install."""

_MIKK_JS = r"""
const fs = require('fs');
const A = process.argv.slice(1);
const { generateTangents } = require(A[0]);
const read = (p) => {
  const b = fs.readFileSync(p);
  return new Float32Array(b.buffer, b.byteOffset, b.byteLength / 4);
};
const t = generateTangents(read(A[1]), read(A[2]), read(A[3]));
fs.writeFileSync(A[4], Buffer.from(t.buffer, t.byteOffset, t.byteLength));
"""


def uv_sphere(nu: int, nv: int):
    """Positions, normals, UVs (v up), faces and the (nv+1, nu+1) vertex index grid of a UV sphere."""
    u = np.linspace(0.0, 1.0, nu + 1)
    v = np.linspace(0.0, 1.0, nv + 1)
    U, V = np.meshgrid(u, v, indexing="xy")
    th, ph = 2 * np.pi * U.ravel(), np.pi * (V.ravel() - 0.5)
    pos = np.stack([np.cos(ph) * np.cos(th), np.cos(ph) * np.sin(th), np.sin(ph)], axis=1)
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nv + 1, nu + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return pos, pos.copy(), np.stack([U.ravel(), V.ravel()], axis=1), faces, idx


def mikktspace_available() -> str | None:
    """None if the MikkTSpace oracle can run here, else why not (one line)."""
    if not MIKK_DIR.exists():
        return f"MikkTSpace rows skipped: {MIKK_DIR} not installed (make setup)"
    if shutil.which("node") is None:
        return "MikkTSpace rows skipped: node not on PATH"
    return None


def mikktspace_corners(positions, normals, uvs, faces, *, package: Path = MIKK_DIR) -> tuple[np.ndarray, float]:
    """MikkTSpace tangents per corner, (3F, 4) float64 (corner k of face f at row 3f + k), and its seconds.

    Runs the npm oracle (``package``: the installed ``mikktspace`` folder) under
    node on unindexed float32 triangles; ``uvs`` are v-up, so w follows
    bumptool's contract. Raises RuntimeError if node fails. The tests' oracle
    (tests/oracles.py) calls this too: one runner, two users.
    """
    faces = np.asarray(faces, dtype=np.int64)
    arrays = [np.asarray(a, dtype=np.float32)[faces].reshape(-1) for a in (positions, normals, uvs)]
    with tempfile.TemporaryDirectory() as tmp:
        names = []
        for k, a in enumerate(arrays):
            p = Path(tmp) / f"a{k}.f32"
            p.write_bytes(np.ascontiguousarray(a).tobytes())
            names.append(str(p))
        out = Path(tmp) / "t.f32"
        t0 = time.perf_counter()
        proc = subprocess.run(["node", "-e", _MIKK_JS, str(package), *names, str(out)],
                              capture_output=True, text=True, timeout=600)
        seconds = time.perf_counter() - t0
        if proc.returncode != 0:
            raise RuntimeError(f"mikktspace failed: {proc.stderr.strip()[:200]}")
        t = np.frombuffer(out.read_bytes(), dtype=np.float32).reshape(-1, 4)
    return t.astype(np.float64), seconds


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))


def _stats(ang: np.ndarray) -> dict:
    return {"error": float(np.percentile(ang, 99)), "mean": float(ang.mean()), "max": float(ang.max()),
            "within_0.01deg": float(np.count_nonzero(ang <= 0.01) / ang.size)}


def _timed(mesh, weighting: str, repeats: int):
    from bumptool.tangents import compute_tangents

    best, res = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = compute_tangents(*mesh, weighting=weighting)
        best = min(best, time.perf_counter() - t0)
    return res, best


def _rows_for(nu: int, nv: int, repeats: int, mikk_note: str | None) -> list[dict]:
    pos, nrm, uv, faces, idx = uv_sphere(nu, nv)
    n_tri = int(len(faces))
    interior = idx[2:-2, 1:-1].ravel()
    th = 2 * np.pi * uv[interior, 0]
    true = np.stack([-np.sin(th), np.cos(th), np.zeros_like(th)], axis=1)
    label = f"{round(n_tri / 1000)}k tris" if n_tri < 1e6 else f"{n_tri / 1e6:g}M tris"
    base = {"triangles": n_tri, "error_unit": "deg"}
    if mikk_note:
        base["note"] = mikk_note
    rows = []
    f32 = tuple(a.astype(np.float32) for a in (pos, nrm, uv))
    mikk = None
    if mikk_note is None and n_tri <= MIKK_MAX_TRIANGLES:
        mikk = mikktspace_corners(pos, nrm, uv, faces)
    interior_set = np.zeros(len(pos), bool)
    interior_set[interior] = True
    for weighting in WEIGHTINGS:
        for precision, mesh in (("float64", (pos, nrm, uv)), ("float32", f32)):
            res, seconds = _timed((*mesh, faces), weighting, repeats)
            t = res.tangents.astype(np.float32).astype(np.float64) if precision == "float32" else res.tangents
            # interior vertices are never split (no mirror on a sphere), so output index = input index
            ang = _angles(t[interior], true)
            series = weighting if precision == "float64" else f"{weighting} f32"
            rows.append({"series": series, "setting": label, "seconds": seconds,
                         "corners_per_s": 3 * n_tri / seconds, **_stats(ang), "weighting": weighting,
                         "precision": precision, "reference": "analytic", **base})
            if precision == "float64" and mikk is not None:
                mt, mseconds = mikk
                corner_t = t[res.faces.reshape(-1)]
                keep = interior_set[res.source[res.faces.reshape(-1)]]
                ang = _angles(corner_t[keep], mt[keep, :3])
                same_w = float(np.mean(np.sign(mt[keep, 3]) == res.signs[res.faces.reshape(-1)][keep]))
                rows.append({"series": f"{weighting} vs MikkTSpace", "setting": label, "seconds": seconds,
                             "corners_per_s": 3 * n_tri / seconds, **_stats(ang), "same_w": same_w,
                             "mikktspace_seconds": mseconds, "weighting": weighting, "precision": "float64",
                             "reference": "mikktspace (float32)", **base})
    return rows


def sweep(*, quick: bool, progress=None) -> list[dict]:
    """Rows per mesh size x weighting x precision (+ MikkTSpace); quick: 1k-100k triangles, full: 1k-1M."""
    from bumptool.tangents import compute_tangents

    pos, nrm, uv, faces, _ = uv_sphere(8, 4)
    for w in WEIGHTINGS:
        compute_tangents(pos, nrm, uv, faces, weighting=w)  # numba compile / cache load
    sizes = [(32, 16), (100, 50), (250, 200)] if quick else [(32, 16), (100, 50), (250, 200), (500, 500),
                                                               (1000, 500)]
    note = mikktspace_available()
    rows = []
    for nu, nv in sizes:
        for row in _rows_for(nu, nv, 1 if quick else 3, note):
            rows.append(row)
            if progress:
                progress()
    return rows
