"""A glTF scene as world-space triangle parts, for read-only users (bake, preview, meshes.load_mesh).

The document is never changed on disk; this is a view of it. Each part is
one triangle primitive (modes 4/5/6) drawn by one node of the default scene
(or, with no scenes, of every root node), with the node's world transform
applied:

* positions: M p; normals: the inverse transpose; tangents: xyz by M with
  their stored length kept and w flipped under a mirroring node
  (:func:`bumptool.stored_tangents.transform_tangents`); a mirroring node
  (det M < 0) also reverses the winding, so faces stay counter-clockwise =
  front (glTF 2.0 §3.7.4 makes such a node's front faces clockwise);
* the mesh's default morph weights (or the node's) are applied to POSITION,
  NORMAL and TANGENT, so that the part is the rest pose a viewer shows;
  skins are not applied (the bind pose);
* EXT_mesh_gpu_instancing: one part per instance;
* UVs: TEXCOORD_0 in bumptool's v-up convention (v = 1 - v_gltf);
* KHR_mesh_quantization integers are converted to float64 as the spec says
  (normalized ones by its formula, the others by value);
* Draco primitives are decoded (DracoPy), meshopt views read decoded
  (:mod:`bumptool.gltf.compression`); without the decoder, one line that
  says how to install it. Points and lines are skipped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bumptool.errors import BumptoolError
from bumptool.gltf.compression import DRACO, decode_compressed
from bumptool.gltf.document import Document, primitive_triangles


@dataclass
class FlatPart:
    """One triangle primitive drawn by one node, in world space (float64).

    positions (N, 3); faces (F, 3) int64 counter-clockwise = front;
    normals (N, 3) or None; uvs (N, 2) v-up or None; tangents (N, 4) as
    stored (xyz transformed, w flipped by a mirror) or None; material: JSON-safe
    ``{"name", "base_color_factor"?, "textures"?}`` ({} without a material);
    material_index: the glTF material index or None; mirrored: det M < 0;
    mesh / primitive / node: where it comes from; problems: why TANGENT was
    not taken (JSON-safe strings).
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    uvs: np.ndarray | None
    tangents: np.ndarray | None
    material: dict
    material_index: int | None
    mirrored: bool
    mesh: int
    primitive: int
    node: int
    problems: list = field(default_factory=list)


