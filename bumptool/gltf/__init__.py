"""The glTF home: the document (:mod:`.document`: read, edit, write), build a glTF from a mesh (:mod:`.scratch`)
and the file-level export (:mod:`.export`)."""

from bumptool.gltf.compression import decode_compressed
from bumptool.gltf.document import (
    Document,
    primitive_triangles,
    read_document,
    write_document,
)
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
    "EXTRAS_KEY",
    "GLTF_EXTENSIONS",
    "UNWRAP_MODES",
    "Document",
    "MaterialSpec",
    "Texture",
    "build_gltf",
    "build_material",
    "decode_compressed",
    "export_gltf",
    "glb_bytes",
    "primitive_triangles",
    "read_document",
    "save_gltf",
    "tangent_decision",
    "textures_from_gltf",
    "write_document",
    "write_gltf",
]
