"""File-level glTF export: mesh file + texture files -> .glb/.gltf (the ``gltf`` command).

Only what the scene needs goes in: UVs only when a texture uses them (and
unwrapped only when they are needed and missing), TANGENT only with a normal
texture, identical images once. A glTF/GLB input keeps its own base-colour
and normal textures unless others are given, and its own tangents when
they are good ("fix my asset": bad tangents are recomputed, with the
reason in the warnings; everything else is carried over). A glTF/GLB
whose primitives use several materials keeps them all (one primitive per
material) unless texture options are given, which make one material for
everything (with a warning).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from bumptool.conventions import DEFAULT_DEPTH, check_alpha_mode
from bumptool.errors import BumptoolError, UsageError
from bumptool.gltf.scratch import MaterialSpec, Texture, write_gltf
from bumptool.names import DEFAULT_GLTF_TECHNIQUE as DEFAULT_TECHNIQUE
from bumptool.names import GLTF_SUFFIXES, HEIGHT_ONLY_TECHNIQUES, UNWRAP_MODES
from bumptool.png import encode_png

"""Techniques that shade from the height alone: the glTF carries the relief texture, no normal texture."""


def _file_texture(path, image, pixels, label, *, keep_bytes_if) -> Texture:
    data = Path(path).read_bytes()
    if keep_bytes_if and data[:8] == b"\x89PNG\r\n\x1a\n":
        return Texture(data, "image/png", label)
    if keep_bytes_if and data[:3] == b"\xff\xd8\xff":
        return Texture(data, "image/jpeg", label)
    return Texture(encode_png(pixels, bits=8 if image.bits <= 8 else 16), "image/png", label)


def _normal_texture(path, warnings) -> Texture:
    from bumptool.images import read_image
    from bumptool.textures import read_relief_metadata

    img = read_image(path)
    if img.pixels.shape[2] < 3:
        raise BumptoolError(f"a normal map needs RGB, the file has {img.pixels.shape[2]} channel(s)", path)
    conv = read_relief_metadata(path).get("convention") or "opengl"
    rgb = img.pixels[:, :, :3].copy()
    if conv == "directx":
        rgb[:, :, 1] = 1.0 - rgb[:, :, 1]
        warnings.append(f"{path}: DirectX normal map converted to OpenGL (+Y up) for glTF")
    return _file_texture(path, img, rgb, "normal", keep_bytes_if=(img.pixels.shape[2] == 3 and conv == "opengl"))


def gltf_materials(path) -> list[dict[str, Any]]:
    """Every material of a glTF/GLB, in file order (textures as stored bytes); [] if unreadable.

    Each entry: ``name``, ``base_color_factor`` (4 floats), ``metallic``,
    ``roughness``, ``normal_scale`` and, when present and readable,
    ``base_color`` / ``normal`` (:class:`~bumptool.gltf.Texture`). Texture
    coordinates other than TEXCOORD_0, texture transforms and samplers are
    not carried over (bumptool writes one REPEAT sampler).
    """
    import pygltflib

    try:
        g = pygltflib.GLTF2().load(os.fspath(path))
    except Exception:  # noqa: BLE001 - trimesh already read it; textures are a bonus
        return []
    blob = g.binary_blob() if hasattr(g, "binary_blob") else None

    def texture(info, key):
        if info is None or info.index is None or info.index >= len(g.textures or []):
            return None
        src = g.textures[info.index].source
        if src is None or src >= len(g.images or []):
            return None
        image = g.images[src]
        data = None
        if image.bufferView is not None:
            view = g.bufferViews[image.bufferView]
            buf = g.buffers[view.buffer]
            raw = blob if buf.uri is None else (Path(path).parent / buf.uri).read_bytes()
            if raw is not None:
                data = raw[view.byteOffset or 0:(view.byteOffset or 0) + view.byteLength]
        elif image.uri and not image.uri.startswith("data:"):
            p = Path(path).parent / image.uri
            data = p.read_bytes() if p.exists() else None
        return Texture(bytes(data), image.mimeType or "image/png", key) if data else None

    out = []
    for k, mat in enumerate(g.materials or []):
        pbr = mat.pbrMetallicRoughness
        entry: dict[str, Any] = {
            "name": str(mat.name or f"material_{k}"),
            "base_color_factor": tuple(float(x) for x in (getattr(pbr, "baseColorFactor", None)
                                                          or (1.0, 1.0, 1.0, 1.0))),
            "metallic": float(1.0 if getattr(pbr, "metallicFactor", None) is None else pbr.metallicFactor),
            "roughness": float(1.0 if getattr(pbr, "roughnessFactor", None) is None else pbr.roughnessFactor),
            "normal_scale": float(1.0 if getattr(mat.normalTexture, "scale", None) is None
                                  else mat.normalTexture.scale)}
        for key, info in (("base_color", getattr(pbr, "baseColorTexture", None)), ("normal", mat.normalTexture)):
            tex = texture(info, key)
            if tex is not None:
                entry[key] = tex
        out.append(entry)
    return out


def textures_from_gltf(path) -> dict[str, Texture]:
    """Base-colour and normal textures of the first material of a glTF/GLB (bytes as stored)."""
    mats = gltf_materials(path)
    return {k: mats[0][k] for k in ("base_color", "normal") if mats and k in mats[0]}


def material_specs_from_gltf(mesh, path) -> tuple[list[MaterialSpec | None], np.ndarray] | None:
    """One :class:`MaterialSpec` per glTF material used by ``mesh``'s parts, and each face's index into them.

    None unless ``mesh.material["part_materials"]`` names more than one
    material and ``mesh.parts`` is still per face. Materials are in glTF
    index order; parts without a material map to a trailing None.
    """
    part_materials = mesh.material.get("part_materials")
    if not part_materials or mesh.parts is None or len(mesh.parts) != mesh.face_count:
        return None
    mats = gltf_materials(path)
    used = sorted({k for k in part_materials if k is not None and k < len(mats)})
    if len(used) < 2:
        return None
    specs: list[MaterialSpec | None] = []
    for k in used:
        m = mats[k]
        specs.append(MaterialSpec(name=m["name"], base_color_factor=m["base_color_factor"],
                                  base_color=m.get("base_color"), normal=m.get("normal"),
                                  normal_scale=m["normal_scale"], metallic=m["metallic"],
                                  roughness=m["roughness"]))
    slot = {k: i for i, k in enumerate(used)}
    if any(k not in slot for k in part_materials):
        specs.append(None)
    part_slot = np.array([slot.get(k, len(used)) for k in part_materials], np.int64)
    return specs, part_slot[np.asarray(mesh.parts, np.int64)]


def build_material(*, normal_map=None, height=None, packed=None, base_color=None, depth=None,
                   alpha="depth", technique=None, base_color_factor=(1.0, 1.0, 1.0, 1.0),
                   inherited: dict | None = None, invert=False,
                   channel="auto") -> tuple[MaterialSpec | None, dict[str, Any], list[str]]:
    """Read the texture files into a :class:`MaterialSpec` (None if there are no textures).

    The normal texture comes from ``normal_map``, else the RGB of ``packed``,
    else is derived from ``height`` (``heightfield.height_to_normal``). The
    relief texture (single channel, depth 0 = top unless ``alpha='height'``)
    comes from ``height``, else from the alpha of ``packed``. ``depth`` None
    takes the packed/normal file's ``bumptool:depth``, else the default.
    ``invert`` reads ``height`` as depth (white = deep), ``channel`` as in
    :func:`bumptool.images.select_channel`. The height-only techniques
    (``bump``, ``emboss``, see :data:`HEIGHT_ONLY_TECHNIQUES`) get the relief
    texture and its extras record but no derived normal texture (so no TANGENT):
    their shaders differentiate the height themselves.
    Returns (material, relief record, warnings).
    """
    from bumptool.images import read_height, read_image
    from bumptool.textures import read_relief_metadata

    warnings: list[str] = []
    alpha = check_alpha_mode(alpha)
    inherited = dict(inherited or {})
    mat = MaterialSpec(base_color_factor=tuple(base_color_factor))
    meta: dict[str, Any] = {}
    for p in (packed, normal_map):
        if p is not None:
            meta = {k: v for k, v in read_relief_metadata(p).items() if v is not None} | meta
    scale = float(depth if depth is not None else meta.get("depth", DEFAULT_DEPTH))
    if normal_map is not None:
        mat.normal = _normal_texture(normal_map, warnings)
    if packed is not None:
        img = read_image(packed)
        if img.pixels.shape[2] != 4:
            raise BumptoolError(f"a packed texture needs RGBA, the file has {img.pixels.shape[2]} channel(s)", packed)
        mat.packed_texture = _file_texture(packed, img, img.pixels, "packed", keep_bytes_if=True)
        bits = 8 if img.bits <= 8 else 16
        if mat.normal is None:
            rgb = img.pixels[:, :, :3].copy()
            if meta.get("convention") == "directx":
                rgb[:, :, 1] = 1.0 - rgb[:, :, 1]
            mat.normal = Texture(encode_png(rgb, bits=bits), "image/png", "normal")
        if height is None:
            a = img.pixels[:, :, 3]
            stored = meta.get("alpha", "depth")
            value = a if stored == alpha else 1.0 - a
            mat.relief_texture = Texture(encode_png(value, bits=bits), "image/png", alpha)
    if height is not None:
        from bumptool.heightfield import height_to_normal

        h, img = read_height(height, channel=channel)
        if invert:
            h = 1.0 - h
        bits = 8 if img.bits <= 8 else 16
        mat.relief_texture = Texture(encode_png(1.0 - h if alpha == "depth" else h, bits=bits), "image/png", alpha)
        if mat.normal is None and technique not in HEIGHT_ONLY_TECHNIQUES:
            n = height_to_normal(h, depth=scale)
            mat.normal = Texture(encode_png(np.asarray(n) * 0.5 + 0.5, bits=bits), "image/png", "normal")
    if base_color is not None:
        img = read_image(base_color)
        mat.base_color = _file_texture(base_color, img, img.pixels[:, :, : min(4, img.pixels.shape[2])],
                                       "base_color", keep_bytes_if=True)
    for key in ("base_color", "normal"):
        if getattr(mat, key) is None and key in inherited:
            setattr(mat, key, inherited[key])
    relief: dict[str, Any] = {}
    if mat.relief_texture is not None:
        relief = {"scale": scale, "scaleUnits": "uv", "convention": alpha, "channel": "r",
                  "technique": technique or DEFAULT_TECHNIQUE, "normalConvention": "opengl"}
        if mat.packed_texture is not None:
            relief["packedAlpha"] = meta.get("alpha", "depth")
        mat.relief = relief
    elif technique is not None:
        warnings.append("--technique has no effect without a height, depth or packed texture")
    return (mat if mat.has_textures else None), relief, warnings


def tangent_decision(mesh, *, stored: bool, unwrapped: bool, recompute: bool, check) -> tuple[bool, str]:
    """Whether to keep ``mesh.tangents`` and why (one line): the rule shared by ``gltf`` and ``tangents``.

    Kept only when the input had tangents (``stored``), no unwrap replaced
    its UVs, recomputation is not forced, and ``check(mesh)`` (normally
    :func:`bumptool.tangents.tangents_are_good`) says they are good.
    """
    if not stored:
        return False, "the mesh has no stored tangents"
    if unwrapped:
        return False, "the unwrap replaced the UVs, so the stored tangents no longer apply"
    if recompute:
        return False, "--recompute-tangents"
    ok, why = check(mesh)
    return ok, why


def export_gltf(mesh_path, out_path, *, normal_map=None, height=None, packed=None, base_color=None,
                depth=None, alpha="depth", technique=None, unwrap="auto", weighting="angle",
                bitangents=False, clean=False, crease_angle=None, unwrap_options: dict | None = None,
                recompute_tangents=False, invert=False, channel="auto") -> dict:
    """Write ``mesh_path`` (any mesh format, or a :class:`~bumptool.meshes.Mesh`) as glTF 2.0.

    unwrap : "auto" = only when a texture needs UVs and the mesh has none;
        "force"; "never" (a texture without UVs is then an error).
    weighting : tangent weighting, see :func:`bumptool.tangents.compute_tangents`.
    depth : relief scale in UV units; None = the packed/normal file's
        ``bumptool:depth``, else 0.05.
    recompute_tangents : recompute even when the mesh's stored tangents are
        good. Without it, stored tangents (glTF TANGENT, PLY tx ty tz tw) that
        pass :func:`bumptool.tangents.tangents_are_good` are written as they
        are ("kept"); bad ones are recomputed with a warning saying why; an
        unwrap always recomputes (the UVs changed).

    Returns a JSON-safe dict: outputs, warnings, unwrapped (bool), tangents
    ("computed" | "kept" | "none"), tangents_reason (why), uvs_written,
    vertices_in, vertices_out, faces, images, relief (the extras record),
    tangent_stats, unwrap (report), materials (count written) and, for a
    multi-material glTF input kept as such, materials_kept (their names).
    """
    import dataclasses

    from bumptool.meshes import Mesh, load_mesh
    from bumptool.tangents import mesh_with_tangents, tangents_are_good

    if unwrap not in UNWRAP_MODES:
        raise UsageError(f"unknown unwrap mode {unwrap!r}; expected one of {UNWRAP_MODES}")
    mesh = mesh_path if isinstance(mesh_path, Mesh) else load_mesh(mesh_path, clean=clean, crease_angle=crease_angle)
    src = mesh.source or "mesh"
    is_gltf = Path(mesh.source).suffix.lower() in GLTF_SUFFIXES
    multi = material_specs_from_gltf(mesh, mesh.source) if is_gltf else None
    given = [f"--{k}" for k, v in (("normal-map", normal_map), ("height", height), ("packed", packed),
                                   ("base-color", base_color)) if v is not None]
    several = None
    if multi is not None and given:
        several = (f"{src}: the input has {sum(m is not None for m in multi[0])} materials; with "
                   f"{', '.join(given)} every face gets the one material they make")
        multi = None
    inherited = textures_from_gltf(mesh.source) if is_gltf and multi is None else {}
    material, relief, warnings = build_material(
        normal_map=normal_map, height=height, packed=packed, base_color=base_color, depth=depth, alpha=alpha,
        technique=technique, base_color_factor=mesh.material.get("base_color_factor", (1.0, 1.0, 1.0, 1.0)),
        inherited=inherited, invert=invert, channel=channel)
    if not isinstance(mesh_path, Mesh):
        from bumptool.meshes import load_warnings

        warnings[:0] = load_warnings(mesh)
    if several:
        warnings.insert(0, several)
    elif is_gltf and multi is None and mesh.material.get("part_materials") and mesh.parts is None:
        warnings.insert(0, f"{src}: --clean re-indexed the faces, so the input's materials became one")
    specs, face_material = multi if multi is not None else (None, None)
    all_specs = [m for m in (specs or [material]) if m is not None]
    if material is not None and mesh.material.get("name"):
        material.name = str(mesh.material["name"])
    results: dict[str, Any] = {"vertices_in": mesh.vertex_count, "unwrapped": False, "tangents": "none",
                               "normals": mesh.notes.get("normals"), "clean": mesh.notes.get("clean")}
    if inherited and material is not None:
        kept = sorted(k for k in inherited if getattr(material, k) is inherited[k])
        if kept:
            results["textures_kept"] = kept
    needs_uv = material is not None if specs is None else any(m.has_textures for m in all_specs)
    if specs is not None:
        results["materials_kept"] = [m.name for m in all_specs]
    had_tangents = mesh.tangents is not None
    if unwrap == "force" or (unwrap == "auto" and needs_uv and mesh.uvs is None):
        from bumptool.unwrap import unwrap_mesh

        mesh, report = unwrap_mesh(mesh, **(unwrap_options or {}))
        results["unwrapped"] = True
        results["unwrap"] = report
    elif needs_uv and mesh.uvs is None:
        raise BumptoolError("mesh has no UVs and textures need them (use --unwrap auto, or run `bumptool unwrap`)", src)
    if mesh.uvs is not None and not needs_uv:
        warnings.append("no texture uses the UVs, so they are left out")
    if any(m.normal is not None for m in all_specs) or bitangents:
        keep, why = tangent_decision(mesh, stored=had_tangents, unwrapped=results["unwrapped"],
                                     recompute=recompute_tangents, check=tangents_are_good)
        if keep:
            results["tangents"] = "kept"
            results["tangents_reason"] = why
        elif mesh.uvs is not None:
            if had_tangents and not recompute_tangents and not results["unwrapped"]:
                warnings.append(f"{src}: the stored tangents were recomputed: {why}")
            mesh, stats = mesh_with_tangents(mesh, weighting=weighting)
            results["tangents"] = "computed"
            results["tangents_reason"] = why
            results["tangent_stats"] = stats
        else:
            warnings.append("--bitangents needs UVs; none written")
            mesh = dataclasses.replace(mesh, tangents=None)
    elif mesh.tangents is not None:
        mesh = dataclasses.replace(mesh, tangents=None)  # not written: no normal texture uses them
    outputs = write_gltf(mesh, out_path, material=material, bitangents=bitangents, materials=specs,
                         face_material=face_material)
    results.update(outputs=outputs, warnings=warnings, vertices_out=mesh.vertex_count, faces=mesh.face_count,
                   uvs_written=bool(needs_uv), relief=relief, materials=len(all_specs),
                   images=sorted({t.label for m in all_specs for t in (m.base_color, m.normal, m.relief_texture,
                                                                         m.packed_texture) if t is not None}))
    return results
