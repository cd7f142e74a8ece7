"""Is a build output complete? Non-empty, every byte that was written, and it decodes (PNG, GLB).

The build trusts a file only after :func:`check_file` (a step's fresh output,
checked by the worker that wrote it, :func:`check_files`, before it gets its
final name and before it enters the cache) or
:func:`check_bytes` (a cache object, before it is restored). Both read the
file once: the SHA-256 and the byte count come from the same pass, so a file
that shrank or grew while it was read is caught too.

The decode checks are structural and independent of the writers (OIIO,
pygltflib): a PNG's chunks must carry good CRCs, end in IEND, and its zlib
stream must inflate to exactly the byte count IHDR implies (each row: a filter
byte + the packed pixels); a GLB's header length must equal the file size,
its JSON chunk must parse and hold ``asset``, and every buffer view must lie
inside its buffer. Cost: docs/scene.md ("What each check costs").
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
import zlib

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}
_ADAM7 = ((0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2), (0, 1, 1, 2))
_GLB_JSON = 0x4E4F534A
_GLB_BIN = 0x004E4942


class IncompleteOutput(ValueError):
    """An output (or cache object) that is empty, truncated or does not decode; the message says how."""


def check_file(path: str | os.PathLike) -> tuple[int, str]:
    """(size in bytes, hex SHA-256) of a complete output; raises IncompleteOutput otherwise."""
    size = os.stat(path).st_size
    with open(path, "rb") as f:
        data = f.read()
    if len(data) != size:
        raise IncompleteOutput(f"size changed while it was read ({size} -> {len(data)} bytes)")
    check_bytes(os.fspath(path), data)
    return size, hashlib.sha256(data).hexdigest()


def check_files(paths) -> dict[str, list | str]:
    """path -> [size, sha256] for each complete file, or the reason (a str) it is not.

    Run by the worker that wrote the files, right after its step (in
    parallel with other steps, while the bytes are still in the page cache).
    """
    checked: dict[str, list | str] = {}
    for p in paths:
        try:
            checked[os.fspath(p)] = list(check_file(p))
        except IncompleteOutput as e:
            checked[os.fspath(p)] = str(e)
        except OSError as e:
            checked[os.fspath(p)] = f"cannot read it back ({e.strerror or e})"
    return checked


def check_bytes(name: str, data: bytes) -> None:
    """Raise IncompleteOutput unless ``data`` is non-empty and, for .png/.glb ``name``, decodes."""
    if not data:
        raise IncompleteOutput("file is empty")
    suffix = os.path.splitext(name)[1].lower()
    if suffix == ".png":
        _check_png(data)
    elif suffix == ".glb":
        _check_glb(data)


def _png_raw_size(width: int, height: int, bits: int, channels: int, interlace: int) -> int:
    def rows(w: int, h: int) -> int:
        return 0 if w == 0 or h == 0 else h * (1 + (w * channels * bits + 7) // 8)

    if interlace == 0:
        return rows(width, height)
    total = 0
    for x0, y0, dx, dy in _ADAM7:
        w = (width - x0 + dx - 1) // dx if width > x0 else 0
        h = (height - y0 + dy - 1) // dy if height > y0 else 0
        total += rows(w, h)
    return total


def _check_png(data: bytes) -> None:
    if not data.startswith(_PNG_SIGNATURE):
        raise IncompleteOutput("not a PNG (bad signature)")
    pos, header, inflater, raw, seen_end = len(_PNG_SIGNATURE), None, zlib.decompressobj(), 0, False
    while pos < len(data):
        if pos + 8 > len(data):
            raise IncompleteOutput("truncated PNG (cut inside a chunk header)")
        length, ctype = struct.unpack(">I4s", data[pos:pos + 8])
        end = pos + 12 + length
        if end > len(data):
            raise IncompleteOutput(f"truncated PNG ({ctype.decode('latin-1')} chunk cut short)")
        body = data[pos + 8:pos + 8 + length]
        if zlib.crc32(ctype + body) != struct.unpack(">I", data[end - 4:end])[0]:
            raise IncompleteOutput(f"corrupt PNG (bad CRC in a {ctype.decode('latin-1')} chunk)")
        if header is None and ctype != b"IHDR":
            raise IncompleteOutput("corrupt PNG (IHDR is not the first chunk)")
        if ctype == b"IHDR":
            width, height, bits, colour, _c, _f, interlace = struct.unpack(">IIBBBBB", body)
            if colour not in _PNG_CHANNELS or bits not in (1, 2, 4, 8, 16):
                raise IncompleteOutput(f"corrupt PNG (colour type {colour}, bit depth {bits})")
            header = (width, height, bits, _PNG_CHANNELS[colour], interlace)
        elif ctype == b"IDAT":
            try:  # count the inflated bytes without keeping them (a 4K 16-bit RGBA is 128 MB)
                chunk = body
                while chunk:
                    raw += len(inflater.decompress(chunk, 1 << 22))
                    chunk = inflater.unconsumed_tail
            except zlib.error as e:
                raise IncompleteOutput(f"corrupt PNG (zlib: {e})") from None
        elif ctype == b"IEND":
            seen_end = True
            break
        pos = end
    if not seen_end:
        raise IncompleteOutput("truncated PNG (no IEND chunk)")
    expected = _png_raw_size(*header)
    if not inflater.eof or raw != expected:
        raise IncompleteOutput(f"truncated PNG (pixel data inflates to {raw} bytes, IHDR needs {expected})")


def _check_glb(data: bytes) -> None:
    if len(data) < 20 or data[:4] != b"glTF":
        raise IncompleteOutput("not a GLB (bad header)")
    version, length = struct.unpack("<II", data[4:12])
    if version != 2:
        raise IncompleteOutput(f"GLB version {version}, expected 2")
    if length != len(data):
        raise IncompleteOutput(f"truncated GLB (header says {length} bytes, the file has {len(data)})")
    pos, chunks = 12, []
    while pos < length:
        if pos + 8 > length:
            raise IncompleteOutput("corrupt GLB (cut inside a chunk header)")
        clen, ctype = struct.unpack("<II", data[pos:pos + 8])
        if pos + 8 + clen > length:
            raise IncompleteOutput("corrupt GLB (a chunk runs past the end)")
        chunks.append((ctype, data[pos + 8:pos + 8 + clen]))
        pos += 8 + clen
    if not chunks or chunks[0][0] != _GLB_JSON:
        raise IncompleteOutput("corrupt GLB (no JSON chunk first)")
    try:
        doc = json.loads(chunks[0][1].decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as e:
        raise IncompleteOutput(f"corrupt GLB (JSON chunk: {e})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("asset"), dict) or "version" not in doc["asset"]:
        raise IncompleteOutput("corrupt GLB (no asset.version)")
    bin_len = len(chunks[1][1]) if len(chunks) > 1 and chunks[1][0] == _GLB_BIN else None
    buffers = doc.get("buffers", [])
    for i, b in enumerate(buffers):
        if "uri" not in b and (bin_len is None or b.get("byteLength", 0) > bin_len):
            raise IncompleteOutput(f"truncated GLB (buffer {i} needs {b.get('byteLength')} bytes, "
                                   f"BIN chunk has {bin_len})")
    for i, v in enumerate(doc.get("bufferViews", [])):
        b = v.get("buffer", 0)
        end = v.get("byteOffset", 0) + v.get("byteLength", 0)
        if not (0 <= b < len(buffers)) or end > buffers[b].get("byteLength", 0):
            raise IncompleteOutput(f"corrupt GLB (buffer view {i} lies outside its buffer)")
