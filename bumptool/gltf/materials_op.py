"""Texture options on a glTF document: put the given textures into the chosen materials, nothing else.

``--normal-map``, ``--base-color``, ``--height`` and ``--packed`` on a glTF
input (docs/gltf.md, "Texture options on a glTF input"):

* they apply to the materials named by ``--material NAME|INDEX``
  (repeatable); without one, to every material, with a warning when there
  are several; a document without materials gets one new material, given
  to the triangle primitives that have none (warning);
* new images and textures are appended (identical bytes stored once);
* only the slot that an option names is written: ``--normal-map`` and the
  RGB of ``--packed`` the ``normalTexture`` (its texCoord, scale and
  extensions are kept, only ``index`` changes), ``--base-color`` the
  ``baseColorTexture``; a normal texture derived from ``--height`` only fills
  an empty ``normalTexture`` slot;
* the relief texture goes into ``extras.bumptool.parallax`` and, to keep it
  "used", into ``occlusionTexture`` with strength 0, **only** when the
  material has no occlusion texture of its own; the pack likewise into
  ``KHR_materials_clearcoat`` with factor 0 only when the material has no
  clearcoat. Otherwise the reference stays in extras alone (warning).
"""

from __future__ import annotations

import hashlib
from typing import Any

from bumptool.errors import UsageError

EXTRAS_KEY = "bumptool"
CLEARCOAT = "KHR_materials_clearcoat"


def select_materials(doc, selectors: list[str] | None, *, source: str) -> list[int]:
    """Material indices named by ``selectors`` (names or indices), in document order; all without selectors.

    An unknown name or an index out of range is a UsageError naming the file.
    """
    mats = doc.json.get("materials", [])
    if not selectors:
        return list(range(len(mats)))
    chosen: set[int] = set()
    for sel in selectors:
        s = str(sel)
        by_name = [i for i, m in enumerate(mats) if m.get("name") == s]
        if by_name:
            chosen.update(by_name)
        elif s.isdigit() and int(s) < len(mats):
            chosen.add(int(s))
        else:
            names = ", ".join(repr(m.get("name", f"#{i}")) for i, m in enumerate(mats)) or "none"
            raise UsageError(f"--material {s!r}: no such material (the file has {len(mats)}: {names})", source)
    return sorted(chosen)


class _Images:
    """Appends images/textures to the document, each distinct byte string once."""

    def __init__(self, doc):
        self.doc = doc
        self.by_hash: dict[str, int] = {}
        self.added: list[str] = []

    def texture(self, tex) -> int:
        digest = hashlib.sha256(tex.data).hexdigest()
        if digest not in self.by_hash:
            image = self.doc.add_image(tex.data, tex.mime, name=tex.label or None)
            self.by_hash[digest] = self.doc.add_texture(image)
            self.added.append(tex.label)
        return self.by_hash[digest]


def _slot(holder: dict, key: str, texture: int, tex_coord: int | None = None) -> None:
    info = holder.get(key)
    if isinstance(info, dict):
        info["index"] = texture
    else:
        holder[key] = {"index": texture} | ({"texCoord": tex_coord} if tex_coord else {})


def apply_textures(doc, spec, relief: dict, *, selectors: list[str] | None = None, normal_named: bool = True,
                   source: str | None = None) -> dict[str, Any]:
    """Put ``spec``'s textures (a :class:`~bumptool.gltf.scratch.MaterialSpec` from
    :func:`bumptool.gltf.export.build_material`) into the selected materials of ``doc``.

    normal_named : the normal texture was given (``--normal-map``/``--packed``):
        it replaces the slot's index; False (derived from ``--height``) fills
        only an empty slot.
    Returns a JSON-safe report: materials (indices changed), slots (per
    material, the slots written), images_added (labels), warnings (also in
    ``doc.warnings``), created (True when a material had to be made).
    """
    src = str(source or doc.source or "glTF")
    warnings: list[str] = []
    report: dict[str, Any] = {"materials": [], "slots": {}, "images_added": [], "warnings": warnings,
                              "created": False}
    if spec is None:
        return report
    mats = doc.json.setdefault("materials", [])
    if not mats:
        mats.append({"name": spec.name})
        users = 0
        for mesh in doc.json.get("meshes", []):
            for prim in mesh.get("primitives", []):
                if prim.get("mode", 4) in (4, 5, 6) and prim.get("material") is None:
                    prim["material"] = 0
                    users += 1
        report["created"] = True
        warnings.append(f"{src}: the file has no material: material 0 {spec.name!r} was added for the textures "
                        f"and given to its {users} triangle primitive(s)")
    chosen = select_materials(doc, selectors, source=src)
    if not selectors and len(chosen) > 1:
        warnings.append(f"{src}: no --material given: the textures go into all {len(chosen)} materials")
    images = _Images(doc)
    for i in chosen:
        m = mats[i]
        written: list[str] = []
        label = f"material {i}" + (f" {m['name']!r}" if m.get("name") else "")
        tex_coord = int((m.get("normalTexture") or {}).get("texCoord", 0))
        if spec.normal is not None:
            if normal_named or "normalTexture" not in m:
                _slot(m, "normalTexture", images.texture(spec.normal))
                written.append("normalTexture")
            else:
                warnings.append(f"{src}: {label} keeps its own normalTexture (the one derived from --height "
                                "is not used; give --normal-map to replace it)")
        if spec.base_color is not None:
            _slot(m.setdefault("pbrMetallicRoughness", {}), "baseColorTexture", images.texture(spec.base_color))
            written.append("pbrMetallicRoughness.baseColorTexture")
        if spec.relief_texture is not None:
            record = dict(relief)
            rt = images.texture(spec.relief_texture)
            record = {"texture": {"index": rt, "texCoord": tex_coord}} | record
            if "occlusionTexture" not in m:
                m["occlusionTexture"] = {"index": rt, "strength": 0.0} | ({"texCoord": tex_coord} if tex_coord else {})
                written.append("occlusionTexture (strength 0, keeps the relief texture used)")
            else:
                warnings.append(f"{src}: {label} has its own occlusionTexture: the relief texture is referenced "
                                "from extras only (pruning tools may drop it)")
            if spec.packed_texture is not None:
                pt = images.texture(spec.packed_texture)
                record["packedTexture"] = {"index": pt, "texCoord": tex_coord}
                ext = m.setdefault("extensions", {})
                if CLEARCOAT not in ext:
                    ext[CLEARCOAT] = {"clearcoatFactor": 0.0, "clearcoatTexture": {"index": pt} | (
                        {"texCoord": tex_coord} if tex_coord else {})}
                    used = doc.json.setdefault("extensionsUsed", [])
                    if CLEARCOAT not in used:
                        used.append(CLEARCOAT)
                    written.append(f"extensions.{CLEARCOAT} (factor 0, keeps the pack used)")
                else:
                    warnings.append(f"{src}: {label} has its own {CLEARCOAT}: the pack is referenced from extras "
                                    "only (pruning tools may drop it)")
                if not ext:
                    m.pop("extensions")
            extras = m.setdefault("extras", {})
            if not isinstance(extras, dict):
                raise UsageError(f"{label}: extras is not an object, so the relief record cannot be added", src)
            extras.setdefault(EXTRAS_KEY, {})["parallax"] = record
            written.append(f"extras.{EXTRAS_KEY}.parallax")
        report["materials"].append(i)
        report["slots"][str(i)] = written
    report["images_added"] = images.added
    doc.warnings.extend(warnings)
    return report
