"""Tangents stored in mesh files: PLY ``tx ty tz tw``, and how stored tangents move under a node transform.

glTF ``TANGENT`` is read through the glTF document (:mod:`bumptool.gltf.document`, and
:mod:`bumptool.gltf.flatten` for a flattened mesh); there is no second glTF reader here. The values are
returned as stored (float64, nothing normalised or repaired): whether they are usable is
:func:`bumptool.tangents.tangents_are_good`'s decision, not the reader's.
"""

from __future__ import annotations

import numpy as np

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
