"""The step kinds of a build, each a thin call into a file-level operation.

A step function takes one ``spec`` dict (made by the runner: ``inputs`` role ->
absolute path, ``outputs`` absolute paths, ``folder``, ``options``) and
returns the operation's JSON-safe result dict with ``outputs`` and
``warnings``. It runs in a worker (process pool or Dask), so it imports the
operations it calls inside the function and must be picklable by name.

* normal  -> :func:`bumptool.textures.make_normal_map`
* pack    -> :func:`bumptool.textures.make_packed`
* cone    -> :func:`bumptool.cone_files.make_cone_map` (the bytes ``bumptool cone`` writes)
* preview -> :func:`bumptool.preview.render_preview`. The preview's own
  ``report.json`` holds timings, so it is not kept: its content is in
  ``build-report.json``. A ``cone`` input is passed as ``preview --cone``.

Every step writes into its own work folder (``spec["outputs"]`` and
``spec["folder"]`` point there); the runner checks each file and only then
gives it its final name (:mod:`bumptool.pipeline.placing`).
* gltf    -> :func:`bumptool.gltf.export_gltf` (unwrap and tangents inside, as planned)
* bake    -> :func:`bumptool.bake.files.bake_files` into ``baked/<mesh>/``
* gpu     -> :func:`bumptool.compress.compress_texture` (a DDS / KTX2 of a normal map or pack)

:data:`ALGORITHMS` holds a version per kind; bump one when a step's output
changes for the same inputs and options, and every cached result of that kind
is rebuilt.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

# gltf 2: stored tangents kept when good; 3: bump/emboss heights; preview 2: W:H surface, sheet cells fit labels;
# preview 3: heat maps with a colour bar on the sheet, 384 px tiles, "—" where nothing is measured
ALGORITHMS = {"normal": 1, "pack": 1, "cone": 1, "preview": 3, "gltf": 3, "bake": 1, "gpu": 1}
"""Per-kind algorithm versions; part of every step key."""

PREVIEW_DROPPED = ("report.json",)
"""Files render_preview writes that the build does not keep (they hold timings)."""


def _relief_kwargs(o: dict) -> dict:
    kw = {"depth": o["depth"], "edges": o["edges"], "invert": o["invert"], "channel": o["channel"]}
    if o.get("kernel"):
        kw["kernel"] = o["kernel"]
    return kw


def normal_step(spec: dict) -> dict:
    """Write ``textures/<material>_normal.png`` from the material's height (or depth) map."""
    from bumptool.textures import make_normal_map

    o = spec["options"]
    Path(spec["outputs"][0]).parent.mkdir(parents=True, exist_ok=True)
    return make_normal_map(spec["inputs"]["height"], spec["outputs"][0], convention=o["convention"],
                           bits=o["bits"], **_relief_kwargs(o))


def pack_step(spec: dict) -> dict:
    """Write ``textures/<material>_packed.png``: normal RGB + depth (or height) alpha."""
    from bumptool.textures import PackOptions, make_packed

    o = spec["options"]
    Path(spec["outputs"][0]).parent.mkdir(parents=True, exist_ok=True)
    return make_packed(spec["inputs"]["height"], spec["outputs"][0], PackOptions(
        normal_path=spec["inputs"].get("normal"), alpha=o["alpha"], convention=o["convention"], bits=o["bits"],
        **_relief_kwargs(o)))


def cone_step(spec: dict) -> dict:
    """Write ``textures/<material>_cone.png``: ``bumptool cone HEIGHT --<mode> --depth S`` with the material's
    edges, channel, bits and ``--invert`` for a depth map (white = deep)."""
    from bumptool.cone_files import make_cone_map

    o = spec["options"]
    return make_cone_map(spec["inputs"]["height"], spec["outputs"][0], mode=o["mode"], depth=o["depth"],
                         edges=o["edges"], invert=o["invert"], bits=o["bits"], channel=o["channel"], make_dirs=True)


def _flat_height(path: Path, like: str | None) -> None:
    """A constant heightmap (for previews of materials that bring only a normal map or a colour)."""
    import numpy as np

    from bumptool.images import read_image, write_image

    w = h = 64
    if like is not None:
        img = read_image(like)
        h, w = img.height, img.width
    write_image(path, np.ones((h, w), dtype=np.float32), bits=8)


def _inverted_height(src: str, path: Path, channel: str) -> None:
    """Height = 1 - depth, for a material given as a depth map (white = deep)."""
    from bumptool.images import read_height, write_image

    h, img = read_height(src, channel=channel)
    write_image(path, 1.0 - h, bits=16 if img.bits > 8 else 8)


