"""DDS files with the DX10 header, written as texconv writes them, and read back with every field checked.

Layout (all little-endian): the magic ``"DDS "``; a 124-byte DDS_HEADER (flags CAPS | HEIGHT | WIDTH |
PIXELFORMAT | MIPMAPCOUNT, plus LINEARSIZE with the size of level 0 for block-compressed formats or PITCH
with the bytes of one row of level 0 for raw ones; caps TEXTURE, plus COMPLEX | MIPMAP when there is more
than one level); its DDS_PIXELFORMAT says FOURCC ``"DX10"``; then the 20-byte DDS_HEADER_DXT10 (dxgiFormat,
D3D10_RESOURCE_DIMENSION_TEXTURE2D, miscFlag 0, arraySize 1, miscFlags2 0 = alpha mode unknown); then the
levels, level 0 first, packed with no padding (each :func:`~bumptool.gpu.formats.level_bytes` long).

``r8`` and ``rg8`` are the exception: they are written with the legacy luminance pixel formats that
DirectXTex writes for them (``L8``: DDPF_LUMINANCE, 8 bits, R mask 0xff; ``A8L8``: DDPF_LUMINANCE |
DDPF_ALPHAPIXELS, 16 bits, R mask 0xff, A mask 0xff00) and no DX10 header, because OpenImageIO's DDS
reader refuses DXGI R8_UNORM and R8G8_UNORM in a DX10 header. DirectX's DDSTextureLoader and DirectXTex
load these masks as R8_UNORM and R8G8_UNORM; the payload is the same bytes either way.

:func:`read_dds` also takes the legacy FourCC headers texconv writes without ``-dx10`` for our formats
(``DXT1``, ``DXT5``, ``ATI1``/``BC4U``, ``ATI2``/``BC5U``) and the two luminance formats above.
Anything else (a cube map, a volume, an array,
a format not in :data:`~bumptool.gpu.formats.FORMATS`, a size or level count out of range, missing or
trailing bytes) is one :class:`~bumptool.errors.BumptoolError` line.
"""

from __future__ import annotations

import struct

from bumptool.errors import BumptoolError
from bumptool.gpu.formats import (
    GpuFormat,
    GpuTexture,
    by_dxgi,
    full_level_count,
    get_format,
    level_bytes,
    level_sizes,
    row_pitch,
)

MAGIC = b"DDS "
DDSD_CAPS, DDSD_HEIGHT, DDSD_WIDTH, DDSD_PITCH = 0x1, 0x2, 0x4, 0x8
DDSD_PIXELFORMAT, DDSD_MIPMAPCOUNT, DDSD_LINEARSIZE, DDSD_DEPTH = 0x1000, 0x20000, 0x80000, 0x800000
DDPF_ALPHAPIXELS, DDPF_FOURCC, DDPF_LUMINANCE = 0x1, 0x4, 0x20000
DDSCAPS_COMPLEX, DDSCAPS_TEXTURE, DDSCAPS_MIPMAP = 0x8, 0x1000, 0x400000
DDSCAPS2_CUBEMAP, DDSCAPS2_VOLUME = 0x200, 0x200000
RESOURCE_DIMENSION_TEXTURE2D = 3
RESOURCE_MISC_TEXTURECUBE = 0x4
HEADER_BYTES = 4 + 124 + 20
"""Magic + DDS_HEADER + DDS_HEADER_DXT10: where level 0 starts."""
MAX_SIZE = 1 << 16
"""The largest width or height read (D3D12's limit is 16384; this leaves room and refuses hostile sizes)."""

_LEGACY_FOURCC = {b"DXT1": "bc1", b"DXT5": "bc3", b"ATI1": "bc4", b"BC4U": "bc4", b"ATI2": "bc5",
                  b"BC5U": "bc5"}
_LUMINANCE = {"r8": (DDPF_LUMINANCE, 8, (0xFF, 0, 0, 0)),
              "rg8": (DDPF_LUMINANCE | DDPF_ALPHAPIXELS, 16, (0xFF, 0, 0, 0xFF00))}
"""Formats written with a legacy luminance pixel format: name -> (flags, bits per texel, RGBA masks)."""


def dds_bytes(levels: list[bytes], *, width: int, height: int, fmt: str | GpuFormat, array: int = 1) -> bytes:
    """A whole DDS file holding ``levels`` of a ``width x height`` texture in ``fmt`` (a DX10 header, or the
    legacy luminance pixel format for ``r8`` and ``rg8``: see the module header).

    ``levels[k]`` is level k's payload (level 0 first), exactly ``level_bytes(fmt, *level_sizes(...)[k])``
    long; at most a full chain. ``array`` must be 1 (texture arrays are not written).
    """
    f = get_format(fmt)
    if array != 1:
        raise ValueError(f"array size {array}: only single textures (1) are written")
    sizes = level_sizes(width, height, len(levels))
    for k, ((w, h), data) in enumerate(zip(sizes, levels, strict=True)):
        if len(data) != level_bytes(f, w, h):
            raise ValueError(f"level {k} ({w}x{h} {f.name}): {len(data)} bytes, expected {level_bytes(f, w, h)}")
    flags = DDSD_CAPS | DDSD_HEIGHT | DDSD_WIDTH | DDSD_PIXELFORMAT | DDSD_MIPMAPCOUNT
    if f.compressed:
        flags |= DDSD_LINEARSIZE
        pitch = level_bytes(f, width, height)
    else:
        flags |= DDSD_PITCH
        pitch = row_pitch(f, width)
    caps = DDSCAPS_TEXTURE | (DDSCAPS_COMPLEX | DDSCAPS_MIPMAP if len(levels) > 1 else 0)
    if f.name in _LUMINANCE:
        pf_flags, bits, masks = _LUMINANCE[f.name]
        pixel_format = struct.pack("<II4s5I", 32, pf_flags, b"\0\0\0\0", bits, *masks)
        dx10 = b""
    else:
        pixel_format = struct.pack("<II4s5I", 32, DDPF_FOURCC, b"DX10", 0, 0, 0, 0, 0)
        dx10 = struct.pack("<5I", f.dxgi, RESOURCE_DIMENSION_TEXTURE2D, 0, array, 0)
    header = struct.pack("<7I44x", 124, flags, height, width, pitch, 0, len(levels)) + pixel_format + \
        struct.pack("<4I4x", caps, 0, 0, 0)
    return b"".join([MAGIC, header, dx10, *levels])


