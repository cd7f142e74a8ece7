"""CPU preview of every technique of the seed notes, each measured against an exact reference.

:func:`render_preview` renders the default scene (a textured square, see
:mod:`bumptool.preview.scene`) or a mesh under each technique and writes
``<technique>.png``, ``<technique>_error.png`` (parallax techniques),
``sheet.png`` and ``report.json`` into a folder. The pieces are public for
the bench and the tests: :mod:`~bumptool.preview.sampler` (the one bilinear
sampler), :mod:`~bumptool.preview.techniques`, :mod:`~bumptool.preview.reference`
(the exact ray/heightfield hit), :mod:`~bumptool.preview.render` (the compiled
kernel), :mod:`~bumptool.preview.report`. Importing this package does not
import numba (the compiled modules load when a render starts).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from pathlib import Path

import numpy as np

from bumptool.conventions import DEFAULT_DEPTH
from bumptool.errors import BumptoolError, UsageError
from bumptool.names import LAYERED_TECHNIQUES, PARALLAX_TECHNIQUES, SHADINGS
from bumptool.names import PREVIEW_TECHNIQUES as TECHNIQUES
from bumptool.preview.defaults import (
    DEFAULT_DISTANCE,
    DEFAULT_FOV,
    DEFAULT_LIGHT,
    DEFAULT_SIZE,
    DEFAULT_TARGET_TEXELS,
    DEFAULT_TILT,
    MAX_DEPTH,
    MAX_LAYERS,
    MAX_SIZE,
)

__all__ = ["render_preview", "load_textures", "default_diffuse", "parse_techniques", "parse_layers",
           "measure", "TECHNIQUES", "PARALLAX_TECHNIQUES", "SHADINGS"]


def parse_techniques(techniques) -> list[str]:
    """Technique names from a list / comma-separated string; 'all' means every one, in sheet order."""
    if isinstance(techniques, str):
        techniques = [techniques]
    names: list[str] = []
    for item in techniques:
        for name in str(item).split(","):
            name = name.strip().lower()
            if not name:
                continue
            if name == "all":
                names.extend(TECHNIQUES)
            elif name in TECHNIQUES:
                names.append(name)
            else:
                raise UsageError(f"--technique: unknown technique {name!r}; expected 'all' or some of "
                                 + ", ".join(TECHNIQUES))
    if not names:
        raise UsageError("--technique: no technique given")
    return [t for t in TECHNIQUES if t in set(names)]


def parse_layers(layers) -> str | tuple[int, int]:
    """'seed', 'auto' or 'MIN,MAX' (1 <= MIN <= MAX <= MAX_LAYERS) -> 'seed' | 'auto' | (MIN, MAX)."""
    if isinstance(layers, tuple):
        lo, hi = layers
    else:
        text = str(layers).strip().lower()
        if text in ("seed", "auto"):
            return text
        try:
            lo, hi = (int(x) for x in text.split(","))
        except ValueError:
            raise UsageError(f"--layers: expected seed, auto or MIN,MAX, got {layers!r}") from None
    if not (1 <= lo <= hi <= MAX_LAYERS):
        raise UsageError(f"--layers: need 1 <= MIN <= MAX <= {MAX_LAYERS}, got {lo},{hi}")
    return int(lo), int(hi)


def default_diffuse(width: int, height: int) -> np.ndarray:
    """(H, W, 3) float32 neutral grey (0.6) with a faint darker grid every 1/8 of the texture."""
    out = np.full((height, width, 3), 0.6, np.float32)
    lw = max(1, width // 256)
    lh = max(1, height // 256)
    cols = (np.arange(width) % max(width // 8, 1)) < lw
    rows = (np.arange(height) % max(height // 8, 1)) < lh
    out[:, cols] = 0.45
    out[rows, :] = 0.45
    return out


def load_textures(*, packed=None, height=None, normal=None, diffuse=None, depth=None, alpha=None,
                  convention=None):
    """Read the preview's inputs into a :class:`~bumptool.preview.render.Textures`.

    packed : RGBA pack (normal RGB + depth alpha) from ``bumptool pack``; or
    height (+ normal) : a heightmap (white = high) and optionally a normal map
        (without one, normals come from the height by ``height_to_normal``).
    depth : S in UV units; default the pack's ``bumptool:depth`` metadata, else 0.05.
    alpha : 'depth' | 'height', how the pack's alpha is read; default its metadata, else 'depth'.
    convention : 'opengl' | 'directx' normal map; default the file's metadata, else 'opengl'.

    Returns (Textures, info dict, warnings list). Raises BumptoolError naming the file.
    """
    from bumptool.conventions import check_alpha_mode, check_convention, decode_normals
    from bumptool.images import read_height, read_image
    from bumptool.preview.render import Textures

    warnings: list[str] = []
    if (packed is None) == (height is None):
        raise UsageError("give a packed texture, or --height (with optional --normal), not both")
    if packed is not None and normal is not None:
        raise UsageError("--normal goes with --height; a packed texture already holds the normal map")
    if packed is None and alpha is not None:
        raise UsageError("--alpha says how a packed texture's alpha is read; it does not apply to --height")
    meta: dict = {}
    if packed is not None:
        img = read_image(packed)
        if img.nchannels != 4:
            raise BumptoolError(f"a packed texture needs RGBA (normal + depth alpha), found {img.nchannels} "
                                "channels (use --height H --normal N for separate files)", packed)
        meta = img.metadata
        alpha_mode = check_alpha_mode(alpha or meta.get("alpha") or "depth")
        conv = check_convention(convention or meta.get("convention") or "opengl")
        a = img.pixels[..., 3]
        d = a if alpha_mode == "depth" else 1.0 - a
        normals = decode_normals(img.pixels[..., :3], convention=conv)
        source = {"packed": os.fspath(packed)}
    else:
        h, himg = read_height(height)
        d = 1.0 - h
        alpha_mode = None
        if normal is not None:
            nimg = read_image(normal)
            if nimg.nchannels < 3:
                raise BumptoolError(f"a normal map needs RGB, found {nimg.nchannels} channels", normal)
            meta = nimg.metadata
            conv = check_convention(convention or meta.get("convention") or "opengl")
            normals = decode_normals(nimg.pixels[..., :3], convention=conv)
            if normals.shape[:2] != d.shape:
                warnings.append(f"normal map is {normals.shape[1]}x{normals.shape[0]} but the height is "
                                f"{d.shape[1]}x{d.shape[0]}; each is sampled at its own resolution")
        else:
            conv = "opengl"
            normals = None
        source = {"height": os.fspath(height), "normal": None if normal is None else os.fspath(normal)}
    if depth is None:
        try:
            depth = float(meta["depth"]) if "depth" in meta else DEFAULT_DEPTH
        except ValueError:
            depth = DEFAULT_DEPTH
            warnings.append(f"unreadable bumptool:depth metadata {meta['depth']!r}; using {DEFAULT_DEPTH}")
    depth = float(depth)
    if not (math.isfinite(depth) and 0.0 < depth <= MAX_DEPTH):
        raise UsageError(f"--depth must be in (0, {MAX_DEPTH:g}] (a fraction of the texture width), got {depth:g}")
    d = np.ascontiguousarray(d, np.float32)
    outside = int(np.count_nonzero((d < 0.0) | (d > 1.0)))
    if outside:
        warnings.append(f"{outside} depth values outside [0, 1] were clipped to it")
        d = np.clip(d, 0.0, 1.0)
    if normals is None:
        from bumptool.heightfield import height_to_normal

        normals = height_to_normal(1.0 - d, depth=depth)
    if diffuse is not None:
        dimg = read_image(diffuse)
        px = dimg.pixels
        rgb = np.repeat(px[..., :1], 3, axis=-1) if px.shape[2] < 3 else px[..., :3]
        diff = np.ascontiguousarray(rgb, np.float32)
        source["diffuse"] = os.fspath(diffuse)
    else:
        diff = default_diffuse(d.shape[1], d.shape[0])
    info = {"depth": depth, "alpha": alpha_mode, "convention": conv, "width": int(d.shape[1]),
            "height": int(d.shape[0]), "sources": source}
    return Textures(d, np.ascontiguousarray(normals, np.float32), diff, depth), info, warnings


def measure(rendered, reference, mask, width: int, height: int) -> dict:
    """Report entry for one technique: error stats vs ``reference``, fetches, NaNs, speed."""
    from bumptool.preview.report import error_stats, error_texels

    err = error_texels(rendered.uv, reference.uv, mask, width, height)
    stats = error_stats(err, mask)
    fetch = rendered.fetches[mask]
    pixels = mask.shape[0] * mask.shape[1]
    nan_colour = int(np.count_nonzero(~np.isfinite(rendered.rgba[mask])))
    entry = {
        "error_texels": stats,
        "nan": int(stats["nan"]) + nan_colour,
        "fetches_per_pixel": {"mean": round(float(fetch.mean()), 4) if fetch.size else 0.0,
                              "max": int(fetch.max()) if fetch.size else 0},
        "seconds": round(rendered.seconds, 6),
        "ms_per_mpix": round(rendered.seconds * 1e3 / (pixels / 1e6), 3),
        "covered_pixels": int(mask.sum()),
    }
    return entry, err


def _parse_size(size) -> tuple[int, int]:
    if isinstance(size, int):
        return size, size
    if isinstance(size, (tuple, list)):
        return int(size[0]), int(size[1])
    text = str(size).lower()
    try:
        parts = [int(x) for x in text.split("x")]
    except ValueError:
        raise UsageError(f"--size: expected W or WxH, got {size!r}") from None
    if len(parts) == 1:
        return parts[0], parts[0]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise UsageError(f"--size: expected W or WxH, got {size!r}")


def _rule_summary(entry: dict) -> dict:
    e = entry["error_texels"]
    return {"mean": e["mean"], "p99": e["p99"], "over_1_texel": e["over_1_texel"], "nan": entry["nan"],
            "fetches_mean": entry["fetches_per_pixel"]["mean"], "fetches_max": entry["fetches_per_pixel"]["max"],
            "ms_per_mpix": entry["ms_per_mpix"]}


def _compare_rules(name, rendered, reference, gbuf, tex, layer_rule, opts) -> dict:
    """What the 'seed' and 'auto' layer rules (and the one asked for) cost and achieve for one technique."""
    from bumptool.preview.render import render_technique

    h, w = tex.depth.shape
    key = layer_rule if isinstance(layer_rule, str) else "{},{}".format(*layer_rule)
    out = {key: _rule_summary(measure(rendered, reference, gbuf.mask, w, h)[0])}
    for rule in ("seed", "auto"):
        if rule not in out:
            r = render_technique(name, gbuf, tex, **dict(opts, layers=rule))
            out[rule] = _rule_summary(measure(r, reference, gbuf.mask, w, h)[0])
    return out


def _crop_to(tiles, mask, margin: int = 4):
    """Crop every sheet tile to the bounding box of the covered pixels (plus a margin)."""
    rows = np.nonzero(mask.any(axis=1))[0]
    cols = np.nonzero(mask.any(axis=0))[0]
    if rows.size == 0:
        return tiles
    r0, r1 = max(rows[0] - margin, 0), min(rows[-1] + margin + 1, mask.shape[0])
    c0, c1 = max(cols[0] - margin, 0), min(cols[-1] + margin + 1, mask.shape[1])
    return [(title, sub, img[r0:r1, c0:c1]) for title, sub, img in tiles]


def render_preview(out_dir, *, packed=None, height=None, normal=None, diffuse=None, techniques=("all",),
                   depth=None, alpha=None, layers="seed", size=DEFAULT_SIZE, tilt=DEFAULT_TILT,
                   shading="seed", mesh=None, fov=DEFAULT_FOV, distance=None,
                   light=DEFAULT_LIGHT, target_texels=DEFAULT_TARGET_TEXELS, convention=None) -> dict:
    """Render the preview of every requested technique into ``out_dir``.

    Writes ``<technique>.png`` (8-bit RGBA, transparent background),
    ``<technique>_error.png`` for each parallax technique (texel error vs the
    reference, see :func:`bumptool.preview.report.heat_map`), ``sheet.png``
    (labelled contact sheet, tiles cropped to the surface's bounding box) and
    ``report.json``. The exact reference is always
    computed (every error is measured against it); ``reference.png`` is
    written only if 'reference' is requested.

    Parameters
    ----------
    out_dir : folder, created if missing.
    packed, height, normal, diffuse, depth, alpha, convention : see :func:`load_textures`.
    techniques : names from :data:`TECHNIQUES` or 'all'.
    layers : 'seed' | 'auto' | 'MIN,MAX' (see docs/preview.md); target_texels for 'auto'.
    size : W, (W, H) or 'WxH' pixels. tilt, fov (degrees), distance, light (world xyz): the scene
        (docs/preview.md); distance None = 3 for the square, framing the bounding sphere for a mesh.
    shading : 'seed' (the notes' fragment shader) or 'blinn-phong'.
    mesh : a mesh file with UVs (tangents computed if the file has none) rendered instead of
        the square (:mod:`bumptool.preview.mesh`).

    Returns a JSON-safe dict with "outputs", "warnings", "techniques" (the
    per-technique report; layered techniques also get "layer_rules": error and
    cost under the 'seed' and 'auto' rules and the one asked for), "scene" and "textures".
    """
    from bumptool.fileio import write_bytes_atomic
    from bumptool.images import write_image
    from bumptool.preview.render import render_technique, warm_up
    from bumptool.preview.report import HEAT_MAX_TEXELS, contact_sheet, heat_map
    from bumptool.preview.scene import square_gbuffer

    names = parse_techniques(techniques)
    layer_rule = parse_layers(layers)
    if shading not in SHADINGS:
        raise UsageError(f"--shading: expected one of {', '.join(SHADINGS)}, got {shading!r}")
    width, height_px = _parse_size(size)
    if not (1 <= width <= MAX_SIZE and 1 <= height_px <= MAX_SIZE):
        raise UsageError(f"--size: {width}x{height_px} is out of range (1..{MAX_SIZE}; the G-buffer takes "
                         f"about 64 bytes a pixel)")
    if not (math.isfinite(target_texels) and target_texels > 0):
        raise UsageError(f"--target-texels must be positive, got {target_texels}")
    if not (0.0 < fov < 180.0):
        raise UsageError(f"--fov must be in (0, 180) degrees, got {fov}")
    out = Path(out_dir)
    planned = {(out / f).resolve() for f in ["sheet.png", "report.json"] + [f"{n}.png" for n in names]
               + [f"{n}_error.png" for n in names if n in PARALLAX_TECHNIQUES]}
    for source in (packed, height, normal, diffuse, mesh):
        if source is not None and Path(source).resolve() in planned:
            raise UsageError("the preview would overwrite this input; choose another -o", source)
    tex, info, warnings = load_textures(packed=packed, height=height, normal=normal, diffuse=diffuse,
                                        depth=depth, alpha=alpha, convention=convention)
    if out.exists() and not out.is_dir():
        raise BumptoolError("output exists and is not a folder", out)
    light = tuple(float(x) for x in light)
    if distance is not None and not (math.isfinite(distance) and distance > 0.0):
        raise UsageError(f"--distance must be positive, got {distance}")
    if mesh is not None:
        from bumptool.preview.mesh import mesh_gbuffer

        gbuf, scene = mesh_gbuffer(mesh, width, height_px, fov=fov, tilt=tilt, light=light, distance=distance)
        warnings.extend(scene.pop("warnings", []))
    else:
        if not (-90.0 < tilt < 90.0):
            raise UsageError(f"--tilt must be in (-90, 90) degrees for the square, got {tilt}")
        distance = DEFAULT_DISTANCE if distance is None else distance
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
    opts = {"layers": layer_rule, "target_texels": target_texels, "shading": shading}
    reference = render_technique("reference", gbuf, tex, **opts)
    outputs: list[str] = []
    try:
        report: dict = {}
        tiles = []
        tw, th = tex.depth.shape[1], tex.depth.shape[0]
        for name in names:
            r = reference if name == "reference" else render_technique(name, gbuf, tex, **opts)
            entry, err = measure(r, reference, gbuf.mask, tw, th)
            if name in LAYERED_TECHNIQUES:
                entry["layers"] = layer_rule if isinstance(layer_rule, str) else list(layer_rule)
                entry["layer_rules"] = _compare_rules(name, r, reference, gbuf, tex, layer_rule, opts)
            if name == "reference":
                entry["error_texels"] = None
            report[name] = entry
            path = out / f"{name}.png"
            write_image(path, r.rgba, bits=8)
            outputs.append(str(path))
            if name in PARALLAX_TECHNIQUES:
                hpath = out / f"{name}_error.png"
                write_image(hpath, heat_map(err, gbuf.mask), bits=8)
                outputs.append(str(hpath))
            if name == "reference":
                sub = "exact"
            else:
                mean = entry["error_texels"]["mean"]
                sub = f"err {mean:.2f} tx" if mean is not None else "no pixels"
            tiles.append((name, sub, r.rgba))
        sheet_path = out / "sheet.png"
        write_image(sheet_path, contact_sheet(_crop_to(tiles, gbuf.mask)), bits=8)
        outputs.append(str(sheet_path))
        result = {
            "outputs": outputs + [str(out / "report.json")],
            "warnings": warnings,
            "textures": info,
            "scene": scene,
            "options": {"techniques": names,
                        "layers": opts["layers"] if isinstance(layer_rule, str) else list(layer_rule),
                        "target_texels": target_texels, "shading": shading},
            "compile_seconds": round(compile_s, 3),
            "heat_map_max_texels": HEAT_MAX_TEXELS,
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
