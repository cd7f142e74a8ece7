"""What the plan needs to know about a mesh file: does it have UVs, does it have good tangents.

The answer comes from the mesh engineer's :func:`bumptool.meshes.load_mesh`
(the same reader the glTF export uses, so plan and export agree). The runner
remembers answers by content hash in the build state, so a no-op rebuild
never loads a mesh.
"""

from __future__ import annotations

import os

PROBE_VERSION = 2
"""Bumped when the answer's meaning changes (2: ``tangents`` = good stored tangents, ``tangents_stored`` added).
Answers remembered from another version should be probed again."""


def mesh_info(path: str | os.PathLike) -> dict:
    """{"uvs", "tangents", "tangents_stored": bool, "tangents_reason": str, "vertices", "faces",
    "probe_version": int} for a mesh file.

    ``tangents`` is True only when the file stores tangents that
    :func:`bumptool.tangents.tangents_are_good` accepts, the same test the
    glTF export applies before it keeps them; ``tangents_stored`` says whether
    the file has any, ``tangents_reason`` why they are (not) good.
    Raises BumptoolError naming the file if it cannot be read (see load_mesh).
    """
    from bumptool.meshes import load_mesh
    from bumptool.tangents import tangents_are_good

    mesh = load_mesh(path)
    good, why = tangents_are_good(mesh)
    return {"uvs": mesh.uvs is not None, "tangents": bool(good), "tangents_stored": mesh.tangents is not None,
            "tangents_reason": why, "probe_version": PROBE_VERSION,
            "vertices": int(len(mesh.positions)), "faces": int(len(mesh.faces))}
