"""End-to-end scene builds with the real operations: layout, validity, skip rules, determinism, failures, SIGKILL."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import png  # pypng: a PNG decoder independent of OpenImageIO
import pygltflib
import pytest

from bumptool.conventions import encode_normals
from bumptool.images import write_image
from bumptool.pipeline import build_scene

REPO = Path(__file__).resolve().parents[1]

SCENE = """\
[defaults]
preview_size = 32

[materials.bricks]
height = "tex/height.png"
base_color = "tex/color.png"
technique = "pom"
depth = 0.04

[materials.rivets]
height = "tex/bumps.png"
technique = "bump"

[materials.metal]
normal = "tex/normal.png"
technique = "normal"

[materials.paint]
base_color = "tex/color.png"
technique = "flat"

[meshes.wall]
source = "meshes/quad.obj"
material = "bricks"

[meshes.pillar]
source = "meshes/box.obj"
material = "metal"

[meshes.crate]
source = "meshes/quad.obj"
material = "paint"

[meshes.rock]
source = "meshes/box.obj"
material = "rivets"
"""

QUAD = ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n"
        "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
BOX_FACES = [(1, 3, 7), (1, 7, 5), (2, 6, 8), (2, 8, 4), (1, 5, 6), (1, 6, 2), (3, 4, 8), (3, 8, 7),
             (1, 2, 4), (1, 4, 3), (5, 7, 8), (5, 8, 6)]


def make_scene(root: Path, n: int = 32) -> Path:
    """A tiny scene: 32x32 textures, a UV quad, a box without UVs."""
    (root / "tex").mkdir(parents=True, exist_ok=True)
    (root / "meshes").mkdir(exist_ok=True)
    c = (np.arange(n) + 0.5) / n
    u, v = np.meshgrid(c, 1.0 - c)
    write_image(root / "tex/height.png", 0.5 + 0.25 * np.sin(2 * np.pi * u) * np.cos(2 * np.pi * v), bits=16)
    write_image(root / "tex/bumps.png", 0.5 + 0.5 * np.cos(4 * np.pi * u) * np.cos(4 * np.pi * v), bits=8)
    write_image(root / "tex/color.png", np.stack([u, v, np.full_like(u, 0.5)], -1), bits=8)
    nrm = np.stack([0.2 * np.sin(2 * np.pi * u), np.zeros_like(u), np.ones_like(u)], -1)
    write_image(root / "tex/normal.png", encode_normals(nrm / np.linalg.norm(nrm, axis=-1, keepdims=True)), bits=8)
    (root / "meshes/quad.obj").write_text(QUAD)
    verts = [(x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    (root / "meshes/box.obj").write_text("".join(f"v {x} {y} {z}\n" for x, y, z in verts)
                                         + "".join(f"f {a} {b} {c}\n" for a, b, c in BOX_FACES))
    (root / "scene.toml").write_text(SCENE)
    return root / "scene.toml"


def outputs_of(out: Path) -> dict[str, bytes]:
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and not p.name.startswith(".") and ".bumptool-cache" not in p.parts
            and p.name != "build-report.json"}


def assert_complete(out: Path) -> None:
    """Every output file decodes completely (PNG by pypng, GLB by pygltflib)."""
    for rel, data in outputs_of(out).items():
        if rel.endswith(".png"):
            w, h, rows, _ = png.Reader(bytes=data).read()
            assert sum(1 for _ in rows) == h and w > 0, rel
        elif rel.endswith(".glb"):
            g = pygltflib.GLTF2.load_from_bytes(data)
            assert g.meshes and g.binary_blob() is not None, rel


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """One real build shared by the read-only checks below."""
    root = tmp_path_factory.mktemp("scene")
    scene = make_scene(root)
    report = build_scene(scene, jobs=1)
    return scene, report


def test_real_build_layout_and_decodes(built):
    """A real build writes the documented layout and every file decodes with an independent decoder."""
    scene, r = built
    assert r["ok"], r["failed"]
    out = scene.parent / "out"
    files = set(outputs_of(out))
    assert {"textures/bricks_normal.png", "textures/bricks_packed.png", "meshes/wall.glb", "meshes/pillar.glb",
            "meshes/crate.glb", "meshes/rock.glb", "previews/bricks/pom.png", "previews/rivets/bump.png",
            "previews/metal/normal.png", "previews/paint/flat.png"} <= files
    given = {"textures/bricks_normal.png", "textures/bricks_packed.png"}
    assert not any(f.startswith("textures/") for f in files - given)
    assert not any(f.endswith("report.json") for f in files)  # the preview's timings stay out of the outputs
    assert_complete(out)


def _attributes(path: Path) -> set[str]:
    g = pygltflib.GLTF2().load(str(path))
    return {k for p in g.meshes[0].primitives for k, v in vars(p.attributes).items() if v is not None}


def test_real_skip_rules(built):
    """Tangents only with a normal map, UVs/unwrap only when a texture needs them (read from the GLB files)."""
    scene, r = built
    out = scene.parent / "out"
    steps = {s["id"]: s for s in r["steps"]}
    crate = _attributes(out / "meshes/crate.glb")
    assert crate >= {"TEXCOORD_0"} and "TANGENT" not in crate
    assert {"TEXCOORD_0", "TANGENT"} <= _attributes(out / "meshes/pillar.glb")
    assert {"TEXCOORD_0", "TANGENT"} <= _attributes(out / "meshes/wall.glb")
    # bump: the height travels in the extras (so UVs, unwrapped here), but no normal texture and no TANGENT
    rock = _attributes(out / "meshes/rock.glb")
    assert "TEXCOORD_0" in rock and "TANGENT" not in rock
    rock = pygltflib.GLTF2().load(str(out / "meshes/rock.glb")).materials[0]
    assert rock.normalTexture is None
    assert rock.extras["bumptool"]["parallax"]["technique"] == "bump"
    assert steps["gltf:pillar"]["results"]["unwrapped"] is True
    assert steps["gltf:wall"]["results"]["unwrapped"] is False
    assert steps["gltf:crate"]["results"]["tangents"] == "none"
    assert steps["gltf:rock"]["results"]["unwrapped"] is True
    assert steps["gltf:rock"]["results"]["tangents"] == "none"


def test_real_gltf_pass_validator(built):
    """Every glTF the build writes passes the Khronos validator."""
    from oracles import assert_valid_gltf

    scene, _ = built
    for glb in sorted((scene.parent / "out" / "meshes").glob("*.glb")):
        assert_valid_gltf(glb)


def test_real_rebuild_no_work_then_one_change(built, tmp_path):
    """A second real build does nothing; new height content, then a new depth, rebuild exactly bricks' four steps."""
    scene = make_scene(tmp_path)
    build_scene(scene, jobs=1)
    r = build_scene(scene, jobs=1)
    assert r["ran"] == [] and r["summary"].startswith("nothing to do")
    write_image(tmp_path / "tex/height.png", np.full((32, 32), 0.25), bits=16)
    r = build_scene(scene, jobs=1)
    assert set(r["ran"]) == {"normal:bricks", "pack:bricks", "preview:bricks", "gltf:wall"}
    scene.write_text(SCENE.replace("depth = 0.04", "depth = 0.03"))
    r = build_scene(scene, jobs=1)
    assert set(r["ran"]) == {"normal:bricks", "pack:bricks", "preview:bricks", "gltf:wall"}
    packed = json.loads((tmp_path / "out/build-report.json").read_text())
    assert {s["id"]: s for s in packed["steps"]}["pack:bricks"]["results"]["depth"] == 0.03


