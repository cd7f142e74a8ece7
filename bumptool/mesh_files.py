"""File-level mesh operations: ``unwrap`` and ``tangents`` on files, and mesh writers.

A glTF/GLB input written to a glTF/GLB output is edited as a document
(:func:`bumptool.gltf.edit_file.edit_gltf_file`); other inputs (or an OBJ/PLY
output) are loaded as one :class:`~bumptool.meshes.Mesh` and written anew.

Writers: glTF/GLB (:mod:`bumptool.gltf`), OBJ (positions, UVs v up, normals)
and PLY (binary little-endian; adds tangent ``tx ty tz tw`` and, with
bitangents, ``bx by bz`` vertex properties). Every write is atomic and
deterministic.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from bumptool.errors import BumptoolError, UsageError
from bumptool.fileio import atomic_output
from bumptool.names import GLTF_SUFFIXES
from bumptool.names import MESH_OUTPUT_SUFFIXES as OUTPUT_EXTENSIONS

CHECKER_TEXELS = 8


def checker_texture():
    """A small grey checker base-colour texture (8 x 8 squares, 64 px) for unwrap previews."""
    from bumptool.gltf import Texture
    from bumptool.png import encode_png

    n = 64
    i, j = np.indices((n, n)) // (n // CHECKER_TEXELS)
    px = np.where((i + j) % 2 == 0, 0.85, 0.35)
    return Texture(encode_png(np.repeat(px[:, :, None], 3, axis=2)), "image/png", "checker")


def flat_normal_texture():
    """A 4 x 4 flat tangent-space normal map (0, 0, 1): shading unchanged, TANGENT in use."""
    from bumptool.gltf import Texture
    from bumptool.png import encode_png

    return Texture(encode_png(np.full((4, 4, 3), (0.5, 0.5, 1.0))), "image/png", "flat_normal")


def write_obj(mesh, path: str | os.PathLike) -> None:
    """Write positions, UVs (v up, as OBJ expects), normals and faces as Wavefront OBJ.

    Numbers are written as Python's ``repr`` (the shortest text that reads back to the same float64).
    """
    blocks = ["# bumptool\n"]
    for key, values in (("v", mesh.positions), ("vt", mesh.uvs), ("vn", mesh.normals)):
        if values is not None and len(values):
            v = np.asarray(values, dtype=np.float64)
            blocks.append((f"{key}{' %r' * v.shape[1]}\n" * len(v)) % tuple(v.ravel().tolist()))
    f = np.asarray(mesh.faces, dtype=np.int64) + 1
    corner = {(True, True): "%d/%d/%d", (True, False): "%d/%d", (False, True): "%d//%d", (False, False): "%d"}[
        (mesh.uvs is not None, mesh.normals is not None)]
    repeat = corner.count("%d")
    blocks.append((f"f {corner} {corner} {corner}\n" * len(f)) % tuple(np.repeat(f.ravel(), repeat).tolist()))
    with atomic_output(path) as tmp:
        tmp.write_text("".join(blocks), encoding="utf-8")


def write_ply(mesh, path: str | os.PathLike, *, bitangents: bool = False) -> None:
    """Binary PLY with x y z, nx ny nz, s t (v up), tx ty tz tw and optionally bx by bz."""
    cols: list[tuple[str, np.ndarray]] = [("x", mesh.positions[:, 0]), ("y", mesh.positions[:, 1]),
                                          ("z", mesh.positions[:, 2])]
    if mesh.normals is not None:
        cols += [(k, mesh.normals[:, i]) for i, k in enumerate(("nx", "ny", "nz"))]
    if mesh.uvs is not None:
        cols += [("s", mesh.uvs[:, 0]), ("t", mesh.uvs[:, 1])]
    if mesh.tangents is not None:
        cols += [(k, mesh.tangents[:, i]) for i, k in enumerate(("tx", "ty", "tz", "tw"))]
        if bitangents and mesh.normals is not None:
            from bumptool.tangents import bitangents as make_b

            b = make_b(mesh.normals, mesh.tangents[:, :3], mesh.tangents[:, 3])
            cols += [(k, b[:, i]) for i, k in enumerate(("bx", "by", "bz"))]
    vdtype = np.dtype([(k, "<f4") for k, _ in cols])
    verts = np.empty(len(mesh.positions), dtype=vdtype)
    for k, v in cols:
        verts[k] = v
    fdtype = np.dtype([("n", "u1"), ("i", "<i4", (3,))])
    faces = np.empty(len(mesh.faces), dtype=fdtype)
    faces["n"] = 3
    faces["i"] = mesh.faces
    header = ["ply", "format binary_little_endian 1.0", "comment bumptool", f"element vertex {len(verts)}"]
    header += [f"property float {k}" for k, _ in cols]
    header += [f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header"]
    with atomic_output(path) as tmp, open(tmp, "wb") as fo:
        fo.write(("\n".join(header) + "\n").encode("ascii"))
        fo.write(verts.tobytes())
        fo.write(faces.tobytes())


def write_mesh(mesh, path: str | os.PathLike, *, material=None, bitangents: bool = False,
               keep_uvs: bool = True, force_tangents: bool = False) -> list[str]:
    """Write ``mesh`` by the output's extension (.glb, .gltf, .obj, .ply); return paths written.

    glTF output of a mesh with UVs and no material gets the checker base-colour
    texture (:func:`checker_texture`) so that its UVs are used and visible.
    """
    from bumptool.meshes import check_finite_output

    ext = Path(path).suffix.lower()
    check_finite_output(mesh, path)
    if ext not in OUTPUT_EXTENSIONS:
        raise BumptoolError(f"output must end in one of {', '.join(OUTPUT_EXTENSIONS)}, got {ext or '(none)'!r}",
                            path)
    if ext in GLTF_SUFFIXES:
        from bumptool.gltf import MaterialSpec, write_gltf

        if material is None and keep_uvs and mesh.uvs is not None:  # UVs must be used by something
            material = MaterialSpec(name=str(mesh.material.get("name") or "checker"), base_color=checker_texture())

        return write_gltf(mesh, path, material=material, bitangents=bitangents, keep_uvs=keep_uvs,
                          force_tangents=force_tangents)
    if ext == ".obj":
        write_obj(mesh, path)
    else:
        write_ply(mesh, path, bitangents=bitangents)
    return [os.fspath(path)]


def unwrap_file(mesh_path, out_path, *, force: bool = False, clean: bool = False,
                crease_angle: float | None = None, allow_outside: bool = False, keep_broken_images: bool = False,
                **unwrap_options) -> dict[str, Any]:
    """``bumptool unwrap``: load, unwrap with xatlas (unless the mesh has UVs and not ``force``), write.

    A glTF/GLB input with a glTF/GLB output is edited as a document: only the
    triangle primitives without UVs get a TEXCOORD_0 (every one with
    ``force``, with a warning), nothing else changes and no texture is added.
    Otherwise a .glb/.gltf output gets a small checker base-colour texture so
    the UVs are used (and visible in a viewer), and a warning says so. When the unwrap is skipped, good
    stored tangents travel on (PLY output keeps them); bad ones are left out
    with a warning. An unwrap drops them. Returns a JSON-safe dict: outputs,
    warnings, skipped (bool), unwrap (the report of
    :func:`bumptool.unwrap.unwrap_mesh`, or None), vertices_in/out, faces.
    """
    from bumptool.gltf import MaterialSpec
    from bumptool.gltf.edit_file import (
        check_output_not_input,
        edit_gltf_file,
        is_gltf_path,
    )
    from bumptool.meshes import load_mesh, load_warnings
    from bumptool.unwrap import unwrap_mesh

    check_output_not_input(mesh_path, out_path)
    if is_gltf_path(mesh_path) and is_gltf_path(out_path):
        from bumptool.gltf.export import refuse_rebuild_options

        refuse_rebuild_options(mesh_path, clean=clean, crease_angle=crease_angle)
        return edit_gltf_file(mesh_path, out_path, command="unwrap", unwrap="force" if force else "auto",
                              unwrap_options=unwrap_options, allow_outside=allow_outside,
                              keep_broken_images=keep_broken_images)
    mesh = load_mesh(mesh_path, clean=clean, crease_angle=crease_angle)
    warnings: list[str] = load_warnings(mesh)
    vertices_in = mesh.vertex_count
    report = None
    if mesh.uvs is not None and not force:
        warnings.append(f"{mesh_path}: the mesh already has UVs; unwrap skipped and the UVs kept (--force unwraps)")
    else:
        mesh, report = unwrap_mesh(mesh, **unwrap_options)
        if report["flipped"]:
            warnings.append(f"{report['flipped']} UV triangles are flipped (mirrored)")
        if report["degenerate_faces"]:
            warnings.append(f"{report['degenerate_faces']} faces could not be charted (degenerate) "
                            "and got zero-area UVs")
    if mesh.tangents is not None:  # only the skip path keeps them (unwrap_mesh drops them)
        from bumptool.tangents import tangents_are_good

        ok, why = tangents_are_good(mesh)
        if not ok:
            mesh.tangents = None
            warnings.append(f"{mesh_path}: the stored tangents are left out: {why}")
    from bumptool.gltf.export import zero_normal_warnings

    warnings += zero_normal_warnings(mesh, str(mesh_path))
    material = None
    if Path(out_path).suffix.lower() in GLTF_SUFFIXES:
        material = MaterialSpec(name=str(mesh.material.get("name") or "checker"), base_color=checker_texture())
        warnings.append(f"{out_path}: a {CHECKER_TEXELS} x {CHECKER_TEXELS} grey checker base-colour texture "
                        "was added so that the UVs are used (and visible in a viewer)")
    outputs = write_mesh(mesh, out_path, material=material)
    return {"outputs": outputs, "warnings": warnings, "skipped": report is None, "unwrap": report,
            "checker": material is not None,
            "vertices_in": vertices_in, "vertices_out": mesh.vertex_count, "faces": mesh.face_count,
            "clean": mesh.notes.get("clean"), "normals": mesh.notes.get("normals")}


def tangents_file(mesh_path, out_path, *, weighting: str = "angle", bitangents: bool = False,
                  unwrap: bool = False, normal_map=None, clean: bool = False,
                  crease_angle: float | None = None, unwrap_options: dict | None = None,
                  recompute_tangents: bool = False, materials: list[str] | None = None,
                  allow_outside: bool = False, keep_broken_images: bool = False) -> dict[str, Any]:
    """``bumptool tangents``: load, (unwrap,) compute tangents, write .glb/.gltf/.ply/.obj.

    Stored tangents (glTF TANGENT, PLY tx ty tz tw) that pass
    :func:`bumptool.tangents.tangents_are_good` are kept as they are unless
    ``recompute_tangents`` (or an unwrap changed the UVs); bad ones are
    recomputed with a warning saying why. ``tangents`` in the result is
    "kept" or "computed", ``tangents_reason`` says why.

    A glTF/GLB input with a glTF/GLB output is edited as a document
    (:func:`bumptool.gltf.edit_file.edit_gltf_file`): TANGENT on the
    normal-mapped triangle primitives only, ``normal_map`` put into the
    materials ``materials`` selects (all without it), UVs only where a
    primitive has none and ``unwrap``.

    Otherwise a mesh without UVs is an error suggesting ``bumptool unwrap``
    unless ``unwrap``. glTF output always carries TANGENT; ``normal_map`` adds
    the normal texture so viewers use it (without one, a flat normal texture
    is referenced, with a warning). Returns outputs, warnings, stats.
    """
    from bumptool.gltf import build_material, tangent_decision
    from bumptool.gltf.edit_file import (
        check_output_not_input,
        edit_gltf_file,
        is_gltf_path,
    )
    from bumptool.meshes import load_mesh, load_warnings
    from bumptool.tangents import mesh_with_tangents, tangents_are_good

    check_output_not_input(mesh_path, out_path)
    if is_gltf_path(mesh_path) and is_gltf_path(out_path):
        from bumptool.gltf.export import refuse_rebuild_options

        refuse_rebuild_options(mesh_path, clean=clean, crease_angle=crease_angle)
        res = edit_gltf_file(mesh_path, out_path, command="tangents", normal_map=normal_map, materials=materials,
                             unwrap="auto" if unwrap else "never", weighting=weighting, bitangents=bitangents,
                             recompute_tangents=recompute_tangents, unwrap_options=unwrap_options,
                             allow_outside=allow_outside, keep_broken_images=keep_broken_images)
        res["weighting"] = weighting
        return res
    if materials:
        raise UsageError("--material applies to a glTF/GLB input's materials", mesh_path)
    mesh = load_mesh(mesh_path, clean=clean, crease_angle=crease_angle)
    warnings: list[str] = load_warnings(mesh)
    vertices_in = mesh.vertex_count
    had_tangents = mesh.tangents is not None
    unwrap_report = None
    if mesh.uvs is None:
        if not unwrap:
            raise BumptoolError("mesh has no UVs (run `bumptool unwrap` first, or add --unwrap)", mesh_path)
        from bumptool.unwrap import unwrap_mesh

        mesh, unwrap_report = unwrap_mesh(mesh, **(unwrap_options or {}))
    stored = had_tangents
    keep, why = tangent_decision(mesh, stored=stored, unwrapped=unwrap_report is not None,
                                 recompute=recompute_tangents, check=tangents_are_good)
    stats = None
    if not keep:
        if stored and not recompute_tangents and unwrap_report is None:
            warnings.append(f"{mesh_path}: the stored tangents were recomputed: {why}")
        mesh, stats = mesh_with_tangents(mesh, weighting=weighting)
    from bumptool.gltf.export import zero_normal_warnings

    warnings += zero_normal_warnings(mesh, str(mesh_path))
    ext = Path(out_path).suffix.lower()
    material = None
    if ext in GLTF_SUFFIXES:
        material, _, w = build_material(normal_map=normal_map,
                                        base_color_factor=mesh.material.get("base_color_factor", (1, 1, 1, 1)))
        warnings += w
        if material is None or material.normal is None:
            from bumptool.gltf import MaterialSpec

            material = material or MaterialSpec(base_color_factor=tuple(mesh.material.get("base_color_factor",
                                                                                          (1, 1, 1, 1))))
            material.normal = flat_normal_texture()
            warnings.append("no --normal-map: a flat normal texture is referenced so that viewers use TANGENT")
        if mesh.material.get("name"):
            material.name = str(mesh.material["name"])
    elif ext == ".obj":
        warnings.append("OBJ cannot store tangents; only positions, UVs and normals were written (use .glb or .ply)")
    if stats and stats["degenerate_faces"]:
        warnings.append(f"{stats['degenerate_faces']} triangles with degenerate UVs or zero area contributed nothing")
    if stats and stats["fallback_vertices"]:
        warnings.append(f"{stats['fallback_vertices']} vertices had no usable UV direction and got a fallback tangent")
    outputs = write_mesh(mesh, out_path, material=material, bitangents=bitangents, force_tangents=True)
    return {"outputs": outputs, "warnings": warnings, "tangents": "kept" if keep else "computed",
            "tangents_reason": why, "tangent_stats": stats, "unwrapped": unwrap_report is not None,
            "unwrap": unwrap_report, "vertices_in": vertices_in, "vertices_out": mesh.vertex_count,
            "faces": mesh.face_count, "weighting": weighting, "clean": mesh.notes.get("clean"),
            "normals": mesh.notes.get("normals")}
