"""glTF accessors <-> numpy arrays: every layout glTF 2.0 allows, with bounds checked.

Decoding covers every componentType, byteStride (interleaved views), the
column padding of small-component matrices (spec §3.6.2.4), normalized
integers (spec §3.11: ``f = max(c / (2**(b-1) - 1), -1)`` signed,
``f = c / (2**b - 1)`` unsigned, computed in float64 and rounded to
float32), sparse substitution (on a bufferView or on zeros) and the integer
attributes that KHR_mesh_quantization allows (returned in their own dtype).

Every problem is a :class:`~bumptool.errors.BumptoolError` naming
``accessors[i]`` (or ``bufferViews[j]``); the caller adds the file.
"""

from __future__ import annotations

import numpy as np

from bumptool.errors import BumptoolError

COMPONENT_DTYPES = {
    5120: np.dtype("<i1"), 5121: np.dtype("<u1"), 5122: np.dtype("<i2"),
    5123: np.dtype("<u2"), 5125: np.dtype("<u4"), 5126: np.dtype("<f4"),
}
"""glTF componentType -> little-endian numpy dtype."""

COMPONENT_TYPES = {dt: code for code, dt in COMPONENT_DTYPES.items()}
TYPE_SHAPES = {"SCALAR": (1, 1), "VEC2": (1, 2), "VEC3": (1, 3), "VEC4": (1, 4),
               "MAT2": (2, 2), "MAT3": (3, 3), "MAT4": (4, 4)}
"""accessor.type -> (columns, rows); vectors are one column."""

TYPE_WIDTHS = {name: c * r for name, (c, r) in TYPE_SHAPES.items()}
MAX_ZERO_BYTES = 2 ** 31
"""An accessor without bufferView (zeros, + sparse) larger than this (2 GiB) is refused before allocation:
its count costs nothing in the file, so a hostile one would otherwise exhaust memory."""
_SPARSE_INDEX_TYPES = (5121, 5123, 5125)