def _luminance_format(pf_flags: int, bits: int, masks: tuple[int, ...]) -> str | None:
    """The format of a legacy luminance pixel format (as :data:`_LUMINANCE` writes it), or None."""
    for name, (flags, b, m) in _LUMINANCE.items():
        if pf_flags & (DDPF_LUMINANCE | DDPF_ALPHAPIXELS) == flags and bits == b and tuple(masks) == m:
            return name
    return None


def read_dds(data: bytes, *, path: str | None = None) -> GpuTexture:
    """Parse a DDS file written by :func:`dds_bytes` (or texconv, for our formats) into a GpuTexture.

    ``metadata`` = ``{"dxgi_format": int | None, "fourcc": str, "array_size": int, "flags": int}``.
    ``path`` only names the file in the error message.
    """
    def fail(what: str) -> BumptoolError:
        return BumptoolError(f"not a DDS texture bumptool reads: {what}", path)

    data = bytes(data)
    if len(data) < 4 + 124 or data[:4] != MAGIC:
        raise fail("no 'DDS ' magic and 124-byte header" if data[:4] != MAGIC else f"only {len(data)} bytes")
    size, flags, height, width, _pitch, depth, mips = struct.unpack_from("<7I", data, 4)
    pf_size, pf_flags, fourcc, pf_bits, *pf_masks = struct.unpack_from("<II4s5I", data, 4 + 72)
    caps, caps2 = struct.unpack_from("<II", data, 4 + 104)
    if size != 124 or pf_size != 32:
        raise fail(f"header size {size} / pixel format size {pf_size}, expected 124 / 32")
    if caps2 & (DDSCAPS2_CUBEMAP | DDSCAPS2_VOLUME) or flags & DDSD_DEPTH and depth > 1:
        raise fail("a cube map or volume texture (only 2D textures are read)")
    luminance = None if pf_flags & DDPF_FOURCC else _luminance_format(pf_flags, pf_bits, pf_masks)
    if not pf_flags & DDPF_FOURCC and luminance is None:
        raise fail("an uncompressed legacy pixel format bumptool does not read (only DX10 headers, "
                   "DXT1/DXT5/ATI1/ATI2 and the L8 and A8L8 luminance formats)")
    offset = 4 + 124
    dxgi = None
    array = 1
    if luminance is not None:
        f = get_format(luminance)
        fourcc = b""
    elif fourcc == b"DX10":
        if len(data) < HEADER_BYTES:
            raise fail(f"the DX10 header is cut short ({len(data)} bytes)")
        dxgi, dimension, misc, array, _misc2 = struct.unpack_from("<5I", data, offset)
        offset = HEADER_BYTES
        if dimension != RESOURCE_DIMENSION_TEXTURE2D or misc & RESOURCE_MISC_TEXTURECUBE:
            raise fail(f"resource dimension {dimension} / misc flags {misc:#x}: only 2D textures are read")
        if array != 1:
            raise fail(f"a texture array of {array}: only single textures are read")
        f = by_dxgi(dxgi)
        if f is None:
            raise fail(f"DXGI format {dxgi} is not one of bumptool's formats")
    else:
        name = _LEGACY_FOURCC.get(fourcc)
        if name is None:
            raise fail(f"FourCC {fourcc!r} is not one of bumptool's formats")
        f = get_format(name)
    if not (1 <= width <= MAX_SIZE and 1 <= height <= MAX_SIZE):
        raise fail(f"size {width}x{height} is outside 1..{MAX_SIZE}")
    count = mips if flags & DDSD_MIPMAPCOUNT and mips > 0 else 1
    if count > full_level_count(width, height):
        raise fail(f"{count} levels, but {width}x{height} has at most {full_level_count(width, height)}")
    levels = []
    for k, (w, h) in enumerate(level_sizes(width, height, count)):
        n = level_bytes(f, w, h)
        if offset + n > len(data):
            raise fail(f"level {k} ({w}x{h}) is cut short: {len(data) - offset} of {n} bytes")
        levels.append(data[offset:offset + n])
        offset += n
    if offset != len(data):
        raise fail(f"{len(data) - offset} bytes after the last level")
    return GpuTexture(f.name, width, height, levels,
                      {"dxgi_format": dxgi, "fourcc": fourcc.decode("latin-1"), "array_size": array,
                       "flags": flags})
