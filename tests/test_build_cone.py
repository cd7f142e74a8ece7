"""Scene builds with ``cone = "conservative" | "relaxed"``: the cone map as its own cached step, used by the preview."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bumptool.images import write_image
from bumptool.names import CONE_MODES
from bumptool.pipeline import build_scene

SCENE = """\
[defaults]
preview_size = 32

[materials.stone]
height = "tex/height.png"
technique = "cone"
depth = 0.04
cone = "conservative"

[materials.worn]
depth = "tex/depth.png"
depth_scale = 0.03
technique = "relaxed-cone"
cone = "relaxed"

[materials.odd]
height = "tex/height.png"
technique = "relaxed-cone"
depth = 0.04
cone = "conservative"

[materials.plain]
height = "tex/height.png"
technique = "cone"
depth = 0.04
"""
CONE_STEPS = {"cone:stone", "cone:worn", "cone:odd"}


def make_scene(root: Path, text: str = SCENE) -> Path:
    """32x32 relief: a 16-bit height with walls and a slope, and an 8-bit depth map (white = deep)."""
    (root / "tex").mkdir(parents=True, exist_ok=True)
    n = 32
    c = (np.arange(n) + 0.5) / n
    u, v = np.meshgrid(c, 1.0 - c)
    height = 0.5 + 0.3 * np.sin(2 * np.pi * u) * np.cos(2 * np.pi * v)
    height[8:14, 18:26] = 1.0  # a block with vertical walls: cones narrow beside it
    write_image(root / "tex/height.png", height, bits=16)
    write_image(root / "tex/depth.png", 0.5 + 0.5 * np.cos(4 * np.pi * u) * np.sin(2 * np.pi * v), bits=8)
    (root / "scene.toml").write_text(text)
    return root / "scene.toml"


def outputs_of(out: Path) -> dict[str, bytes]:
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and not p.name.startswith(".") and ".bumptool-cache" not in p.parts
            and p.name != "build-report.json"}


def steps_of(report: dict) -> dict[str, dict]:
    return {s["id"]: s for s in report["steps"]}


def cli_cone(cli, tmp: Path, source: Path, *flags: str) -> bytes:
    """The bytes ``bumptool cone SOURCE -o X.png FLAGS`` writes."""
    out = tmp / f"cli-{len(list(tmp.glob('cli-*')))}.png"
    r = cli("cone", str(source), "-o", str(out), *flags)
    assert r.code == 0, r.err
    return out.read_bytes()


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """One serial build shared by the read-only checks."""
    root = tmp_path_factory.mktemp("cone-scene")
    scene = make_scene(root)
    report = build_scene(scene, jobs=1)
    assert report["ok"], report["failed"]
    return scene, report


def test_cone_step_writes_the_cone_commands_bytes(built, cli, tmp_path):
    """Each cone step's file is byte for byte what `bumptool cone` writes for the material's height and depth."""
    scene, r = built
    out = scene.parent / "out"
    steps = steps_of(r)
    assert CONE_STEPS <= set(steps) and "cone:plain" not in steps  # no cone key, no cone step
    assert all(steps[s]["status"] == "ran" and steps[s]["outputs"] == [f"textures/{s[5:]}_cone.png"]
               for s in CONE_STEPS)
    height, depth = scene.parent / "tex/height.png", scene.parent / "tex/depth.png"
    assert (out / "textures/stone_cone.png").read_bytes() == cli_cone(cli, tmp_path, height, "--conservative",
                                                                      "--depth", "0.04")
    # a depth map (white = deep) is `bumptool cone --invert`, at the material's depth_scale
    assert (out / "textures/worn_cone.png").read_bytes() == cli_cone(cli, tmp_path, depth, "--relaxed",
                                                                     "--depth", "0.03", "--invert")
    assert (out / "textures/odd_cone.png").read_bytes() == (out / "textures/stone_cone.png").read_bytes()
    relaxed = cli_cone(cli, tmp_path, height, "--relaxed", "--depth", "0.04")
    assert relaxed != (out / "textures/stone_cone.png").read_bytes()  # the mode reaches the bake


def test_preview_steps_by_the_file_and_says_so(built):
    """The preview of a cone technique reads the material's cone map (report: its path); without one, it bakes."""
    scene, r = built
    steps = steps_of(r)
    stone = steps["preview:stone"]["results"]["techniques"]["cone"]["cone_map"]
    assert stone["source"] == "textures/stone_cone.png" and stone["mode"] == "conservative"
    worn = steps["preview:worn"]["results"]["techniques"]["relaxed-cone"]["cone_map"]
    assert worn["source"] == "textures/worn_cone.png" and worn["mode"] == "relaxed"
    # no cone key: baked on the fly, as before
    assert steps["preview:plain"]["results"]["techniques"]["cone"]["cone_map"]["source"] == "baked"
    # relaxed-cone with a conservative map: the map is written, the preview bakes the relaxed one it steps by
    odd = steps["preview:odd"]
    assert odd["results"]["techniques"]["relaxed-cone"]["cone_map"] == {
        **odd["results"]["techniques"]["relaxed-cone"]["cone_map"], "source": "baked", "mode": "relaxed"}
    assert "relaxed-cone bakes its relaxed map on the fly (the material's cone map is conservative)" in \
        odd["notes"]["cone map"]
    assert "steps by textures/stone_cone.png" in steps["preview:stone"]["notes"]["cone map"]
    report = json.loads((scene.parent / "out/build-report.json").read_text())
    assert steps_of(report)["preview:stone"]["results"]["techniques"]["cone"]["cone_map"]["source"] == \
        "textures/stone_cone.png"


