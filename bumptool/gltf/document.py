"""A glTF asset held as a document: its JSON as read plus its buffers' bytes.

Operations edit ``Document.json`` in place and append data with
:meth:`Document.add_accessor` / :meth:`Document.add_image`; whatever they do
not touch is written back verbatim (key order, unknown extensions, extras,
names, array order).

Reading (:func:`read_document`): GLB (magic, version, declared length and
chunk lengths checked) or .gltf with external .bin files and ``data:``
URIs. Buffer and image URIs must stay inside the asset's folder
(:mod:`bumptool.gltf.uris`). Every bufferView and accessor is bounds-checked
and decoded once, and every image is checked (:mod:`bumptool.gltf.image_check`),
so that a bad file fails at read with one line naming the file and the JSON
member (``accessors[3]``, ``image 0``), never later with an internal error.
Compressed primitives (KHR_draco_mesh_compression, EXT_meshopt_compression)
are carried as they are; :func:`bumptool.gltf.compression.decode_compressed`
decodes one on demand.

Writing (:func:`write_document`): the buffers are laid out anew. Every
bufferView that something references (any JSON member named
``bufferView``, which covers accessors, sparse, images, Draco and unknown
extensions that follow the glTF naming) is kept, in its original order,
4-byte aligned, in one buffer; unreferenced views are dropped. GLB: JSON
chunk padded with spaces, BIN chunk with zeros. .gltf: the buffer goes to
``<stem>.bin`` beside it. External image files: a .glb embeds them (a new
bufferView each, with its mimeType); a .gltf keeps their uri, and the file
is copied beside the output (same relative path) when the output is in
another folder. An image that points outside its asset folder (only read
with ``allow_outside``) is embedded in both cases. Same document -> same
bytes. All files are written through :mod:`bumptool.fileio` and renamed only
when every one of them is complete.
"""

from __future__ import annotations

import contextlib
import copy
import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bumptool.errors import BumptoolError
from bumptool.gltf import accessors as acc_mod
from bumptool.gltf.image_check import image_problem, sniff_mime
from bumptool.gltf.uris import encode_uri_path, is_data_uri, read_uri, resolve_file_uri
from bumptool.names import GLTF_SUFFIXES

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942
ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
MESHOPT = "EXT_meshopt_compression"
DRACO = "KHR_draco_mesh_compression"