def preview_step(spec: dict) -> dict:
    """Render ``previews/<material>/<technique>.png`` (+ error maps and a sheet) for the planned techniques.

    ``spec["folder"]`` is a fresh folder inside the step's work folder; the
    runner checks every file and then moves each to its final name.
    """
    from bumptool.preview import PreviewOptions, render_preview

    o = spec["options"]
    inp = spec["inputs"]
    final = Path(spec["folder"])
    final.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(spec.get("work_dir") or final.parent) / "preview-inputs"
    try:
        scratch.mkdir()
        kw: dict = {"diffuse": inp.get("diffuse"), "techniques": tuple(o["techniques"]), "size": o["size"],
                    "tilt": o["tilt"], "convention": o["convention"]}
        if "cone" in inp:
            kw["cone"] = inp["cone"]
        if "packed" in inp:
            kw["packed"] = inp["packed"]
        else:
            kw.update(depth=o.get("depth"), normal=inp.get("normal"))
            if "height" in inp and o.get("flip_height"):
                kw["height"] = str(scratch / "height.png")
                _inverted_height(inp["height"], Path(kw["height"]), "auto")
            elif "height" in inp:
                kw["height"] = inp["height"]
            else:
                kw["height"] = str(scratch / "flat.png")
                _flat_height(Path(kw["height"]), inp.get("normal"))
        result = render_preview(final, PreviewOptions(**kw))
        for name in PREVIEW_DROPPED:
            (final / name).unlink(missing_ok=True)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    result = dict(result)
    result["outputs"] = sorted(str(p) for p in final.iterdir() if p.is_file())
    result.pop("textures", None)  # names scratch files
    if "cone" in inp:  # the cone map is one of the build's outputs: named as in the report's outputs
        rel = Path(os.path.relpath(inp["cone"], spec.get("out_dir") or ".")).as_posix()
        for entry in result.get("techniques", {}).values():
            if entry.get("cone_map", {}).get("source") == str(inp["cone"]):
                entry["cone_map"] = {**entry["cone_map"], "source": rel}
    return result


def gltf_step(spec: dict) -> dict:
    """Write ``meshes/<mesh>.glb`` with the material's textures; unwrap/tangents as the plan says."""
    from bumptool.gltf import export_gltf
    from bumptool.mesh_job import GLTF

    o = spec["options"]
    inp = spec["inputs"]
    Path(spec["outputs"][0]).parent.mkdir(parents=True, exist_ok=True)
    kw = {"normal_map": inp.get("normal_map"), "packed": inp.get("packed"), "base_color": inp.get("base_color"),
          "height": inp.get("height"), "unwrap": o["unwrap"]}
    if "weighting" in o:
        kw["weighting"] = o["weighting"]
    if "technique" in o:  # parallax, bump, emboss: the relief record in the glTF extras
        kw.update(technique=o["technique"], depth=o["depth"], alpha=o["alpha"])
    if "invert" in o:  # bump/emboss read the material's height (or depth) map directly
        kw.update(invert=o["invert"], channel=o["channel"])
    return export_gltf(inp["mesh"], spec["outputs"][0], GLTF.but(**kw))


def bake_step(spec: dict) -> dict:
    """Write ``baked/<mesh>/low.glb`` and its maps: HIGH baked onto the mesh (``bumptool bake``)."""
    from bumptool.bake.files import bake_files
    from bumptool.bake.options import BakeOptions

    o = spec["options"]
    inp = spec["inputs"]
    folder = Path(spec["outputs"][0]).parent
    res = bake_files(inp["high"], inp["low"], folder, BakeOptions(maps=tuple(o["maps"]), size=o["size"],
                                                                 unwrap=o["unwrap"]))
    res["outputs"] = sorted(res["outputs"])
    return res


def gpu_step(spec: dict) -> dict:
    """Write ``textures/<material>_<texture>.<format>.<container>``: the map's mip chain, block-compressed."""
    from bumptool.compress import CompressOptions, compress_texture

    o = spec["options"]
    return compress_texture(spec["inputs"]["map"], spec["outputs"][0],
                            CompressOptions(fmt=o["format"], mips=o["mips"], quality=o["quality"]))


STEP_FUNCTIONS = {"normal": normal_step, "pack": pack_step, "cone": cone_step, "preview": preview_step,
                  "gltf": gltf_step, "bake": bake_step, "gpu": gpu_step}
"""kind -> step function; the runner's default."""
