"""The glTF home: build a glTF from a mesh (:mod:`.scratch`), edit a glTF document (:mod:`.edit_file` and the
operations :mod:`.materials_op`, :mod:`.unwrap_op`, :mod:`.tangents_op`), and the ``gltf`` command (:mod:`.export`)."""

from bumptool.gltf.edit_file import edit_gltf_file
from bumptool.gltf.export import (
    UNWRAP_MODES,
    build_material,
    export_gltf,
    tangent_decision,
)
from bumptool.gltf.materials_op import apply_textures
from bumptool.gltf.scratch import (
    EXTRAS_KEY,
    GLTF_EXTENSIONS,
    MaterialSpec,
    Texture,
    build_gltf,
    glb_bytes,
    save_gltf,
    write_gltf,
)
from bumptool.gltf.tangents_op import add_tangents
from bumptool.gltf.unwrap_op import add_uvs

__all__ = [
    "EXTRAS_KEY", "GLTF_EXTENSIONS", "UNWRAP_MODES", "MaterialSpec", "Texture", "add_tangents", "add_uvs",
    "apply_textures", "build_gltf", "build_material", "edit_gltf_file", "export_gltf", "glb_bytes", "save_gltf",
    "tangent_decision", "write_gltf",
]
