"""Tangents stored in mesh files: glTF ``TANGENT`` accessors and PLY ``tx ty tz tw``.

trimesh does not keep tangents, so they are read here, by the same geometry
names that trimesh gives the primitives, and :func:`bumptool.meshes.load_mesh`
gathers them like positions, normals and UVs. The values are returned as
stored (float64, nothing normalised or repaired): whether they are usable is
:func:`bumptool.tangents.tangents_are_good`'s decision, not the reader's.

Design notes
------------
* glTF is parsed by hand (GLB chunks or JSON + buffers, ``data:`` URIs): the
  accessor layout (offset, stride) is a few lines, and pygltflib would parse
  every image too.
* Primitives are matched to trimesh's geometries by order (trimesh names one
  geometry per point/line/triangle primitive, in file order) and the match is
  checked: the primitive's POSITION must equal the geometry's vertices. A
  primitive that does not match keeps no tangents (and the caller says so).
"""

from __future__ import annotations

import base64
import json
import os
import struct
from pathlib import Path

import numpy as np

_COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_NAMED_MODES = (0, 1, 4, 5)
"""Primitive modes that trimesh turns into a named geometry (points, lines, triangles, strips)."""


def _gltf_document(path: Path) -> tuple[dict, list[bytes]]:
    data = path.read_bytes()
    glb_blob = None
    if data[:4] == b"glTF":
        jlen, = struct.unpack_from("<I", data, 12)
        doc = json.loads(data[20:20 + jlen])
        off = 20 + jlen
        if off + 8 <= len(data):
            blen, btype = struct.unpack_from("<I4s", data, off)
            if btype == b"BIN\x00":
                glb_blob = data[off + 8:off + 8 + blen]
    else:
        doc = json.loads(data)
    blobs = []
    for buf in doc.get("buffers", []):
        uri = buf.get("uri")
        if uri is None:
            blobs.append(glb_blob or b"")
        elif uri.startswith("data:"):
            blobs.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            from urllib.parse import unquote

            blobs.append((path.parent / unquote(uri)).read_bytes())
    return doc, blobs


def _accessor(doc: dict, blobs: list[bytes], index: int) -> np.ndarray | None:
    """An accessor as (count, width) float64; None if it is sparse, has no view, or is not float/normalized."""
    acc = doc["accessors"][index]
    if "sparse" in acc or "bufferView" not in acc:
        return None
    dtype = np.dtype(_COMPONENT[acc["componentType"]]).newbyteorder("<")
    if dtype.kind != "f" and not acc.get("normalized", False):
        return None
    view = doc["bufferViews"][acc["bufferView"]]
    width = _WIDTH[acc["type"]]
    count = int(acc["count"])
    start = int(view.get("byteOffset", 0)) + int(acc.get("byteOffset", 0))
    stride = int(view.get("byteStride") or dtype.itemsize * width)
    raw = np.frombuffer(blobs[view["buffer"]], dtype=np.uint8)
    if count == 0:
        return np.zeros((0, width))
    if start + stride * (count - 1) + dtype.itemsize * width > len(raw):
        return None
    rows = np.lib.stride_tricks.as_strided(raw[start:], shape=(count, dtype.itemsize * width), strides=(stride, 1))
    out = np.ascontiguousarray(rows).view(dtype).reshape(count, width).astype(np.float64)
    if dtype.kind != "f":  # KHR_mesh_quantization normalized integers
        info = np.iinfo(dtype)
        out = np.maximum(out / info.max, -1.0) if info.min < 0 else out / info.max
    return out


