"""The glTF home: build a glTF from a mesh (:mod:`.scratch`) and the file-level export (:mod:`.export`)."""

from bumptool.gltf.export import (
    UNWRAP_MODES,
    build_material,
    export_gltf,
    tangent_decision,
    textures_from_gltf,
)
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

__all__ = [
    "EXTRAS_KEY", "GLTF_EXTENSIONS", "UNWRAP_MODES", "MaterialSpec", "Texture", "build_gltf", "build_material",
    "export_gltf", "glb_bytes", "save_gltf", "tangent_decision", "textures_from_gltf", "write_gltf",
]
