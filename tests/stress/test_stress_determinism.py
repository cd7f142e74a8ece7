"""Stress: determinism. Two runs give identical bytes, and so do -j 1 and -j 2, and 1 or 2 numba threads.

Inputs are procedural (written into the test's temp folder), so the
comparison covers the whole path: read, compute, encode, write.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from bumptool.heightfield import EDGE_MODES, KERNELS, height_to_normal, height_to_normal_codes

pytestmark = pytest.mark.stress

REPO = Path(__file__).resolve().parents[2]


def digest_tree(folder: Path, *, skip: tuple[str, ...] = ()) -> dict[str, str]:
    """{relative path: sha256} of every file under ``folder`` (names in ``skip`` left out)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name not in skip}


def heights(folder: Path) -> None:
    """Four procedural heights: 16-bit and 8-bit PNG, float EXR, an odd-sized one."""
    from bumptool.images import write_image

    rng = np.random.default_rng(2024)
    u = np.linspace(0, 1, 96, endpoint=False)
    x, y = np.meshgrid(u, u)
    smooth = 0.5 + 0.3 * np.sin(2 * np.pi * 3 * x) * np.cos(2 * np.pi * 2 * y)
    write_image(folder / "a_height.png", smooth, bits=16)
    write_image(folder / "b_height.png", rng.random((64, 80)), bits=8)
    write_image(folder / "c_height.exr", smooth[:50, :70].astype(np.float32), bits=32)
    write_image(folder / "d_height.png", (x[:33, :17] > 0.5) * 1.0, bits=16)


def write_grid_obj(path: Path, n: int, *, uvs: bool, wobble: float) -> None:
    """An n x n grid patch with a wobble in z, as OBJ (with or without UVs)."""
    lines = []
    for j in range(n):
        for i in range(n):
            x, y = i / (n - 1), j / (n - 1)
            lines.append(f"v {x:.6f} {y:.6f} {wobble * np.sin(6 * x) * np.cos(4 * y):.6f}")
    if uvs:
        for j in range(n):
            for i in range(n):
                lines.append(f"vt {i / (n - 1):.6f} {j / (n - 1):.6f}")
    for j in range(n - 1):
        for i in range(n - 1):
            a, b, c, d = j * n + i + 1, j * n + i + 2, (j + 1) * n + i + 1, (j + 1) * n + i + 2
            for tri in ((a, b, d), (a, d, c)):
                lines.append("f " + " ".join(f"{k}/{k}" if uvs else str(k) for k in tri))
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture
def inputs(tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    heights(src)
    write_grid_obj(src / "m1.obj", 9, uvs=True, wobble=0.2)
    write_grid_obj(src / "m2.obj", 6, uvs=True, wobble=0.05)
    write_grid_obj(src / "bare.obj", 7, uvs=False, wobble=0.3)
    return src


def run_batch(cli, tmp_path: Path, name: str, argv: list[str]) -> dict[str, str]:
    out = tmp_path / name
    out.mkdir()
    r = cli(*[a.replace("OUT", str(out)) for a in argv])
    assert r.code == 0, r.err
    files = digest_tree(out)
    assert files, f"{name}: nothing written"
    return files


@pytest.mark.parametrize("command", ["normal", "pack"])
def test_texture_batches_identical_across_runs_and_jobs(cli, tmp_path, inputs, command):
    """`normal` and `pack` over a batch: -j 1, -j 2 and a second -j 2 run write byte-identical files."""
    pattern = str(inputs / "*_height.*")
    argv = [command, pattern, "-o", f"OUT/{{stem}}_{command}.png", "--depth", "0.07"]
    one = run_batch(cli, tmp_path, "j1", argv + ["-j", "1"])
    two = run_batch(cli, tmp_path, "j2", argv + ["-j", "2"])
    again = run_batch(cli, tmp_path, "j2b", argv + ["-j", "2"])
    assert len(one) == 4
    assert one == two == again


@pytest.mark.parametrize("argv", [
    ["gltf", "IN/m*.obj", "--height", "IN/a_height.png", "-o", "OUT/{stem}.glb"],
    ["tangents", "IN/m*.obj", "-o", "OUT/{stem}_t.glb"],
    ["unwrap", "IN/bare.obj", "IN/m1.obj", "--force", "--resolution", "256", "-o", "OUT/{stem}_uv.glb"],
], ids=["gltf", "tangents", "unwrap"])
def test_mesh_batches_identical_across_runs_and_jobs(cli, tmp_path, inputs, argv):
    """`gltf`, `tangents` and `unwrap` (xatlas) over a batch: -j 1, -j 2 and a rerun give identical bytes."""
    argv = [a.replace("IN", str(inputs)) for a in argv]
    one = run_batch(cli, tmp_path, "j1", argv + ["-j", "1"])
    two = run_batch(cli, tmp_path, "j2", argv + ["-j", "2"])
    again = run_batch(cli, tmp_path, "j2b", argv + ["-j", "2"])
    assert len(one) == 2
    assert one == two == again


def test_preview_identical_with_one_or_two_numba_threads(tmp_path, inputs):
    """`preview` of every technique writes identical PNGs with NUMBA_NUM_THREADS=1 and =2 (no thread-order sums)."""
    results = []
    for threads in ("1", "2", "2"):
        out = tmp_path / f"t{threads}_{len(results)}"
        env = dict(os.environ, NUMBA_NUM_THREADS=threads)
        proc = subprocess.run([sys.executable, "-m", "bumptool", "preview", "--height", str(inputs / "a_height.png"),
                               "--size", "96", "--layers", "auto", "-o", str(out)],
                              capture_output=True, text=True, env=env, cwd=REPO, timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        results.append(digest_tree(out, skip=("report.json",)))  # the report holds timings
    assert len(results[0]) >= 10
    assert results[0] == results[1] == results[2]


@settings(max_examples=40, deadline=None)
@given(h=hnp.arrays(np.float32, st.tuples(st.integers(1, 70), st.integers(1, 40)), elements=st.floats(0, 1, width=32)),
       depth=st.sampled_from([1e-3, 0.05, 3.0]), kernel=st.sampled_from(KERNELS), edges=st.sampled_from(EDGE_MODES))
def test_parallel_kernel_equals_serial(h, depth, kernel, edges):
    """height_to_normal(_codes) give identical bits with numba's threads and without (documented)."""
    a = height_to_normal(h, depth=depth, kernel=kernel, edges=edges, parallel=True)
    b = height_to_normal(h, depth=depth, kernel=kernel, edges=edges, parallel=False)
    assert a.tobytes() == b.tobytes()
    c = height_to_normal_codes(h, bits=16, depth=depth, kernel=kernel, edges=edges, parallel=True)
    d = height_to_normal_codes(h, bits=16, depth=depth, kernel=kernel, edges=edges, parallel=False)
    assert c.tobytes() == d.tobytes()