@dataclass
class Document:
    """A glTF asset: ``json`` as read (key order kept), ``buffers`` resolved to bytes.

    json : the glTF JSON; operations edit it in place.
    buffers : each buffer's bytes (GLB BIN chunk, external .bin or data: URI).
    source : the file it was read from (None for a document made in memory);
        image URIs resolve against its folder.
    warnings : what reading (or decoding) found or changed, one line each.
    allow_outside : URIs may point outside the asset folder (``--allow-outside``).
    decoded_views : bufferView index -> its decoded bytes, for EXT_meshopt_compression
        views (decoded on read with the ``meshopt`` package; the compressed
        data is what is written back).
    """

    json: dict
    buffers: list = field(default_factory=list)
    source: Path | None = None
    warnings: list = field(default_factory=list)
    allow_outside: bool = False
    decoded_views: dict = field(default_factory=dict)

    # -- reading ------------------------------------------------------------------------------------------
    def accessor(self, index: int) -> np.ndarray:
        """Decoded content of accessor ``index``: (count,) for SCALAR else (count, ncomp).

        Floats as float32; normalized integers as float32 in [0, 1] / [-1, 1]
        (glTF 2.0 §3.11); other integers in their own dtype (e.g. the
        KHR_mesh_quantization ones). byteStride, matrix column padding and
        sparse are applied; an accessor without bufferView is zeros (+ sparse).
        Raises BumptoolError naming the file and ``accessors[index]``.
        """
        with _about(self.source):
            _refuse_meshopt(self.json, index, self.decoded_views)
            return acc_mod.decode_accessor(self.json, self.buffers, index, self.decoded_views)

    def image_bytes(self, index: int) -> bytes:
        """The bytes of image ``index`` (its bufferView, data: URI or file, resolved inside the asset folder)."""
        with _about(self.source):
            images = self.json.get("images") or []
            if not isinstance(index, int) or not 0 <= index < len(images):
                raise BumptoolError(f"image {index!r} does not exist (the file has {len(images)})")
            image = images[index]
            if "bufferView" in image:
                return bytes(acc_mod.view_bytes(self.json, self.buffers, image["bufferView"], f"image {index}",
                                                self.decoded_views))
            uri = image.get("uri")
            if not isinstance(uri, str):
                raise BumptoolError(f"image {index} has neither a bufferView nor a uri")
            if not is_data_uri(uri) and self.source is None:
                raise BumptoolError(f"image {index} uri '{uri}' cannot be resolved (the document has no file)")
            base = self.source.parent if self.source is not None else Path(".")
            return read_uri(uri, base, f"image {index}", allow_outside=self.allow_outside)

    # -- appending ----------------------------------------------------------------------------------------
    def _add_view(self, data: bytes, *, target: int | None = None, byte_stride: int | None = None) -> int:
        self.buffers.append(bytes(data))
        self.json.setdefault("buffers", []).append({"byteLength": len(data)})
        view: dict = {"buffer": len(self.buffers) - 1, "byteLength": len(data)}
        if byte_stride is not None:
            view["byteStride"] = byte_stride
        if target is not None:
            view["target"] = int(target)
        views = self.json.setdefault("bufferViews", [])
        views.append(view)
        return len(views) - 1

    def add_accessor(self, array: np.ndarray, *, target: int | None = None, component_type: int | None = None,
                     normalized: bool = False, min_max: bool = False) -> int:
        """Append ``array`` as a new bufferView + accessor; return the accessor index.

        array : (N,) or (N, k) (k = 2, 3, 4 -> VEC, 9 -> MAT3, 16 -> MAT4).
        target : bufferView target (34962 vertex data, 34963 indices). Vertex
            data whose element is not a multiple of 4 bytes gets a padded stride.
        component_type : glTF componentType; default from the dtype (floats -> 5126).
        normalized : ``array`` holds floats in [0,1]/[-1,1], stored as normalized integers.
        min_max : write ``min``/``max`` (required for POSITION), of the decoded values.
        """
        data, ctype, type_name, count = acc_mod.encode_array(array, component_type, normalized=normalized)
        stride = None
        if target == ARRAY_BUFFER and count:
            elem = len(data) // count
            if elem % 4:
                stride = elem + 4 - elem % 4
                rows = np.frombuffer(data, np.uint8).reshape(count, elem)
                data = np.pad(rows, ((0, 0), (0, stride - elem))).tobytes()
        accessor: dict = {"bufferView": self._add_view(data, target=target, byte_stride=stride),
                          "componentType": ctype, "count": count, "type": type_name}
        if normalized:
            accessor["normalized"] = True
        accessors = self.json.setdefault("accessors", [])
        accessors.append(accessor)
        index = len(accessors) - 1
        if min_max and count:
            values = self.accessor(index).reshape(count, -1)
            accessor["min"] = [_json_number(v) for v in values.min(axis=0)]
            accessor["max"] = [_json_number(v) for v in values.max(axis=0)]
        return index

    def add_image(self, data: bytes, mime_type: str, name: str | None = None) -> int:
        """Append an embedded image (a new bufferView); return the image index."""
        image: dict = {"bufferView": self._add_view(data), "mimeType": mime_type}
        if name is not None:
            image["name"] = name
        images = self.json.setdefault("images", [])
        images.append(image)
        return len(images) - 1

    def add_texture(self, image: int, sampler: int | None = None) -> int:
        """Append a texture of ``image`` (with ``sampler`` when given); return the texture index."""
        texture: dict = {}
        if sampler is not None:
            texture["sampler"] = int(sampler)
        texture["source"] = int(image)
        textures = self.json.setdefault("textures", [])
        textures.append(texture)
        return len(textures) - 1


def _json_number(v) -> int | float:
    return int(v) if np.issubdtype(type(v), np.integer) else float(v)


@contextlib.contextmanager
def _about(path):
    """Give a BumptoolError raised inside without a file the file ``path``."""
    try:
        yield
    except BumptoolError as e:
        if e.path is None and path is not None:
            raise type(e)(e.message, path) from None
        raise


def _refuse_meshopt(json_doc: dict, index: int, decoded: dict) -> None:
    """BumptoolError when accessor ``index`` reads a meshopt view that could not be decoded (no decoder)."""
    accessors = json_doc.get("accessors") or []
    if not isinstance(index, int) or not 0 <= index < len(accessors):
        return
    views = json_doc.get("bufferViews") or []
    acc = accessors[index]
    refs = [acc.get("bufferView")]
    sparse = acc.get("sparse") or {}
    refs += [(sparse.get("indices") or {}).get("bufferView"), (sparse.get("values") or {}).get("bufferView")]
    for v in refs:
        if (isinstance(v, int) and 0 <= v < len(views) and v not in decoded
                and MESHOPT in ((views[v] or {}).get("extensions") or {})):
            from bumptool.gltf.compression import INSTALL_MESHOPT

            raise BumptoolError(f"accessors[{index}] reads EXT_meshopt_compression data (bufferViews[{v}]) and "
                                f"the meshopt decoder is not installed: {INSTALL_MESHOPT}")


