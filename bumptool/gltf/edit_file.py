"""glTF in, glTF out: the ``gltf``, ``tangents`` and ``unwrap`` commands on a .glb/.gltf input.

The file is read as a :class:`~bumptool.gltf.document.Document`, edited by
the operations (texture options :mod:`.materials_op`, then UVs
:mod:`.unwrap_op`, then tangents :mod:`.tangents_op`) and written back with
everything they do not own as it was (docs/gltf.md, "The document rule").
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from bumptool.errors import BumptoolError, UsageError
from bumptool.mesh_job import MeshJob
from bumptool.names import GLTF_SUFFIXES


def is_gltf_path(path) -> bool:
    """True for a path ending in .glb or .gltf (any case)."""
    return isinstance(path, (str, os.PathLike)) and Path(path).suffix.lower() in GLTF_SUFFIXES


def _input_files(doc) -> list[Path]:
    """The files a document was read from: the .gltf/.glb and every external buffer and image uri."""
    from urllib.parse import unquote

    files = [Path(doc.source)]
    for key in ("buffers", "images"):
        for item in doc.json.get(key, []):
            uri = item.get("uri")
            if isinstance(uri, str) and not uri.startswith("data:"):
                files.append(Path(doc.source).parent / unquote(uri))
    return files


def check_output_not_input(in_path, out_path, doc=None) -> None:
    """UsageError if writing ``out_path`` (and, for .gltf, its ``<stem>.bin``) would overwrite the input
    file or a file it references."""
    outs = [Path(out_path)]
    if Path(out_path).suffix.lower() == ".gltf":
        outs.append(Path(out_path).with_suffix(".bin"))
    ins = _input_files(doc) if doc is not None else [Path(in_path)]
    resolved = {p.resolve() for p in ins}
    for o in outs:
        if o.resolve() in resolved:
            raise UsageError("the output would overwrite this input; choose another -o", o)


def edit_gltf_file(in_path, out_path, job: MeshJob) -> dict[str, Any]:
    """Edit a glTF/GLB as a document as ``job`` says and write it to ``out_path`` (.glb or .gltf + .bin).

    job.command : "gltf" (texture options, UVs where textures need them, tangents
        where a normal texture is), "tangents" (the same, with ``normal_map``
        only) or "unwrap" (UVs for every triangle primitive without any;
        ``unwrap="force"`` replaces existing ones with a warning).
    job.materials : ``--material NAME|INDEX`` selectors for the texture options.
    job.unwrap : "auto" | "force" | "never" (see :func:`.unwrap_op.add_uvs`).
    job.allow_outside, job.keep_broken_images : :func:`~bumptool.gltf.reader.read_document`'s options.
    (``clean`` and ``crease_angle`` would rebuild the geometry: :func:`bumptool.mesh_run.run_mesh_job`
    refuses them before it calls this.)

    Returns a JSON-safe dict: outputs, warnings, primitives (one entry per
    primitive: mesh, primitive, tangents, tangents_reason, unwrapped,
    unwrap_reason, split_vertices, charted_like, ...), tangents / tangents_reason (the
    document's summary), unwrapped (any primitive), materials (count),
    materials_changed, images_added, relief (the extras record, if any).
    """
    from bumptool.gltf.materials_op import apply_textures
    from bumptool.gltf.reader import read_document
    from bumptool.gltf.tangents_op import add_tangents, summary
    from bumptool.gltf.unwrap_op import NO_UV_HINT, add_uvs
    from bumptool.gltf.writer import write_document

    command = job.command
    if not is_gltf_path(out_path):
        raise BumptoolError("a glTF input is edited as a document: the output must end in .glb or .gltf", out_path)
    check_output_not_input(in_path, out_path)
    doc = read_document(in_path, allow_outside=job.allow_outside, keep_broken_images=job.keep_broken_images)
    check_output_not_input(in_path, out_path, doc)  # read_document ran the structure checks (gltf/checks.py)
    src = os.fspath(in_path)
    given = [f"--{k}" for k, v in (("normal-map", job.normal_map), ("height", job.height), ("packed", job.packed),
                                   ("base-color", job.base_color)) if v is not None]
    if job.materials and not given:
        raise UsageError("--material selects where texture options go; give --normal-map, --base-color, "
                         "--height or --packed with it")
    relief: dict[str, Any] = {}
    mat_report: dict[str, Any] = {"materials": [], "images_added": []}
    if given:
        from bumptool.gltf.material_files import build_material

        spec, relief, w = build_material(normal_map=job.normal_map, height=job.height, packed=job.packed,
                                         base_color=job.base_color, depth=job.depth, alpha=job.alpha,
                                         technique=job.technique, invert=job.invert, channel=job.channel)
        doc.warnings.extend(w)
        mat_report = apply_textures(doc, spec, relief, selectors=list(job.materials) or None,
                                    normal_named=job.normal_map is not None or job.packed is not None, source=src)
    elif job.technique is not None:
        doc.warnings.append("--technique has no effect without a height, depth or packed texture")
    if command in ("gltf", "tangents"):
        doc.warnings.extend(_uv_range_warnings(doc, src))
    hint = {"tangents": "add --unwrap, or run `bumptool unwrap` first"}.get(command, NO_UV_HINT)
    uv_reports, changed = add_uvs(doc, mode=job.unwrap, command=command == "unwrap", source=src,
                                  options=dict(job.unwrap_options), hint=hint)
    tan_reports = add_tangents(doc, weighting=job.weighting, recompute=job.recompute_tangents,
                               bitangents=job.bitangents,
                               uv_changed=changed, source=src,
                               only=changed if command == "unwrap" else None, every=command == "tangents")
    if command == "tangents" and not any(r["tangents"] != "none" for r in tan_reports):
        doc.warnings.append(f"{src}: no triangle primitive has UVs, so no TANGENT was written (--unwrap gives "
                            "them UVs first)")
    if command == "unwrap" and not changed:
        doc.warnings.append(f"{src}: every triangle primitive already has UVs; unwrap skipped and the UVs kept "
                            "(--force unwraps)")
    outputs = write_document(doc, out_path)
    prims = []
    for u, t in zip(uv_reports, tan_reports, strict=True):
        entry = {"mesh": u["mesh"], "primitive": u["primitive"], "tangents": t["tangents"],
                 "tangents_reason": t.get("reason", ""), "unwrapped": u["unwrapped"],
                 "unwrap_reason": u.get("reason", ""),
                 "split_vertices": int(u.get("split_vertices", 0)) + int(t.get("split_vertices", 0))}
        for k in ("texcoord", "stats", "decoded", "slots", "normals", "shared_with"):
            if k in t:
                entry[k] = t[k]
        if u["unwrapped"]:
            entry["unwrap"] = u["unwrap"]
        if "charted_like" in u:
            entry["charted_like"] = u["charted_like"]
        prims.append(entry)
    tangents, reason = summary(tan_reports)
    unwrapped = bool(changed)
    return {"outputs": [os.fspath(p) for p in outputs], "warnings": list(doc.warnings), "primitives": prims,
            "tangents": tangents, "tangents_reason": reason, "unwrapped": unwrapped,
            "skipped": command == "unwrap" and not unwrapped, "unwrap": None,
            "materials": len(doc.json.get("materials", [])), "materials_changed": mat_report["materials"],
            "images_added": mat_report["images_added"], "relief": relief}


def _uv_range_warnings(doc, src: str) -> list[str]:
    """A warning per triangle primitive whose TEXCOORD_0 leaves [0, 1] (:func:`~bumptool.inspection.uv_outside_warning`;
    compressed primitives are judged where they are decoded, not here)."""
    from bumptool.gltf.compression import is_compressed
    from bumptool.inspection import uv_outside_warning

    out = []
    for mi, mesh in enumerate(doc.json.get("meshes", [])):
        for pi, prim in enumerate(mesh.get("primitives", [])):
            index = prim.get("attributes", {}).get("TEXCOORD_0")
            if index is None or prim.get("mode", 4) not in (4, 5, 6) or is_compressed(doc, prim):
                continue
            w = uv_outside_warning(doc.accessor(index), f"{src}: mesh {mi} primitive {pi}")
            if w:
                out.append(w)
    return out