def test_file_and_on_the_fly_previews_agree(built):
    """The same material previewed with and without its cone map renders the same image (the maps are one bake)."""
    scene, _ = built
    out = scene.parent / "out"
    # plain and stone are one height at one depth; stone steps by textures/stone_cone.png, plain bakes its own
    assert (out / "previews/stone/cone.png").read_bytes() == (out / "previews/plain/cone.png").read_bytes()


def test_rebuild_skips_restores_and_rebakes(cli, tmp_path):
    """Nothing changed: up to date. A new folder on the same cache: restored. Depth, height or mode: baked again."""
    scene = make_scene(tmp_path)
    cache = tmp_path / "cache"
    first = build_scene(scene, jobs=1, cache_dir=cache)
    assert first["ok"] and CONE_STEPS <= set(first["ran"])
    again = build_scene(scene, jobs=1, cache_dir=cache)
    assert again["ran"] == [] and {s["id"] for s in again["skipped"]} >= CONE_STEPS

    r = cli("build", str(scene), "-o", str(tmp_path / "other"), "--cache", str(cache), "-j", "1", "--json")
    assert r.code == 0, r.err
    report = json.loads(r.out.splitlines()[-1])
    assert report["ran"] == [] and {s: steps_of(report)[s]["status"] for s in CONE_STEPS} == dict.fromkeys(
        CONE_STEPS, "restored")
    assert outputs_of(tmp_path / "other") == outputs_of(tmp_path / "out")

    old = (tmp_path / "out/textures/stone_cone.png").read_bytes()
    scene.write_text(SCENE.replace('depth = 0.04\ncone = "conservative"', 'depth = 0.02\ncone = "conservative"', 1))
    r = build_scene(scene, jobs=1, cache_dir=cache)
    assert set(r["ran"]) == {"normal:stone", "pack:stone", "cone:stone", "preview:stone"}
    new = (tmp_path / "out/textures/stone_cone.png").read_bytes()
    assert new != old and new == cli_cone(cli, tmp_path, tmp_path / "tex/height.png", "--conservative",
                                          "--depth", "0.02")
    scene.write_text(SCENE.replace('depth = 0.04\ncone = "conservative"', 'depth = 0.04\ncone = "relaxed"', 1))
    r = build_scene(scene, jobs=1, cache_dir=cache)
    assert "cone:stone" in r["ran"] and not set(r["ran"]) & {"cone:worn", "cone:odd", "normal:stone"}
    assert (tmp_path / "out/textures/stone_cone.png").read_bytes() == cli_cone(
        cli, tmp_path, tmp_path / "tex/height.png", "--relaxed", "--depth", "0.04")
    # stone's cone technique steps by conservative cones: it no longer reads the (relaxed) file
    assert steps_of(r)["preview:stone"]["results"]["techniques"]["cone"]["cone_map"]["source"] == "baked"

    write_image(tmp_path / "tex/depth.png", np.full((32, 32), 0.25), bits=8)
    r = build_scene(scene, jobs=1, cache_dir=cache)
    assert set(r["ran"]) == {"normal:worn", "pack:worn", "cone:worn", "preview:worn"}