# ------------------------------------------------------------------------------------------------------------
# reading

MAX_JSON_DEPTH = 200
"""Deeper JSON (glTF itself needs about 10 levels; extras may nest) is refused at read, so that copying and
writing it can never exhaust Python's recursion limit."""


def _check_depth(doc, what: str) -> None:
    stack = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_JSON_DEPTH:
            raise BumptoolError(f"{what} nests JSON deeper than {MAX_JSON_DEPTH} levels")
        children = node.values() if isinstance(node, dict) else node
        stack.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))


def _parse_json(raw: bytes, what: str) -> dict:
    def no_constant(name):
        raise ValueError(f"{name} is not valid JSON")

    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise BumptoolError(f"{what} is not UTF-8 (byte {e.start})") from None
    text = text.lstrip("\ufeff")
    try:
        doc = json.loads(text, parse_constant=no_constant)
    except ValueError as e:
        raise BumptoolError(f"{what} is not valid JSON: {str(e).splitlines()[0]}") from None
    except RecursionError:
        raise BumptoolError(f"{what} nests JSON deeper than {MAX_JSON_DEPTH} levels") from None
    _check_depth(doc, what)
    if not isinstance(doc, dict):
        raise BumptoolError(f"{what} is not a JSON object")
    return doc


def _parse_glb(data: bytes) -> tuple[dict, bytes | None]:
    if len(data) < 12:
        raise BumptoolError(f"truncated GLB: {len(data)} bytes, the header alone is 12")
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    if magic != GLB_MAGIC:
        raise BumptoolError("not a GLB file (no 'glTF' magic)")
    if version != 2:
        raise BumptoolError(f"GLB version {version} is not supported (glTF 2.0 only)")
    if length > len(data):
        raise BumptoolError(f"truncated GLB: the header says {length} bytes, the file has {len(data)}")
    if length < len(data):
        raise BumptoolError(f"GLB header says {length} bytes, the file has {len(data)} (trailing data)")
    pos = 12
    json_doc = None
    bin_chunk = None
    index = 0
    while pos < length:
        if pos + 8 > length:
            raise BumptoolError(f"truncated GLB: chunk {index} header at byte {pos} is cut off")
        clen, ctype = struct.unpack_from("<II", data, pos)
        if pos + 8 + clen > length:
            raise BumptoolError(f"bad GLB chunk {index}: its length {clen} reaches past the end of the file "
                                f"({length - pos - 8} bytes left)")
        body = data[pos + 8:pos + 8 + clen]
        if index == 0:
            if ctype != CHUNK_JSON:
                raise BumptoolError("bad GLB: the first chunk is not JSON")
            json_doc = _parse_json(body.rstrip(b" \x00"), "GLB JSON chunk")
        elif ctype == CHUNK_BIN and index == 1:
            bin_chunk = body
        elif ctype in (CHUNK_JSON, CHUNK_BIN):
            raise BumptoolError(f"bad GLB: chunk {index} is a second {'JSON' if ctype == CHUNK_JSON else 'BIN'} chunk")
        pos += 8 + clen
        index += 1
    if json_doc is None:
        raise BumptoolError("bad GLB: no JSON chunk")
    return json_doc, bin_chunk


def _load_buffers(json_doc: dict, bin_chunk: bytes | None, base: Path, allow_outside: bool) -> list[bytes]:
    buffers = json_doc.get("buffers", [])
    if not isinstance(buffers, list):
        raise BumptoolError("buffers is not an array")
    out = []
    for i, buf in enumerate(buffers):
        if not isinstance(buf, dict):
            raise BumptoolError(f"buffers[{i}] is not an object")
        length = buf.get("byteLength")
        if isinstance(length, bool) or not isinstance(length, int) or length < 1:
            raise BumptoolError(f"buffers[{i}].byteLength must be an integer >= 1, got {length!r}")
        uri = buf.get("uri")
        if uri is None:
            fallback = bool(((buf.get("extensions") or {}).get(MESHOPT) or {}).get("fallback"))
            if i == 0 and bin_chunk is not None:
                data = bin_chunk
            elif fallback:
                out.append(b"")  # EXT_meshopt_compression placeholder: its views hold compressed data elsewhere
                continue
            else:
                raise BumptoolError(f"buffers[{i}] has no uri and the file has no GLB BIN chunk for it")
        elif not isinstance(uri, str):
            raise BumptoolError(f"buffers[{i}].uri is not a string")
        else:
            data = read_uri(uri, base, f"buffer {i}", allow_outside=allow_outside)
        if len(data) < length:
            raise BumptoolError(f"buffers[{i}] holds {len(data)} bytes, its byteLength says {length}")
        out.append(data[:length])
    return out


