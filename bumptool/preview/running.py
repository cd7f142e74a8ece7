"""Running the preview: every requested technique rendered, measured and written with a contact sheet and
``report.json`` (:func:`render_preview`)."""

from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path

import numpy as np

from bumptool import progress
from bumptool.errors import BumptoolError, UsageError
from bumptool.names import CONE_TECHNIQUES, LAYERED_TECHNIQUES, PARALLAX_TECHNIQUES, SHADINGS
from bumptool.preview.defaults import (
    CONE_SEARCH_TEXELS,
    DEFAULT_DISTANCE,
    DEFAULT_LIGHT,
    MAX_SIZE,
    MAX_TILE,
)
from bumptool.preview.inputs import load_textures
from bumptool.preview.measuring import compare_rules, measure
from bumptool.preview.options import PreviewOptions, parse_layers, parse_size, parse_techniques


def _crop_to(tiles, mask, margin: int = 4):
    """Crop every sheet tile to the bounding box of the covered pixels (plus a margin)."""
    rows = np.nonzero(mask.any(axis=1))[0]
    cols = np.nonzero(mask.any(axis=0))[0]
    if rows.size == 0:
        return tiles
    r0, r1 = max(rows[0] - margin, 0), min(rows[-1] + margin + 1, mask.shape[0])
    c0, c1 = max(cols[0] - margin, 0), min(cols[-1] + margin + 1, mask.shape[1])
    return [(title, sub, img[r0:r1, c0:c1]) for title, sub, img in tiles]


HEAT_TECHNIQUES = PARALLAX_TECHNIQUES + CONE_TECHNIQUES
"""Techniques that shift the UV, and so get an error heat map."""
DEFAULTS = PreviewOptions()
"""The preview's defaults (a square, every technique)."""