def test_parallel_build_is_byte_identical(built, tmp_path):
    """-j 2 (process pool) writes the same bytes as the serial build."""
    scene, _ = built
    r = build_scene(scene, out_dir=tmp_path / "j2", jobs=2, cache_dir=tmp_path / "c")
    assert r["ok"] and len(r["ran"]) == len(r["steps"])
    assert outputs_of(tmp_path / "j2") == outputs_of(scene.parent / "out")


def test_bad_asset_cli(tmp_path, cli):
    """A corrupt height fails its steps only; the CLI names the file on one line each and exits 1."""
    scene = make_scene(tmp_path)
    (tmp_path / "tex/bumps.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    r = cli("build", scene, "-j", "1")
    assert r.code == 1
    errors = [line for line in r.err.splitlines() if line.startswith("bumptool: error: ")]
    assert errors and all("bumps.png" in e for e in errors)
    report = json.loads((tmp_path / "out" / "build-report.json").read_text())
    assert {f["id"] for f in report["failed"]} == {"preview:rivets", "gltf:rock"}  # rock's glTF carries the height
    assert (tmp_path / "out/meshes/wall.glb").is_file() and (tmp_path / "out/previews/metal/normal.png").is_file()


def test_cli_json_and_dry_run(tmp_path, cli):
    """--json prints step events then the report; --dry-run lists each step with why, writing nothing."""
    scene = make_scene(tmp_path)
    r = cli("build", scene, "--dry-run")
    assert r.code == 0 and "will-run" in r.out
    assert "unwrap: material 'metal' is textured and box.obj has no UVs" in r.out
    assert not (tmp_path / "out").exists()
    r = cli("build", scene, "-j", "1", "--json")
    lines = [json.loads(x) for x in r.out.splitlines()]
    assert [x["event"] for x in lines[:-1]] == ["step"] * 10
    assert lines[-1]["command"] == "build" and lines[-1]["ok"]
    r = cli("build", scene, "-j", "1")
    assert r.code == 0 and "nothing to do" in r.out  # the human summary is on stdout


def test_sigkill_leaves_no_corrupt_output(tmp_path):
    """A build SIGKILLed part way leaves only complete files; the next build finishes, equal to a clean build."""
    scene = make_scene(tmp_path)
    text = scene.read_text().replace("preview_size = 32", "preview_size = 160")
    scene.write_text(text)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-m", "bumptool", "build", str(scene), "-j", "1"],
                            env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    state = tmp_path / "out" / ".bumptool-state.json"
    deadline = time.monotonic() + 300  # real steps on a busy machine: wait for 2, however long
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if state.is_file() and len(json.loads(state.read_text() or "{}").get("steps", {})) >= 2:
                break
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, "the build finished before it could be killed"
    done = json.loads(state.read_text())["steps"]
    assert 2 <= len(done) < 10
    assert_complete(tmp_path / "out")
    r = build_scene(scene, jobs=1)
    assert r["ok"] and set(r["ran"]) | {s["id"] for s in r["skipped"]} == {s["id"] for s in r["steps"]}
    assert len(r["ran"]) <= 10 - len(done)
    assert not [p for p in (tmp_path / "out").rglob(".*.tmp-*")]
    assert_complete(tmp_path / "out")
    clean = build_scene(scene, out_dir=tmp_path / "clean", jobs=1, cache_dir=tmp_path / "c2")
    assert clean["ok"] and outputs_of(tmp_path / "clean") == outputs_of(tmp_path / "out")


def test_sample_scene_uses_everything_and_validates(tmp_path):
    """samples/scene.toml uses every technique, unwraps a UV-less mesh, gives crate no TANGENT, and validates."""
    from oracles import assert_valid_gltf

    from bumptool.pipeline.scene import TECHNIQUES, load_scene
    from bumptool.preview import TECHNIQUES as PREVIEW_TECHNIQUES

    assert set(TECHNIQUES) == set(PREVIEW_TECHNIQUES) - {"reference"}
    sample = REPO / "samples" / "scene.toml"
    scene = load_scene(sample)
    assert {m.technique for m in scene.materials.values()} == set(TECHNIQUES)
    assert any(m.normal is not None for m in scene.materials.values())
    r = build_scene(sample, out_dir=tmp_path / "out", previews="none", jobs=2, cache_dir=tmp_path / "c")
    assert r["ok"], r["failed"]
    steps = {s["id"]: s for s in r["steps"]}
    assert steps["gltf:pillar"]["results"]["unwrapped"] is True
    assert "TANGENT" not in _attributes(tmp_path / "out/meshes/crate.glb")
    assert steps["gltf:crate"]["results"]["tangents"] == "none"
    for glb in sorted((tmp_path / "out/meshes").glob("*.glb")):
        assert_valid_gltf(glb)
    from bumptool.gpu.decode import read_gpu_file

    for name in ("bricks_normal.bc5.ktx2", "bricks_normal.bc5.dds"):  # the sample ships GPU textures too
        tex = read_gpu_file(tmp_path / "out" / "textures" / name)
        assert (tex.fmt, tex.width, len(tex.levels)) == ("bc5", 512, 10), name