def _check_views(json_doc: dict, buffers: list[bytes]) -> None:
    views = json_doc.get("bufferViews", [])
    if not isinstance(views, list):
        raise BumptoolError("bufferViews is not an array")
    for j, view in enumerate(views):
        if isinstance(view, dict) and MESHOPT in (view.get("extensions") or {}):
            ext = view["extensions"][MESHOPT]
            b = ext.get("buffer") if isinstance(ext, dict) else None
            if not isinstance(b, int) or not 0 <= b < len(buffers):
                raise BumptoolError(f"bufferViews[{j}].extensions.{MESHOPT} names buffer {b!r}")
            off, n = ext.get("byteOffset", 0), ext.get("byteLength")
            if not isinstance(off, int) or not isinstance(n, int) or off < 0 or off + n > len(buffers[b]):
                raise BumptoolError(f"bufferViews[{j}].extensions.{MESHOPT} reaches past the end of buffers[{b}]")
            continue
        acc_mod.view_bytes(json_doc, buffers, j, f"bufferViews[{j}]")


def _check_accessors(json_doc: dict, buffers: list[bytes], decoded: dict) -> None:
    accessors = json_doc.get("accessors", [])
    if not isinstance(accessors, list):
        raise BumptoolError("accessors is not an array")
    for i, acc in enumerate(accessors):
        try:
            _refuse_meshopt(json_doc, i, decoded)
        except BumptoolError:
            continue  # carried verbatim; decoding it is refused where it is needed
        if isinstance(acc, dict) and "bufferView" not in acc and "sparse" not in acc:
            acc_mod.decode_accessor(json_doc, buffers, i, decoded, header_only=True)  # zeros (e.g. Draco)
        else:
            acc_mod.decode_accessor(json_doc, buffers, i, decoded)


_ARRAYS = ("accessors", "animations", "bufferViews", "buffers", "cameras", "images", "materials", "meshes", "nodes",
           "samplers", "scenes", "skins", "textures")
"""The glTF 2.0 top-level arrays of objects."""