def gltf_tangents(path: str | os.PathLike, geometries: dict) -> tuple[dict[str, np.ndarray], list[str]]:
    """TANGENT of each primitive of a glTF/GLB, keyed by trimesh's geometry name.

    geometries : name -> the raw trimesh loader's keyword dict (with
        ``"vertices"``), in file order, as ``mesh_loaders["glb"]`` returns it.

    Returns ``(tangents, problems)``: name -> (N, 4) float64 as stored, for the
    primitives that have a readable TANGENT whose POSITION matches the
    geometry's vertices; ``problems`` lists (JSON-safe strings) why a
    primitive's TANGENT could not be used. Primitives without TANGENT are
    simply absent.
    """
    path = Path(path)
    try:
        doc, blobs = _gltf_document(path)
    except Exception as e:  # noqa: BLE001 - trimesh read the file; tangents are optional
        return {}, [f"cannot read TANGENT: {e}"]
    prims = [p for m in doc.get("meshes", []) for p in m.get("primitives", [])
             if p.get("mode", 4) in _NAMED_MODES]
    names = list(geometries)
    if len(prims) != len(names):
        return {}, [f"cannot match {len(prims)} primitives to {len(names)} geometries; TANGENT ignored"]
    out: dict[str, np.ndarray] = {}
    problems: list[str] = []
    for name, prim in zip(names, prims, strict=True):
        attrs = prim.get("attributes", {})
        if "TANGENT" not in attrs:
            continue
        try:
            tan = _accessor(doc, blobs, attrs["TANGENT"])
            pos = _accessor(doc, blobs, attrs["POSITION"])
        except (KeyError, IndexError, TypeError, ValueError) as e:
            problems.append(f"{name}: TANGENT unreadable ({e})")
            continue
        verts = np.asarray(geometries[name].get("vertices"), dtype=np.float64)
        if tan is None or tan.shape[1] != 4:
            problems.append(f"{name}: TANGENT is not a dense VEC4 float accessor")
        elif pos is None or pos.shape != verts.shape or not np.array_equal(pos, verts) or len(tan) != len(pos):
            problems.append(f"{name}: TANGENT does not match the primitive's vertices")
        else:
            out[name] = tan
    return out, problems


def gltf_material_indices(path: str | os.PathLike, names: list[str]) -> dict[str, int | None]:
    """glTF material index of each primitive, keyed by trimesh's geometry name (same matching as TANGENT).

    names : trimesh's geometry names in file order. Returns name -> the
    primitive's ``material`` index (None when it has none); an empty dict
    when the file cannot be read or the primitives do not match the names.
    """
    try:
        doc, _ = _gltf_document(Path(path))
    except Exception:  # noqa: BLE001 - trimesh read the file; material indices are optional
        return {}
    prims = [p for m in doc.get("meshes", []) for p in m.get("primitives", [])
             if p.get("mode", 4) in _NAMED_MODES]
    if len(prims) != len(names):
        return {}
    return {name: (int(p["material"]) if isinstance(p.get("material"), int) else None)
            for name, p in zip(names, prims, strict=True)}


PLY_TANGENT_PROPERTIES = ("tx", "ty", "tz", "tw")


def ply_tangents(loaded) -> np.ndarray | None:
    """The ``tx ty tz tw`` vertex properties of a trimesh-loaded PLY as (N, 4) float64, or None.

    Read from trimesh's raw PLY record (``metadata["_ply_raw"]``); None when
    any of the four properties is missing or the vertex count differs.
    """
    raw = getattr(loaded, "metadata", {}).get("_ply_raw")
    try:
        data = raw["vertex"]["data"]
        cols = [np.asarray(data[k], dtype=np.float64).reshape(-1) for k in PLY_TANGENT_PROPERTIES]
    except (TypeError, KeyError, ValueError, IndexError):
        return None
    out = np.stack(cols, axis=1)
    return out if len(out) == len(loaded.vertices) else None


def transform_tangents(tan: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Tangents (N, 4) under a node's 3x3 ``matrix``: xyz -> M xyz with the stored length kept, w flipped if det < 0.

    T is a surface direction (dP/du), so it maps with M itself (normals use the
    inverse transpose). Keeping each row's stored length (rather than
    normalising) leaves a non-unit stored tangent detectable. A mirroring
    transform reverses the winding (:func:`bumptool.meshes.load_mesh` flips those faces), so w
    flips with it: bitangent = cross(N, T) * w still points along +v.
    """
    if np.array_equal(matrix, np.eye(3)):
        return tan.copy()
    out = tan.copy()
    xyz = tan[:, :3] @ matrix.T
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.linalg.norm(tan[:, :3], axis=1) / np.linalg.norm(xyz, axis=1)
    out[:, :3] = xyz * np.where(np.isfinite(scale), scale, 1.0)[:, None]
    if np.linalg.det(matrix) < 0:
        out[:, 3] = -out[:, 3]
    return out
