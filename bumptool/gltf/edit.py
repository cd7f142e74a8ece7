"""Editing one primitive of a :class:`~bumptool.gltf.document.Document` without touching anything else.

The operations (:mod:`.tangents_op`, :mod:`.unwrap_op`) decide what a
primitive gets; this module stores it:

* :func:`set_attribute` adds or replaces one attribute;
* :func:`split_primitive` re-indexes **every** per-vertex array of the
  primitive (attributes and morph-target deltas) by a vertex ``source`` map
  and stores new triangle indices (mode 4).

Copy on write: an accessor that anything else still references (another
primitive, a skin, an animation, EXT_mesh_gpu_instancing) keeps its content
and the edited primitive gets a new accessor; an accessor that only the
edited slot uses is rewritten in place, keeping its index, name, extras and
component type, so nothing is left unused. Re-indexed data keeps the
accessor's componentType and ``normalized`` flag (KHR_mesh_quantization);
``min``/``max`` are rewritten when the accessor had them.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
_INT_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32}
_FLOAT = 5126


def accessor_references(json_doc: dict) -> Counter:
    """How many times each accessor index is referenced from the places glTF 2.0 and its Khronos
    extensions define: primitive attributes, indices and morph targets, skins' inverseBindMatrices,
    animation samplers, EXT_mesh_gpu_instancing attributes."""
    refs: Counter = Counter()
    for mesh in json_doc.get("meshes", []):
        for prim in mesh.get("primitives", []):
            refs.update(prim.get("attributes", {}).values())
            if "indices" in prim:
                refs[prim["indices"]] += 1
            for target in prim.get("targets", []):
                refs.update(target.values())
    for skin in json_doc.get("skins", []):
        if "inverseBindMatrices" in skin:
            refs[skin["inverseBindMatrices"]] += 1
    for anim in json_doc.get("animations", []):
        for sampler in anim.get("samplers", []):
            refs.update(sampler[k] for k in ("input", "output") if k in sampler)
    for node in json_doc.get("nodes", []):
        inst = node.get("extensions", {}).get("EXT_mesh_gpu_instancing", {})
        refs.update(inst.get("attributes", {}).values())
    return refs


def encode_like(array: np.ndarray, component_type: int, normalized: bool) -> np.ndarray:
    """Decoded accessor values (as :meth:`Document.accessor` gives them) back into ``component_type``.

    Normalized integers are re-quantised with glTF's formulas (round(v * max));
    a decoded value re-encodes to the code it came from.
    """
    a = np.asarray(array)
    if component_type == _FLOAT:
        return a.astype(np.float32)
    dtype = np.dtype(_INT_DTYPES[component_type])
    if normalized and a.dtype.kind == "f":
        info = np.iinfo(dtype)
        return np.clip(np.rint(a.astype(np.float64) * info.max), info.min, info.max).astype(dtype)
    return a.astype(dtype)


def _store(doc, array: np.ndarray, like: dict | None, *, target: int, replace: int | None) -> int:
    """Append ``array`` as an accessor shaped like ``like`` (componentType, normalized, min/max), or
    rewrite accessor ``replace`` in place with it. Returns the accessor index."""
    comp = _FLOAT if like is None else like["componentType"]
    normalized = bool(like is not None and like.get("normalized", False))
    data = encode_like(array, comp, normalized)
    min_max = like is not None and "min" in like and "max" in like
    new = doc.add_accessor(data, target=target, component_type=comp, normalized=normalized, min_max=min_max)
    if replace is None:
        return new
    accessors = doc.json["accessors"]
    if new != len(accessors) - 1:  # pragma: no cover - add_accessor appends
        raise RuntimeError("add_accessor did not append")
    fresh = accessors.pop()
    old = accessors[replace]
    layout = ("bufferView", "byteOffset", "componentType", "normalized", "count", "type", "min", "max", "sparse")
    merged = {k: fresh.get(k, v) for k, v in old.items() if k in fresh or k not in layout}  # old order, name kept
    merged.update({k: v for k, v in fresh.items() if k not in merged})
    old.clear()
    old.update(merged)
    return replace


def set_attribute(doc, prim: dict, name: str, array: np.ndarray, *, like: dict | None = None) -> int:
    """Give ``prim`` the attribute ``name`` = ``array`` (float32 unless ``like`` names another type).

    An existing accessor is rewritten in place when nothing else uses it, else
    the primitive gets a new one. Returns the accessor index.
    """
    attrs = prim.setdefault("attributes", {})
    old = attrs.get(name)
    replace = None
    if old is not None and accessor_references(doc.json)[old] == 1:
        replace = old
    attrs[name] = _store(doc, array, like, target=ARRAY_BUFFER, replace=replace)
    return attrs[name]


def primitive_arrays(doc, prim: dict) -> dict:
    """Every per-vertex array of ``prim``: ``{name: array}`` for attributes and ``(t, name): array`` for
    morph target ``t``'s deltas (decoded by :meth:`Document.accessor`)."""
    out = {name: doc.accessor(a) for name, a in prim.get("attributes", {}).items()}
    for t, target in enumerate(prim.get("targets", [])):
        out.update({(t, name): doc.accessor(a) for name, a in target.items()})
    return out


def split_primitive(doc, prim: dict, source: np.ndarray, triangles: np.ndarray,
                    new_attributes: dict | None = None) -> None:
    """Re-index every attribute and morph target of ``prim`` by ``source`` and store ``triangles``.

    source : (N',) int64, new vertex -> old vertex; triangles : (T, 3) into the
    new vertices (winding kept). ``new_attributes`` ({name: (N', k) array},
    float32) are set as they are (e.g. TANGENT, a new TEXCOORD_0). The
    primitive becomes indexed mode 4 (a strip or fan is written as its
    triangles). Accessors are copy-on-write (module docstring).
    """
    from bumptool.gltf.reindex import index_component_type, reindex_vertices

    new_attributes = dict(new_attributes or {})
    slots = [(prim.setdefault("attributes", {}), name) for name in prim.get("attributes", {})
             if name not in new_attributes]
    slots += [(target, name) for target in prim.get("targets", []) for name in target]
    olds = [holder[name] for holder, name in slots]
    decoded = {a: doc.accessor(a) for a in dict.fromkeys(olds)}
    likes = {a: dict(doc.json["accessors"][a]) for a in decoded}
    fresh = reindex_vertices(decoded, source)
    old_indices = prim.get("indices")
    refs = accessor_references(doc.json)
    mine = Counter(olds)
    if old_indices is not None:
        mine[old_indices] += 1
    done: dict[int, int] = {}
    for holder, name in slots:
        a = holder[name]
        if a not in done:
            replace = a if refs[a] == mine[a] else None
            done[a] = _store(doc, fresh[a], likes[a], target=ARRAY_BUFFER, replace=replace)
        holder[name] = done[a]
    for name, arr in new_attributes.items():
        set_attribute(doc, prim, name, arr)
    n_new = len(source)
    like = None if old_indices is None else dict(doc.json["accessors"][old_indices])
    comp = index_component_type(n_new, None if like is None else like["componentType"])
    index_like = {"componentType": comp}
    replace = old_indices if old_indices is not None and refs[old_indices] == mine[old_indices] \
        and old_indices not in done else None
    prim["indices"] = _store(doc, np.asarray(triangles, dtype=np.int64).reshape(-1), index_like,
                             target=ELEMENT_ARRAY_BUFFER, replace=replace)
    if "mode" in prim:
        prim["mode"] = 4