def _int(value, what: str, *, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise BumptoolError(f"{what} must be an integer >= {minimum}, got {value!r}")
    return value


def element_layout(type_name: str, component_type: int) -> tuple[int, int, int]:
    """(columns, rows, column stride in bytes) of one element; matrix columns are padded to 4 bytes."""
    cols, rows = TYPE_SHAPES[type_name]
    size = COMPONENT_DTYPES[component_type].itemsize
    col = rows * size
    if cols > 1 and col % 4:
        col += 4 - col % 4
    return cols, rows, col


def view_bytes(json_doc: dict, buffers: list, index: int, what: str, decoded: dict | None = None) -> memoryview:
    """The bytes of bufferView ``index`` (bounds checked against its buffer's data).

    ``decoded``: bufferView index -> bytes already decoded (EXT_meshopt_compression views), used instead.
    """
    views = json_doc.get("bufferViews") or []
    if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(views):
        raise BumptoolError(f"{what} names bufferView {index!r}, the file has {len(views)}")
    if decoded and index in decoded:
        return memoryview(decoded[index])
    view = views[index]
    label = f"bufferViews[{index}]"
    if not isinstance(view, dict):
        raise BumptoolError(f"{label} is not an object")
    buf = view.get("buffer")
    if not isinstance(buf, int) or isinstance(buf, bool) or not 0 <= buf < len(buffers):
        raise BumptoolError(f"{label} names buffer {buf!r}, the file has {len(buffers)}")
    offset = _int(view.get("byteOffset", 0), f"{label}.byteOffset")
    length = _int(view.get("byteLength"), f"{label}.byteLength", minimum=1)
    data = buffers[buf]
    if offset + length > len(data):
        raise BumptoolError(f"{label} (bytes {offset}..{offset + length}) reaches past the end of "
                            f"buffers[{buf}] ({len(data)} bytes)")
    return memoryview(data)[offset:offset + length]


def _read_elements(raw: memoryview, offset: int, stride: int, count: int, type_name: str, component_type: int,
                   label: str) -> np.ndarray:
    """(count, width) array of the raw components (stored dtype) from ``raw``."""
    dtype = COMPONENT_DTYPES[component_type]
    cols, rows, col_stride = element_layout(type_name, component_type)
    elem = cols * col_stride
    width = cols * rows
    if count == 0:
        return np.zeros((0, width), dtype)
    end = offset + stride * (count - 1) + elem
    if end > len(raw):
        raise BumptoolError(f"{label} (count {count}, {elem}-byte elements every {stride} bytes from byte "
                            f"{offset}) reaches past the end of its bufferView ({len(raw)} bytes)")
    arr = np.frombuffer(raw, dtype=np.uint8)
    rows_bytes = np.lib.stride_tricks.as_strided(arr[offset:], shape=(count, elem), strides=(stride, 1))
    if col_stride != rows * dtype.itemsize:  # padded matrix columns: drop the padding
        rows_bytes = rows_bytes.reshape(count, cols, col_stride)[:, :, :rows * dtype.itemsize]
    return np.ascontiguousarray(rows_bytes).reshape(count, -1).view(dtype).reshape(count, width)


def normalize(values: np.ndarray) -> np.ndarray:
    """Normalized integers -> float32 by the glTF 2.0 formulas (§3.11)."""
    info = np.iinfo(values.dtype)
    f = values.astype(np.float64) / float(info.max)
    if info.min < 0:
        f = np.maximum(f, -1.0)
    return f.astype(np.float32)


def decode_accessor(json_doc: dict, buffers: list, index: int, decoded: dict | None = None, *,
                    header_only: bool = False) -> np.ndarray | None:
    """Decoded content of ``accessors[index]``: (count,) for SCALAR else (count, ncomp).

    Floats as float32, normalized integers as float32 (glTF's formula),
    other integers in their own dtype. Sparse substitution applied; no
    bufferView means zeros. ``decoded``: see :func:`view_bytes`.
    ``header_only``: check type, componentType and count, decode nothing
    (returns None). Raises BumptoolError naming ``accessors[index]``.
    """
    accessors = json_doc.get("accessors") or []
    label = f"accessors[{index}]"
    if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(accessors):
        raise BumptoolError(f"accessor {index!r} does not exist (the file has {len(accessors)})")
    acc = accessors[index]
    if not isinstance(acc, dict):
        raise BumptoolError(f"{label} is not an object")
    ctype = acc.get("componentType")
    if ctype not in COMPONENT_DTYPES:
        raise BumptoolError(f"{label} has an unknown componentType {ctype!r}")
    type_name = acc.get("type")
    if type_name not in TYPE_SHAPES:
        raise BumptoolError(f"{label} has an unknown type {type_name!r}")
    count = _int(acc.get("count"), f"{label}.count")
    dtype = COMPONENT_DTYPES[ctype]
    width = TYPE_WIDTHS[type_name]
    cols, _rows, col_stride = element_layout(type_name, ctype)
    if header_only:
        return None
    try:
        if "bufferView" in acc:
            raw = view_bytes(json_doc, buffers, acc["bufferView"], label, decoded)
            view = json_doc["bufferViews"][acc["bufferView"]]
            stride = view.get("byteStride")
            stride = cols * col_stride if stride is None else _int(stride, f"bufferViews[{acc['bufferView']}]"
                                                                   ".byteStride", minimum=1)
            offset = _int(acc.get("byteOffset", 0), f"{label}.byteOffset")
            values = _read_elements(raw, offset, stride, count, type_name, ctype, label).copy()
        else:
            if count * width * dtype.itemsize > MAX_ZERO_BYTES:
                raise BumptoolError(f"{label} has no bufferView and count {count}: its zeros would take "
                                    f"{count * width * dtype.itemsize / 2 ** 30:.1f} GiB")
            values = np.zeros((count, width), dtype)
        if "sparse" in acc:
            values = _apply_sparse(json_doc, buffers, acc["sparse"], values, type_name, ctype, label, decoded)
    except BumptoolError as e:
        msg = e.message if e.message.startswith(label) else f"{label}: {e.message}"
        raise BumptoolError(msg) from None
    if acc.get("normalized", False):
        if dtype.kind == "f" or dtype.itemsize == 4:
            raise BumptoolError(f"{label} is normalized but its componentType {ctype} cannot be")
        values = normalize(values)
    return values[:, 0] if type_name == "SCALAR" else values


def _apply_sparse(json_doc, buffers, sparse, values, type_name, ctype, label, decoded) -> np.ndarray:
    if not isinstance(sparse, dict):
        raise BumptoolError(f"{label}.sparse is not an object")
    n = _int(sparse.get("count"), f"{label}.sparse.count", minimum=1)
    ind = sparse.get("indices") or {}
    val = sparse.get("values") or {}
    ictype = ind.get("componentType")
    if ictype not in _SPARSE_INDEX_TYPES:
        raise BumptoolError(f"{label}.sparse.indices has componentType {ictype!r} (5121, 5123 or 5125 allowed)")
    iraw = view_bytes(json_doc, buffers, ind.get("bufferView"), f"{label}.sparse.indices", decoded)
    ioff = _int(ind.get("byteOffset", 0), f"{label}.sparse.indices.byteOffset")
    isize = COMPONENT_DTYPES[ictype].itemsize
    idx = _read_elements(iraw, ioff, isize, n, "SCALAR", ictype, f"{label}.sparse.indices")[:, 0]
    vraw = view_bytes(json_doc, buffers, val.get("bufferView"), f"{label}.sparse.values", decoded)
    voff = _int(val.get("byteOffset", 0), f"{label}.sparse.values.byteOffset")
    cols, _rows, col_stride = element_layout(type_name, ctype)
    sub = _read_elements(vraw, voff, cols * col_stride, n, type_name, ctype, f"{label}.sparse.values")
    if n and int(idx.max()) >= len(values):
        raise BumptoolError(f"{label}.sparse.indices holds index {int(idx.max())}, the accessor has "
                            f"{len(values)} elements")
    values[idx.astype(np.int64)] = sub
    return values


def encode_array(array: np.ndarray, component_type: int | None = None, *,
                 normalized: bool = False) -> tuple[bytes, int, str, int]:
    """Array -> (tightly packed little-endian bytes, componentType, type, count) for a new accessor.

    ``array``: (N,) or (N, k) with k in 1..4, or (N, 4|9|16) for a matrix
    (type chosen by width: 2,3,4 -> VEC, 9 -> MAT3, 16 -> MAT4). Without
    ``component_type`` the array's own dtype is used (float64 -> float32).
    ``normalized``: a float ``array`` holds values in [0, 1] / [-1, 1] and is
    quantized by rounding, the inverse of :func:`normalize`; an integer one
    is stored as it is.
    """
    a = np.asarray(array)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"accessor data must be (N,) or (N, k), got {a.shape}")
    width = a.shape[1]
    type_name = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 9: "MAT3", 16: "MAT4"}.get(width)
    if type_name is None:
        raise ValueError(f"no glTF accessor type has {width} components")
    if component_type is None:
        if a.dtype.kind == "f":
            component_type = 5126
        else:
            component_type = COMPONENT_TYPES.get(a.dtype.newbyteorder("<"))
            if component_type is None:
                raise ValueError(f"no glTF componentType for dtype {a.dtype}")
    dtype = COMPONENT_DTYPES[component_type]
    if normalized and a.dtype.kind == "f":
        info = np.iinfo(dtype)
        lo = -1.0 if info.min < 0 else 0.0
        a = np.round(np.clip(a.astype(np.float64), lo, 1.0) * info.max)
    cols, rows, col_stride = element_layout(type_name, component_type)
    out = np.ascontiguousarray(a.astype(dtype))
    if col_stride != rows * dtype.itemsize:
        padded = np.zeros((len(out), cols, col_stride // dtype.itemsize), dtype)
        padded[:, :, :rows] = out.reshape(len(out), cols, rows)
        out = padded
    return out.tobytes(), component_type, type_name, len(a)