def render_preview(out_dir, options: PreviewOptions = DEFAULTS) -> dict:
    """Render the preview of every requested technique into ``out_dir``.

    Writes ``<technique>.png`` (8-bit RGBA, transparent background),
    ``<technique>_error.png`` for each parallax and cone technique where errors are
    measured (texel error vs the reference with its colour bar, see
    :func:`bumptool.preview.heat.heat_figure`), ``sheet.png`` (labelled contact
    sheet: the renders, then the heat maps; tiles cropped to the surface's
    bounding box and fitted to ``options.tile`` pixels) and ``report.json``.
    Nothing is measured (``error_texels`` None, ``error_absent`` says why, no
    heat maps) on a mesh, where texel distances across UV charts mean nothing,
    nor over a constant depth, where every technique is the reference. The
    exact reference is always computed (every error is measured against it);
    ``reference.png`` is written only if 'reference' is requested. A mesh
    preview's default light rakes and its default material is plain grey.

    Parameters
    ----------
    out_dir : folder, created if missing.
    options : the textures, techniques and scene (:class:`bumptool.preview.options.PreviewOptions`;
        docs/preview.md).

    Returns a JSON-safe dict with "outputs", "warnings", "techniques" (the
    per-technique report; layered techniques also get "layer_rules": error and
    cost under the 'seed' and 'auto' rules and the one asked for), "scene" and "textures".
    """
    from bumptool.fileio import write_bytes_atomic
    from bumptool.images import write_image
    from bumptool.preview.heat import heat_figure
    from bumptool.preview.render import render_technique, warm_up
    from bumptool.preview.report import HEAT_MAX_TEXELS
    from bumptool.preview.scene import square_gbuffer
    from bumptool.preview.sheet import caption, heat_caption, heat_tile, preview_sheet

    o = options
    packed, height, normal, diffuse, mesh = o.packed, o.height, o.normal, o.diffuse, o.mesh
    depth, alpha, convention, invert = o.depth, o.alpha, o.convention, o.invert
    techniques, layers, target_texels, shading = o.techniques, o.layers, o.target_texels, o.shading
    size, tilt, fov, distance, light = o.size, o.tilt, o.fov, o.distance, o.light
    cone, cone_steps, cone_searches = o.cone, o.cone_steps, o.cone_searches
    if not (isinstance(o.tile, int) and 16 <= o.tile <= MAX_TILE):
        raise UsageError(f"--tile must be in 16..{MAX_TILE} pixels, got {o.tile}")
    names = parse_techniques(techniques)
    layer_rule = parse_layers(layers)
    if shading not in SHADINGS:
        raise UsageError(f"--shading: expected one of {', '.join(SHADINGS)}, got {shading!r}")
    width, height_px = parse_size(size)
    if not (1 <= width <= MAX_SIZE and 1 <= height_px <= MAX_SIZE):
        raise UsageError(f"--size: {width}x{height_px} is out of range (1..{MAX_SIZE}; the G-buffer takes "
                         f"about 64 bytes a pixel)")
    if not (math.isfinite(target_texels) and target_texels > 0):
        raise UsageError(f"--target-texels must be positive, got {target_texels}")
    if not (0.0 < fov < 180.0):
        raise UsageError(f"--fov must be in (0, 180) degrees, got {fov}")
    out = Path(out_dir)
    planned = {(out / f).resolve() for f in ["sheet.png", "report.json"] + [f"{n}.png" for n in names]
               + [f"{n}_error.png" for n in names if n in HEAT_TECHNIQUES and mesh is None]}
    if not (isinstance(cone_steps, int) and 1 <= cone_steps <= 4096):
        raise UsageError(f"--cone-steps must be in 1..4096, got {cone_steps}")
    if not (isinstance(cone_searches, int) and 0 <= cone_searches <= 24):
        raise UsageError(f"--cone-searches must be in 0..24, got {cone_searches}")
    for source in (packed, height, normal, diffuse, mesh, cone):
        if source is not None and Path(source).resolve() in planned:
            raise UsageError("the preview would overwrite this input; choose another -o", source)
    tex, info, warnings = load_textures(packed=packed, height=height, normal=normal, diffuse=diffuse,
                                        depth=depth, alpha=alpha, convention=convention, invert=invert)
    from bumptool.preview.cones import ensure_cones

    cone_info = ensure_cones(tex, names, cone)
    if out.exists() and not out.is_dir():
        raise BumptoolError("output exists and is not a folder", out)
    light = None if light is None else tuple(float(x) for x in light)
    absent = None  # why nothing is measured, if so
    if distance is not None and not (math.isfinite(distance) and distance > 0.0):
        raise UsageError(f"--distance must be positive, got {distance}")
    if mesh is not None:
        from bumptool.preview.inputs import neutral_diffuse
        from bumptool.preview.mesh import mesh_gbuffer

        gbuf, scene = mesh_gbuffer(mesh, width, height_px, fov=fov, tilt=tilt, light=light, distance=distance)
        warnings.extend(scene.pop("warnings", []))
        light = tuple(scene.pop("light"))
        if diffuse is None:
            tex.diffuse = neutral_diffuse(tex.depth.shape[1], tex.depth.shape[0])
        absent = ("a mesh preview: the relief is marched in each pixel's tangent plane while the UV layout is "
                  "curved, cut into charts and scaled per triangle, so a distance in texels from the reference "
                  "is no distance on the surface; fetches and time are reported")
    else:
        if not (-90.0 < tilt < 90.0):
            raise UsageError(f"--tilt must be in (-90, 90) degrees for the square, got {tilt}")
        distance = DEFAULT_DISTANCE if distance is None else distance
        light = DEFAULT_LIGHT if light is None else light
        gbuf = square_gbuffer(width, height_px, fov=fov, tilt=tilt, distance=distance, light=light,
                              aspect=tex.depth.shape[1] / tex.depth.shape[0])
        from bumptool.preview.scene import half_extents

        scene = {"kind": "square", "tilt": tilt, "distance": distance,
                 "half_extents": list(half_extents(tex.depth.shape[1] / tex.depth.shape[0]))}
    made_dir = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise BumptoolError(f"cannot create the output folder: {e.strerror or e}", out) from None
    compile_s = warm_up()
    scene.update({"size": [width, height_px], "fov": fov, "light": list(light)})
    if not gbuf.mask.any():
        warnings.append("the surface covers no pixel of the image")
    if absent is None and float(tex.depth.max()) == float(tex.depth.min()):
        absent = ("the depth is constant (no relief given): every technique samples the reference's UV, so "
                  "there is no error to measure")
    opts = {"layers": layer_rule, "target_texels": target_texels, "shading": shading, "cone_steps": cone_steps,
            "cone_searches": cone_searches}
    reference = render_technique("reference", gbuf, tex, **opts)
    outputs: list[str] = []
    try:
        report: dict = {}
        tiles, heats = [], []
        tw, th = tex.depth.shape[1], tex.depth.shape[0]
        for name in progress.steps(names, "preview", total=len(names), unit="technique"):
            r = reference if name == "reference" else render_technique(name, gbuf, tex, **opts)
            entry, err = measure(r, reference, gbuf.mask, tw, th)
            if absent is not None:
                entry["error_texels"] = None
                entry["error_absent"] = absent
            if name in LAYERED_TECHNIQUES:
                entry["layers"] = layer_rule if isinstance(layer_rule, str) else list(layer_rule)
                if absent is None:
                    entry["layer_rules"] = compare_rules(name, r, reference, gbuf, tex, layer_rule, opts)
            if name in cone_info:
                entry["cone_map"] = cone_info[name]
                entry["cone_steps"] = cone_steps
                entry["cone_searches"] = "auto" if layer_rule == "auto" else cone_searches
                entry["cone_search_texels"] = target_texels if layer_rule == "auto" else CONE_SEARCH_TEXELS
            if name == "reference":
                entry["error_texels"] = None
                entry.pop("error_absent", None)
            report[name] = entry
            path = out / f"{name}.png"
            write_image(path, r.rgba, bits=8, colorspace="display")
            outputs.append(str(path))
            if name in HEAT_TECHNIQUES and absent is None:
                hpath = out / f"{name}_error.png"
                write_image(hpath, heat_figure(err, gbuf.mask, title=name), bits=8, colorspace="display")
                outputs.append(str(hpath))
                heats.append((name, heat_caption(entry), heat_tile(err, gbuf.mask)))
            tiles.append((name, caption(name, entry), r.rgba))
        sheet_path = out / "sheet.png"
        sheet = preview_sheet(_crop_to(tiles, gbuf.mask), _crop_to(heats, gbuf.mask), tile=o.tile)
        write_image(sheet_path, sheet, bits=8, colorspace="display")
        outputs.append(str(sheet_path))
        result = {
            "outputs": outputs + [str(out / "report.json")],
            "warnings": warnings,
            "textures": info,
            "scene": scene,
            "options": {"techniques": names,
                        "layers": opts["layers"] if isinstance(layer_rule, str) else list(layer_rule),
                        "target_texels": target_texels, "shading": shading, "cone_steps": cone_steps,
                        "cone_searches": cone_searches},
            "compile_seconds": round(compile_s, 3),
            "heat_map_max_texels": HEAT_MAX_TEXELS,
            "tile": o.tile,
            "techniques": report,
        }
        write_bytes_atomic(out / "report.json", (json.dumps(result, indent=2) + "\n").encode())
    except BaseException:
        for path in outputs:  # a failed run leaves none of its outputs behind
            Path(path).unlink(missing_ok=True)
        if made_dir:
            with contextlib.suppress(OSError):
                out.rmdir()
        raise
    return result
