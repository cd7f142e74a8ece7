"""What the plan needs to know about a mesh file: does it have UVs, does it have tangents.

The answer comes from the mesh engineer's :func:`bumptool.meshes.load_mesh`
(the same reader the glTF export uses, so plan and export agree). The runner
remembers answers by content hash in the build state, so a no-op rebuild
never loads a mesh.
"""

from __future__ import annotations

import os


def mesh_info(path: str | os.PathLike) -> dict[str, bool]:
    """{"uvs": bool, "tangents": bool, "vertices": int, "faces": int} for a mesh file.

    Raises BumptoolError naming the file if it cannot be read (see load_mesh).
    """
    from bumptool.meshes import load_mesh

    mesh = load_mesh(path)
    return {"uvs": mesh.uvs is not None, "tangents": mesh.tangents is not None,
            "vertices": int(len(mesh.positions)), "faces": int(len(mesh.faces))}