def quaternion_matrix(q) -> np.ndarray:
    """3x3 rotation of a unit quaternion (x, y, z, w), glTF's order."""
    x, y, z, w = (float(v) for v in q)
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n if n > 0 else 0.0
    return np.array([[1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
                     [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
                     [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)]])


def trs_matrix(translation=(0, 0, 0), rotation=(0, 0, 0, 1), scale=(1, 1, 1)) -> np.ndarray:
    """4x4 T * R * S (glTF node order)."""
    m = np.eye(4)
    m[:3, :3] = quaternion_matrix(rotation) * np.asarray(scale, dtype=np.float64)[None, :]
    m[:3, 3] = np.asarray(translation, dtype=np.float64)
    return m


def node_matrix(node: dict) -> np.ndarray:
    """A node's local 4x4 transform (``matrix`` is column-major; else TRS)."""
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T
    return trs_matrix(node.get("translation", (0, 0, 0)), node.get("rotation", (0, 0, 0, 1)),
                      node.get("scale", (1, 1, 1)))


def scene_nodes(json_doc: dict) -> list[tuple[int, np.ndarray]]:
    """(node index, world 4x4) of every node of the default scene, depth first (cycles refused)."""
    nodes = json_doc.get("nodes") or []
    scenes = json_doc.get("scenes") or []
    if scenes:
        scene = json_doc.get("scene", 0)
        if not isinstance(scene, int) or not 0 <= scene < len(scenes):
            raise BumptoolError(f"scene {scene!r} does not exist (the file has {len(scenes)})")
        roots = list(scenes[scene].get("nodes") or [])
    else:
        children = {c for n in nodes for c in (n.get("children") or [])}
        roots = [i for i in range(len(nodes)) if i not in children]
    out: list[tuple[int, np.ndarray]] = []
    stack = [(r, np.eye(4), ()) for r in reversed(roots)]
    while stack:
        i, parent, path = stack.pop()
        if not isinstance(i, int) or not 0 <= i < len(nodes):
            raise BumptoolError(f"a scene or node names node {i!r}, the file has {len(nodes)}")
        if i in path:
            raise BumptoolError(f"nodes[{i}] is its own ancestor (a cycle in the node tree)")
        world = parent @ node_matrix(nodes[i])
        out.append((i, world))
        for c in reversed(nodes[i].get("children") or []):
            stack.append((c, world, path + (i,)))
    return out


def _material(json_doc: dict, index) -> dict:
    mats = json_doc.get("materials") or []
    if not isinstance(index, int) or not 0 <= index < len(mats):
        return {}
    mat = mats[index]
    out: dict = {"name": str(mat.get("name") or "")}
    pbr = mat.get("pbrMetallicRoughness") or {}
    if "baseColorFactor" in pbr:
        out["base_color_factor"] = [float(x) for x in pbr["baseColorFactor"]]
    textures = [k for k, has in (("baseColorTexture", "baseColorTexture" in pbr),
                                 ("normalTexture", "normalTexture" in mat)) if has]
    if textures:
        out["textures"] = textures
    return out


def _float(doc: Document, index: int) -> np.ndarray:
    return np.asarray(doc.accessor(index), dtype=np.float64)


def _instances(doc: Document, node: dict) -> list[np.ndarray]:
    ext = (node.get("extensions") or {}).get("EXT_mesh_gpu_instancing")
    if not isinstance(ext, dict):
        return [np.eye(4)]
    attrs = ext.get("attributes") or {}
    t = _float(doc, attrs["TRANSLATION"]) if "TRANSLATION" in attrs else None
    r = _float(doc, attrs["ROTATION"]) if "ROTATION" in attrs else None
    s = _float(doc, attrs["SCALE"]) if "SCALE" in attrs else None
    n = max(len(a) for a in (t, r, s) if a is not None) if any(a is not None for a in (t, r, s)) else 1
    return [trs_matrix(t[k] if t is not None else (0, 0, 0), r[k] if r is not None else (0, 0, 0, 1),
                       s[k] if s is not None else (1, 1, 1)) for k in range(n)]


def _local_part(doc: Document, mesh: dict, prim: dict, weights) -> tuple | None:
    tri = primitive_triangles(doc, prim)
    if tri is None:
        return None
    attrs = prim["attributes"]
    pos = _float(doc, attrs["POSITION"])
    n = len(pos)
    nrm = _float(doc, attrs["NORMAL"]) if "NORMAL" in attrs else None
    uv = _float(doc, attrs["TEXCOORD_0"]) if "TEXCOORD_0" in attrs else None
    tan = _float(doc, attrs["TANGENT"]) if "TANGENT" in attrs else None
    problems = []
    for name, arr in (("NORMAL", nrm), ("TEXCOORD_0", uv), ("TANGENT", tan)):
        if arr is not None and len(arr) != n:
            raise BumptoolError(f"{name} has {len(arr)} elements, POSITION {n}")
    if tan is not None and (tan.ndim != 2 or tan.shape[1] != 4):
        problems.append("TANGENT is not a VEC4 accessor")
        tan = None
    for w, target in zip(weights or [], prim.get("targets") or [], strict=False):
        if not w:
            continue
        for name, arr in (("POSITION", pos), ("NORMAL", nrm), ("TANGENT", tan)):
            if arr is not None and name in target:
                delta = _float(doc, target[name]).reshape(n, -1)
                arr[:, :delta.shape[1]] += float(w) * delta[:, :3]
    if uv is not None:
        uv = uv[:, :2].copy()
        uv[:, 1] = 1.0 - uv[:, 1]
    return pos, tri, nrm, uv, tan, problems


def flatten_document(doc: Document) -> list[FlatPart]:
    """Every triangle primitive of the default scene as a world-space :class:`FlatPart` (module doc).

    Compressed primitives are decoded in ``doc`` (Draco; meshopt raises).
    Raises BumptoolError naming the file for broken references.
    """
    from bumptool.stored_tangents import transform_tangents

    json_doc = doc.json
    meshes = json_doc.get("meshes") or []
    nodes = json_doc.get("nodes") or []
    parts: list[FlatPart] = []
    cache: dict[tuple[int, int, tuple], tuple | None] = {}
    try:
        for ni, world in scene_nodes(json_doc):
            node = nodes[ni]
            mi = node.get("mesh")
            if mi is None:
                continue
            if not isinstance(mi, int) or not 0 <= mi < len(meshes):
                raise BumptoolError(f"nodes[{ni}] names mesh {mi!r}, the file has {len(meshes)}")
            mesh = meshes[mi]
            weights = tuple(node.get("weights") or mesh.get("weights") or ())
            for pi, prim in enumerate(mesh.get("primitives") or []):
                if DRACO in (prim.get("extensions") or {}):  # meshopt views read through doc.decoded_views
                    decode_compressed(doc, mesh, prim)
                key = (mi, pi, weights)
                if key not in cache:
                    try:
                        cache[key] = _local_part(doc, mesh, prim, weights)
                    except BumptoolError as e:
                        raise BumptoolError(f"meshes[{mi}].primitives[{pi}]: {e.message}", e.path) from None
                local = cache[key]
                if local is None:
                    continue
                pos, tri, nrm, uv, tan, problems = local
                for inst in _instances(doc, node):
                    m = world @ inst
                    lin = m[:3, :3]
                    mirrored = bool(np.linalg.det(lin) < 0)
                    faces = tri[:, [0, 2, 1]] if mirrored else tri.copy()
                    identity = np.array_equal(m, np.eye(4))
                    wn = None
                    if nrm is not None and np.linalg.det(lin) != 0:
                        wn = nrm[:, :3].copy() if identity else nrm[:, :3] @ np.linalg.inv(lin)
                    parts.append(FlatPart(
                        positions=pos[:, :3].copy() if identity else pos[:, :3] @ lin.T + m[:3, 3], faces=faces,
                        normals=wn, uvs=None if uv is None else uv.copy(),
                        tangents=None if tan is None else transform_tangents(tan, lin),
                        material=_material(json_doc, prim.get("material")),
                        material_index=prim.get("material") if isinstance(prim.get("material"), int) else None,
                        mirrored=mirrored, mesh=mi, primitive=pi, node=ni, problems=list(problems)))
    except BumptoolError as e:
        if e.path is None and doc.source is not None:
            raise BumptoolError(e.message, doc.source) from None
        raise
    return parts