def test_parallel_build_is_byte_identical(built, tmp_path):
    """-j 2 (process pool) writes the same cone maps and previews as the serial build."""
    scene, _ = built
    r = build_scene(scene, out_dir=tmp_path / "j2", jobs=2, cache_dir=tmp_path / "c")
    assert r["ok"] and len(r["ran"]) == len(r["steps"])
    serial = outputs_of(scene.parent / "out")
    assert {f"textures/{s[5:]}_cone.png" for s in CONE_STEPS} <= set(serial)
    assert outputs_of(tmp_path / "j2") == serial


@pytest.mark.parametrize(("value", "expected"), [
    ('"wide"', f"line 8: materials.stone.cone: unknown value 'wide'; expected one of {', '.join(CONE_MODES)}"),
    ("true", "line 8: materials.stone.cone: expected a string, found True"),
])
def test_bad_cone_value_is_one_line(cli, tmp_path, value, expected):
    """cone = "wide" (or not a string): one line naming the scene file, the line and the key; exit 1, nothing built."""
    scene = make_scene(tmp_path, SCENE.replace('cone = "conservative"', f"cone = {value}", 1))
    r = cli("build", str(scene), "-j", "1")
    assert r.code == 1 and r.out == ""
    assert r.err.strip().splitlines() == [r.err.strip()] and "Traceback" not in r.err
    assert r.err.startswith(f"bumptool: error: {scene}: ") and expected in r.err
    assert not (tmp_path / "out").exists()


def test_cone_without_a_relief_is_one_line(cli, tmp_path):
    """A cone key on a material with no height or depth map is refused at its line, naming the material."""
    (tmp_path / "tex").mkdir()
    write_image(tmp_path / "tex/n.png", np.full((8, 8, 3), 0.5), bits=8)
    scene = tmp_path / "scene.toml"
    scene.write_text('[materials.metal]\nnormal = "tex/n.png"\ntechnique = "normal"\ncone = "relaxed"\n')
    r = cli("build", str(scene), "-j", "1")
    assert r.code == 1 and "Traceback" not in r.err
    assert r.err.strip().splitlines() == [r.err.strip()]
    assert r.err.startswith(f"bumptool: error: {scene}: line 4: materials.metal.cone: ")
    assert "needs a height map" in r.err
    assert not (tmp_path / "out").exists()


def test_sample_scene_writes_each_cone_map_once():
    """samples/scene.toml: bricks_cone and sine_relaxed_cone each get a cone step their preview steps by."""
    from bumptool.names import CONE_TECHNIQUE_MODE
    from bumptool.pipeline.plan import make_plan
    from bumptool.pipeline.scene import load_scene

    scene = load_scene(Path(__file__).resolve().parents[1] / "samples" / "scene.toml")
    steps = make_plan(scene, Path("/nonexistent/out")).by_id()
    cones = {sid for sid in steps if sid.startswith("cone:")}
    assert cones == {f"cone:{m.name}" for m in scene.materials.values() if m.technique in CONE_TECHNIQUE_MODE}
    for sid in cones:
        m = scene.materials[sid[5:]]
        assert steps[sid].options["mode"] == m.cone == CONE_TECHNIQUE_MODE[m.technique]
        assert steps[f"preview:{m.name}"].deps["cone"] == sid