def _index(value, what: str, n: int, of: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < n:
        raise BumptoolError(f"{what} names {of} {value!r}, the file has {n}")


def _check_structure(json_doc: dict) -> None:
    """The arrays are arrays of objects, and the references the reader follows point at existing objects."""
    for key in _ARRAYS:
        arr = json_doc.get(key, [])
        if not isinstance(arr, list):
            raise BumptoolError(f"{key} is not an array")
        for i, obj in enumerate(arr):
            if not isinstance(obj, dict):
                raise BumptoolError(f"{key}[{i}] is not an object")
    n = {key: len(json_doc.get(key, [])) for key in _ARRAYS}
    for m, mesh in enumerate(json_doc.get("meshes", [])):
        prims = mesh.get("primitives")
        if not isinstance(prims, list) or not all(isinstance(p, dict) for p in prims):
            raise BumptoolError(f"meshes[{m}].primitives is not an array of objects")
        for p, prim in enumerate(prims):
            where = f"meshes[{m}].primitives[{p}]"
            attrs = prim.get("attributes")
            if not isinstance(attrs, dict):
                raise BumptoolError(f"{where}.attributes is not an object")
            targets = prim.get("targets", [])
            if not isinstance(targets, list) or not all(isinstance(t, dict) for t in targets):
                raise BumptoolError(f"{where}.targets is not an array of objects")
            counts = {}
            for label, group in [("attributes", attrs)] + [(f"targets[{k}]", t) for k, t in enumerate(targets)]:
                for name, a in group.items():
                    _index(a, f"{where}.{label}.{name}", n["accessors"], "accessor")
                    counts[f"{label}.{name}"] = json_doc["accessors"][a].get("count")
            if len(set(counts.values())) > 1:  # glTF 2.0 §3.7.2.1: every attribute has the same count
                (k0, c0), (k1, c1) = next(iter(counts.items())), next((k, c) for k, c in counts.items()
                                                                      if c != next(iter(counts.values())))
                raise BumptoolError(f"{where}.{k1} has {c1} elements, {k0} has {c0} (they must be equal)")
            if "indices" in prim:
                _index(prim["indices"], f"{where}.indices", n["accessors"], "accessor")
            if "material" in prim:
                _index(prim["material"], f"{where}.material", n["materials"], "material")
    for i, node in enumerate(json_doc.get("nodes", [])):
        children = node.get("children", [])
        if not isinstance(children, list):
            raise BumptoolError(f"nodes[{i}].children is not an array")
        for c in children:
            _index(c, f"nodes[{i}].children", n["nodes"], "node")
        for key, of in (("mesh", "meshes"), ("camera", "cameras"), ("skin", "skins")):
            if key in node:
                _index(node[key], f"nodes[{i}].{key}", n[of], key)
        for key, size in (("matrix", 16), ("translation", 3), ("rotation", 4), ("scale", 3)):
            v = node.get(key)
            if v is not None and (not isinstance(v, list) or len(v) != size
                                  or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
                raise BumptoolError(f"nodes[{i}].{key} must be {size} numbers")
    for s, scene in enumerate(json_doc.get("scenes", [])):
        nodes = scene.get("nodes", [])
        if not isinstance(nodes, list):
            raise BumptoolError(f"scenes[{s}].nodes is not an array")
        for c in nodes:
            _index(c, f"scenes[{s}].nodes", n["nodes"], "node")
    if "scene" in json_doc:
        _index(json_doc["scene"], "scene", n["scenes"], "scene")
    for i, tex in enumerate(json_doc.get("textures", [])):
        if "source" in tex:
            _index(tex["source"], f"textures[{i}].source", n["images"], "image")


def _check_images(doc: Document, keep_broken: bool) -> None:
    for i, image in enumerate(doc.json.get("images") or []):
        if not isinstance(image, dict):
            raise BumptoolError(f"images[{i}] is not an object")
        data = doc.image_bytes(i)
        problem = image_problem(data)
        if problem is None:
            continue
        where = "embedded" if ("bufferView" in image or is_data_uri(image.get("uri", ""))) else \
            f"uri '{image.get('uri')}'"
        msg = f"image {i} ({where}) {problem}"
        if not keep_broken:
            raise BumptoolError(msg + " (--keep-broken-images carries it over as it is)")
        doc.warnings.append(f"{doc.source}: {msg}; kept as it is (--keep-broken-images)")


def read_document(path, *, allow_outside: bool = False, keep_broken_images: bool = False) -> Document:
    """Read a .glb or .gltf (+ external .bin / data: URIs) into a :class:`Document`.

    URIs must resolve inside the asset's folder (no absolute path, no ``..``
    out of it, no symlink out of it) unless ``allow_outside``. Every
    accessor and bufferView is bounds-checked, every image checked for
    being a whole PNG/JPEG/WebP: a broken one is an error naming its index,
    or a warning with ``keep_broken_images``. Every problem raises
    BumptoolError with one line naming the file and the JSON member.
    """
    path = Path(path)
    with _about(path):
        if not path.exists():
            raise BumptoolError("no such file")
        if path.is_dir():
            raise BumptoolError("is a folder, not a glTF file")
        try:
            data = path.read_bytes()
        except OSError as e:
            raise BumptoolError(f"cannot read: {e.strerror or e}") from None
        if data[:4] == GLB_MAGIC or path.suffix.lower() == ".glb":
            json_doc, bin_chunk = _parse_glb(data)
        else:
            json_doc, bin_chunk = _parse_json(data, "the file"), None
        asset = json_doc.get("asset")
        version = asset.get("version") if isinstance(asset, dict) else None
        if not isinstance(version, str) or not version.startswith("2."):
            raise BumptoolError(f"not a glTF 2.0 asset (asset.version is {version!r})")
        _check_structure(json_doc)
        buffers = _load_buffers(json_doc, bin_chunk, path.parent, allow_outside)
        _check_views(json_doc, buffers)
        from bumptool.gltf.compression import decode_meshopt_views

        decoded = decode_meshopt_views(json_doc, buffers)
        _check_accessors(json_doc, buffers, decoded)
        doc = Document(json_doc, buffers, path, [], allow_outside, decoded)
        _check_images(doc, keep_broken_images)
    return doc


# ------------------------------------------------------------------------------------------------------------
# primitives

def primitive_triangles(doc: Document, primitive: dict) -> np.ndarray | None:
    """(T, 3) int64 corner indices of a primitive for modes 4/5/6, None for points and lines.

    Strips (5) and fans (6) are expanded as glTF 2.0 §3.7.2.1 defines,
    keeping the winding: strip triangle i is (i, i+1, i+2) for even i and
    (i, i+2, i+1) for odd i (p_i = {v_i, v_{i+1+i%2}, v_{i+2-i%2}}); fan
    triangle i is (i+1, i+2, 0). Without ``indices``
    the corners are 0..count-1 of POSITION. Raises BumptoolError when an
    index reaches past the primitive's vertex count.
    """
    mode = primitive.get("mode", 4)
    if mode not in (4, 5, 6):
        return None
    attrs = primitive.get("attributes") or {}
    with _about(doc.source):
        if "POSITION" not in attrs:
            raise BumptoolError("a triangle primitive has no POSITION attribute")
        accessors = doc.json.get("accessors") or []
        pi = attrs["POSITION"]
        if not isinstance(pi, int) or not 0 <= pi < len(accessors):
            raise BumptoolError(f"a primitive's POSITION names accessor {pi!r}, the file has {len(accessors)}")
        n_vertices = int(accessors[pi].get("count", 0))
        if "indices" in primitive:
            idx = doc.accessor(primitive["indices"]).astype(np.int64).reshape(-1)
            if len(idx) and (int(idx.max()) >= n_vertices):
                raise BumptoolError(f"accessors[{primitive['indices']}] (indices) holds index {int(idx.max())}, "
                                    f"the primitive has {n_vertices} vertices")
        else:
            idx = np.arange(n_vertices, dtype=np.int64)
    n = len(idx)
    if mode == 4:
        return idx[:n - n % 3].reshape(-1, 3)
    if n < 3:
        return np.zeros((0, 3), np.int64)
    i = np.arange(n - 2)
    if mode == 5:
        odd = i % 2
        return np.stack([idx[i], idx[i + 1 + odd], idx[i + 2 - odd]], axis=1)
    return np.stack([idx[i + 1], idx[i + 2], np.full(n - 2, idx[0])], axis=1)


# ------------------------------------------------------------------------------------------------------------
# writing

def _walk_views(node, fn) -> None:
    """Call ``fn(dict)`` on every dict of ``node`` that has an int member named ``bufferView``."""
    if isinstance(node, dict):
        v = node.get("bufferView")
        if isinstance(v, int) and not isinstance(v, bool):
            fn(node)
        for value in node.values():
            if isinstance(value, (dict, list)):
                _walk_views(value, fn)
    elif isinstance(node, list):
        for value in node:
            if isinstance(value, (dict, list)):
                _walk_views(value, fn)


def _replace_key(d: dict, key: str, new: dict) -> dict:
    """``d`` with member ``key`` replaced, at its position, by the members of ``new``."""
    out = {}
    for k, v in d.items():
        if k == key:
            out.update(new)
        elif k not in new:
            out[k] = v
    for k, v in new.items():
        out.setdefault(k, v)
    return out


def _with_members(d: dict, values: dict, *, after: str | None = None) -> dict:
    """``d`` with ``values`` set: existing keys keep their place, new ones go after ``after`` (or at the end)."""
    out = {}
    pending = {k: v for k, v in values.items() if k not in d}
    for k, v in d.items():
        out[k] = values.get(k, v)
        if k == after:
            out.update(pending)
            pending = {}
    out.update(pending)
    return out


def _image_plan(doc: Document, out_dir: Path, glb: bool) -> tuple[dict[int, bytes], list[tuple[Path, bytes]]]:
    """(images to embed: index -> bytes, files to copy beside a .gltf output)."""
    embed: dict[int, bytes] = {}
    copies: list[tuple[Path, bytes]] = []
    src_dir = doc.source.parent if doc.source is not None else None
    same_dir = src_dir is not None and os.path.realpath(src_dir) == os.path.realpath(out_dir)
    for i, image in enumerate(doc.json.get("images") or []):
        uri = image.get("uri") if "bufferView" not in image else None
        if not isinstance(uri, str) or is_data_uri(uri):
            continue
        data = doc.image_bytes(i)
        if glb:
            embed[i] = data
            continue
        inside = True
        try:
            resolve_file_uri(uri, src_dir, f"image {i}", allow_outside=False)
        except BumptoolError:
            inside = False
        if not inside:
            embed[i] = data
        elif not same_dir:
            rel = os.path.normpath(_unquote(uri))  # inside the folder (checked): no leading ".."
            copies.append((out_dir / rel, data))
    return embed, copies


def _unquote(uri: str) -> str:
    from urllib.parse import unquote

    return unquote(uri)


def layout(doc: Document, *, glb: bool, bin_uri: str | None, out_dir: Path) -> tuple[dict, bytes, list]:
    """(output JSON, the one buffer's bytes, [(path, bytes) image copies]) for writing ``doc``.

    Referenced bufferViews only, in their original order, each 4-byte
    aligned, all in buffer 0; ``bin_uri`` is buffer 0's uri (None in a GLB).
    """
    out = copy.deepcopy(doc.json)
    embed, copies = _image_plan(doc, out_dir, glb)
    views = out.get("bufferViews") or []
    referenced: set[int] = set()
    _walk_views(out, lambda d: referenced.add(d["bufferView"]))
    for j in referenced:
        if not 0 <= j < len(views):
            raise BumptoolError(f"a member names bufferView {j}, the document has {len(views)}")
    blob = bytearray()
    new_views: list[dict] = []
    remap: dict[int, int] = {}
    meshopt_fallback = 0

    def append(data) -> int:
        blob.extend(b"\0" * ((-len(blob)) % 4))
        start = len(blob)
        blob.extend(data)
        return start

    for j in sorted(referenced):
        view = views[j]
        ext = (view.get("extensions") or {}).get(MESHOPT)
        if isinstance(ext, dict):
            src = memoryview(doc.buffers[ext["buffer"]])[ext.get("byteOffset", 0):
                                                         ext.get("byteOffset", 0) + ext["byteLength"]]
            start = append(src)
            view = copy.deepcopy(view)
            view["extensions"][MESHOPT] = _with_members(ext, {"buffer": 0, "byteOffset": start}, after="buffer")
            if len(doc.buffers[view["buffer"]]):  # a real fallback (readers without meshopt use it): kept
                vstart = append(acc_mod.view_bytes(doc.json, doc.buffers, j, f"bufferViews[{j}]"))
                new = _with_members(view, {"buffer": 0, "byteOffset": vstart}, after="buffer")
            else:  # the fallback buffer holds no data: a placeholder buffer 1 (EXT_meshopt_compression fallback)
                meshopt_fallback += (-meshopt_fallback) % 4
                vstart = meshopt_fallback
                meshopt_fallback += view["byteLength"]
                new = _with_members(view, {"buffer": 1, "byteOffset": vstart}, after="buffer")
        else:
            data = acc_mod.view_bytes(doc.json, doc.buffers, j, f"bufferViews[{j}]")
            start = append(data)
            new = _with_members(view, {"buffer": 0, "byteOffset": start}, after="buffer")
        if not new.get("byteOffset"):
            new.pop("byteOffset", None)
        remap[j] = len(new_views)
        new_views.append(new)
    _walk_views(out, lambda d: d.__setitem__("bufferView", remap[d["bufferView"]]))
    images = out.get("images") or []
    for i, data in sorted(embed.items()):
        mime = images[i].get("mimeType") or sniff_mime(data) or "image/png"
        start = append(data)
        new_views.append({"buffer": 0, "byteOffset": start, "byteLength": len(data)} if start else
                         {"buffer": 0, "byteLength": len(data)})
        images[i] = _replace_key(images[i], "uri", {"bufferView": len(new_views) - 1, "mimeType": mime})
    old_buffers = out.get("buffers") or [{}]
    if new_views:
        first = next((b for b in old_buffers if not ((b.get("extensions") or {}).get(MESHOPT) or {})
                      .get("fallback")), {})
        buf0 = {} if bin_uri is None or "uri" in first else {"uri": bin_uri}
        for k, v in first.items():
            if k == "uri":
                if bin_uri is not None:
                    buf0["uri"] = bin_uri
            else:
                buf0[k] = len(blob) if k == "byteLength" else v
        buf0.setdefault("byteLength", len(blob))
        new_buffers = [buf0]
        if meshopt_fallback:
            new_buffers.append({"byteLength": meshopt_fallback, "extensions": {MESHOPT: {"fallback": True}}})
        out["buffers"] = new_buffers
        out["bufferViews"] = new_views
    else:
        out.pop("buffers", None)
        out.pop("bufferViews", None)
    if not any(MESHOPT in (v.get("extensions") or {}) for v in new_views):
        _drop_extension_name(out, MESHOPT)  # no compressed view left (e.g. its primitives were decoded)
    return out, bytes(blob), copies


def _drop_extension_name(json_doc: dict, name: str) -> None:
    """Remove ``name`` from extensionsUsed / extensionsRequired (and drop a list left empty)."""
    for key in ("extensionsUsed", "extensionsRequired"):
        lst = json_doc.get(key)
        if isinstance(lst, list) and name in lst:
            lst.remove(name)
            if not lst:
                del json_doc[key]


def _json_bytes(json_doc: dict, *, indent: int | None) -> bytes:
    try:
        text = json.dumps(json_doc, ensure_ascii=False, allow_nan=False, indent=indent,
                          separators=(",", ": ") if indent else (",", ":"))
    except ValueError:
        raise BumptoolError("the document holds a NaN or infinite number, which JSON cannot store") from None
    return text.encode("utf-8")


def _glb_bytes(json_doc: dict, blob: bytes) -> bytes:
    """A GLB file: JSON chunk (padded with spaces) + BIN chunk (padded with zeros) when ``blob`` is non-empty."""
    j = _json_bytes(json_doc, indent=None)
    j += b" " * ((-len(j)) % 4)
    parts = [struct.pack("<II", len(j), CHUNK_JSON), j]
    if blob:
        b = blob + b"\0" * ((-len(blob)) % 4)
        parts += [struct.pack("<II", len(b), CHUNK_BIN), b]
    body = b"".join(parts)
    return struct.pack("<4sII", GLB_MAGIC, 2, 12 + len(body)) + body


def _write_new(tmp: Path, data: bytes, write_all) -> None:
    """Write ``data`` to the new temp file ``tmp``; an OSError carries ``tmp`` as its filename."""
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        write_all(fd, data)
    except OSError as e:
        e.filename = os.fspath(tmp)
        raise
    finally:
        os.close(fd)


def write_document(doc: Document, out_path) -> list[str]:
    """Write ``doc`` as .glb, or .gltf + ``<stem>.bin`` beside it; return the paths written.

    Buffers are laid out anew (see the module doc); every other JSON member
    is written as it is. Deterministic bytes. Nothing is renamed into place
    until every file is complete (:func:`bumptool.fileio.atomic_outputs`:
    fsync, rename, a full disk is ``no space left on device (needed ~N MB)``);
    an output path (or the .bin beside a .gltf) that is a folder is an error
    before anything is written.
    """
    from bumptool.fileio import atomic_outputs, write_all

    out = Path(out_path)
    ext = out.suffix.lower()
    if ext not in GLTF_SUFFIXES:
        raise BumptoolError(f"a glTF output must end in {' or '.join(GLTF_SUFFIXES)}, not {ext or '(none)'!r}", out)
    if out.is_dir():
        raise BumptoolError("is a folder; give a file name for the glTF output", out)
    glb = ext == ".glb"
    bin_path = None if glb else out.with_name(out.stem + ".bin")
    if bin_path is not None and bin_path.is_dir():
        raise BumptoolError(f"the buffer file beside it, {bin_path.name}, is a folder", out)
    with _about(out):
        json_out, blob, copies = layout(doc, glb=glb, bin_uri=None if glb else encode_uri_path(bin_path.name),
                                        out_dir=out.parent if str(out.parent) else Path("."))
        files: list[tuple[Path, bytes]] = []
        if glb:
            files.append((out, _glb_bytes(json_out, blob)))
        else:
            files.append((out, _json_bytes(json_out, indent=2) + b"\n"))
            if blob:
                files.append((bin_path, blob))
            for target, data in copies:
                if target.is_dir():
                    raise BumptoolError(f"the image copy {target} is a folder")
                files.append((target, data))
    main, copies = files[:2] if not glb else files[:1], files[2:] if not glb else []
    with atomic_outputs([p for p, _ in main], expected_bytes=[len(d) for _, d in main]) as temps:
        if copies:  # renamed first (their folders made as needed), then the .gltf and its .bin together
            with atomic_outputs([p for p, _ in copies], make_dirs=True,
                                expected_bytes=[len(d) for _, d in copies]) as copy_temps:
                for tmp, (_, data) in zip(copy_temps, copies, strict=True):
                    _write_new(tmp, data, write_all)
        for tmp, (_, data) in zip(temps, main, strict=True):
            _write_new(tmp, data, write_all)
    written = [os.fspath(p) for p, _ in main + copies]
    return written
