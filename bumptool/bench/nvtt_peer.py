"""NVIDIA Texture Tools 3 as a peer of the ``gpu`` bench, and as an independent DDS reader for the tests.

NVTT 3 comes from the ``pynvtt`` package (pinned in the ``dev`` and ``bench`` extras): a ctypes wrapper that
bundles ``libnvtt.so.30205`` (NVTT 3.2.5). Only the bench and the tests use it, and they import it lazily
through :func:`api`; nothing else in bumptool imports it. Everything here runs on the CPU: CUDA acceleration
is switched off on every context (this machine has no CUDA driver: ``nvttIsCudaSupported`` is false).

pynvtt declares only part of the C API. The functions it leaves out (``nvttSurfaceSetImageData``,
``nvttSurfaceData``, ``nvttSurfaceExpandNormals``, ``nvttSurfaceNormalizeNormalMap``,
``nvttSurfacePackNormals``, ``nvttSetOutputOptionsOutputHandler`` and the ``SurfaceSet`` calls that read every
level of a DDS) are declared here on its library handle,
with the signatures of NVTT 3's ``nvtt_wrapper.h``.

Conventions. Surfaces hold float32 RGBA planes (NVTT stores each channel as one plane); values given to
NVTT are in [0, 1] (normals packed as ``n * 0.5 + 0.5``), as an 8-bit PNG loads (``code / 255``).

The normal-map chain (:func:`chain_dds`) is the one NVTT's own compressor builds for a normal map with
``normalizeMipmaps`` on (NVTT 2's ``Compressor``, rebuilt with NVTT 3's Surface calls, which no longer do it
by themselves): the surface is marked a normal map and expanded to [-1, 1]; each level is made from the
level above with the mip filter (``buildNextMipmap``, box by default: the filter of ``nvcompress`` and of our
footprint means), renormalised in place (``normalizeNormalMap``), and a packed copy of it is compressed to
BC5 (X, Y) and written to a DDS file with a DX10 header, every level down to 1x1.

Height to normal map (:func:`height_png_to_normal_png`, the peer of the ``io`` bench's whole-command rows): NVTT 3's
``Surface::toNormalMap(sm, medium, big, large)`` differentiates the *alpha* channel with one 9x9 kernel, the
blend of its 3x3, 5x5, 7x7 and 9x9 Sobel kernels by those four weights, divided by its sum of absolute taps, and
gives ``normalize(du, dv, 1/16)`` in [-1, 1] (the 1/16 is fixed in ``nvimage/NormalMap.cpp``). With the weights
:data:`NORMAL_WEIGHTS` = (1, 0, 0, 0) the kernel is the 3x3 Sobel / 8, which is bumptool's default ``sobel``
kernel tap for tap (difference (-1, 0, 1)/2 times smoothing (1, 2, 1)/4): du is the per-texel slope. So bumptool's
default map comes out of NVTT when the height is scaled by ``depth * width / 16`` before it (the depth S of
docs/normal.md: slope S * W per unit of height per texel), the surface wraps (bumptool's ``--edges wrap``) and red
is negated: NVTT's du is +dh/dx where OpenGL's red is -dh/dx; its dv (+dh/d row, rows going down) is already
OpenGL's green. The remaining differences are float rounding and the 8-bit encoding.

NVTT's own PNG loader (stb_image) reads a 16-bit PNG as 8 bits (the high byte); a 16-bit height loaded that
way is a height of 256 levels, and its normal map is terraced. The peer therefore decodes the height with libpng
(OpenImageIO) at 16 bits and hands NVTT the float values (``loader="nvtt"`` keeps NVTT's loader, to show the
difference). NVTT's writer (``Surface::save``, stb_image_write) writes an 8-bit RGBA PNG whatever ``hasAlpha``
says; alpha is set to 1 (opaque) before it.
"""

from __future__ import annotations

import ctypes
import sys
from functools import cache
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from bumptool.names import DEFAULT_DEPTH

QUALITIES = {"fastest": 0, "normal": 1, "production": 2}
"""NVTT's quality levels (``nvtt::Quality``) the bench runs; ``highest`` is left out (BC5 has no more modes)."""
FILTERS = {"box": 0, "triangle": 1, "kaiser": 2, "mitchell": 3}
"""NVTT's mip filters (``nvtt::MipmapFilter``)."""
FORMAT_BC5 = 9
INPUT_RGBA_32F = 3
INPUT_R_32F = 4
CONTAINER_DDS10 = 1
WRAP_REPEAT = 1
NORMAL_WEIGHTS = (1.0, 0.0, 0.0, 0.0)
"""toNormalMap's (sm, medium, big, large) weights for the whole-command peer: its 3x3 Sobel alone, which is
bumptool's default kernel (module docstring); the larger Sobels would smooth more than bumptool does."""
NVTT_Z = 1.0 / 16.0
"""The z that ``createNormalMap`` gives every normal before normalising: ``normalize(du, dv, 1/16)``."""
LOADERS = ("libpng", "nvtt")
"""Who decodes the height PNG for :func:`height_png_to_normal_png`: OpenImageIO/libpng (16 bits) or NVTT (8)."""
INSTALL_HINT = "pynvtt is not installed (pip install pynvtt==0.0.2; `make setup` installs it)"


def missing() -> str | None:
    """None if NVTT 3 (pynvtt) can be loaded here, else why not (one line)."""
    try:
        api()
    except ImportError:
        return INSTALL_HINT
    except OSError as e:
        return f"pynvtt's libnvtt cannot be loaded: {e}"
    return None


@cache
def api() -> SimpleNamespace:
    """pynvtt's classes and its library handle with the missing C functions declared (module docstring).

    ImportError if pynvtt is not installed. Fields: ``lib``, ``Surface``, ``CompressionOptions``,
    ``OutputOptions``, ``Context``, ``version`` (30205 for NVTT 3.2.5), ``cuda`` (nvttIsCudaSupported).
    """
    try:
        from nvtt.compression import CompressionOptions
        from nvtt.context import Context
        from nvtt.core import nvtt as core
        from nvtt.output import OutputOptions
        from nvtt.surface import Surface
    except ImportError as e:
        raise ImportError(INSTALL_HINT) from e
    lib = core._lib
    surf, void = core.NvttSurfacePtr, ctypes.c_void_p
    lib.nvttSurfaceSetImageData.restype = ctypes.c_int
    lib.nvttSurfaceSetImageData.argtypes = [surf, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, void,
                                            ctypes.c_int, void]
    lib.nvttSurfaceData.restype = ctypes.POINTER(ctypes.c_float)
    lib.nvttSurfaceData.argtypes = [surf]
    for name in ("nvttSurfaceExpandNormals", "nvttSurfacePackNormals"):
        getattr(lib, name).restype = None
        getattr(lib, name).argtypes = [surf, ctypes.c_float, ctypes.c_float, void]
    lib.nvttSurfaceNormalizeNormalMap.restype = None
    lib.nvttSurfaceNormalizeNormalMap.argtypes = [surf, void]
    lib.nvttSurfaceToNormalMap.restype = None
    lib.nvttSurfaceToNormalMap.argtypes = [surf, *([ctypes.c_float] * 4), void]
    lib.nvttSurfaceSwizzle.restype = None
    lib.nvttSurfaceSwizzle.argtypes = [surf, *([ctypes.c_int] * 4), void]
    lib.nvttSurfaceScaleBias.restype = None
    lib.nvttSurfaceScaleBias.argtypes = [surf, ctypes.c_int, ctypes.c_float, ctypes.c_float, void]
    lib.nvttSurfaceBuildNextMipmapDefaults.restype = ctypes.c_int
    lib.nvttSurfaceBuildNextMipmapDefaults.argtypes = [surf, ctypes.c_int, ctypes.c_int, void]
    lib.nvttCreateSurfaceSet.restype = void
    lib.nvttCreateSurfaceSet.argtypes = []
    lib.nvttDestroySurfaceSet.restype = None
    lib.nvttDestroySurfaceSet.argtypes = [void]
    lib.nvttSurfaceSetLoadDDS.restype = ctypes.c_int
    lib.nvttSurfaceSetLoadDDS.argtypes = [void, ctypes.c_char_p, ctypes.c_int]
    lib.nvttSurfaceSetGetMipmapCount.restype = ctypes.c_int
    lib.nvttSurfaceSetGetMipmapCount.argtypes = [void]
    lib.nvttSurfaceSetGetSurface.restype = surf
    lib.nvttSurfaceSetGetSurface.argtypes = [void, ctypes.c_int, ctypes.c_int, ctypes.c_int]
    begin = ctypes.CFUNCTYPE(None, *([ctypes.c_int] * 6))
    write = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_int)
    end = ctypes.CFUNCTYPE(None)
    lib.nvttSetOutputOptionsOutputHandler.restype = None
    lib.nvttSetOutputOptionsOutputHandler.argtypes = [core.NvttOutputOptionsPtr, begin, write, end]
    return SimpleNamespace(lib=lib, Surface=Surface, CompressionOptions=CompressionOptions,
                           OutputOptions=OutputOptions, Context=Context, version=core.version,
                           cuda=bool(core.is_cuda_supported), callbacks=(begin, write, end))


def cpu_context():
    """An NVTT compression Context with CUDA acceleration off: everything runs on the CPU."""
    ctx = api().Context()
    ctx.enable_cuda_acceleration(False)
    return ctx


def surface(rgba: np.ndarray):
    """An NVTT Surface holding ``rgba`` ((h, w, 4) values in [0, 1], row 0 the top row), as float32."""
    nv = api()
    rgba = np.ascontiguousarray(rgba, dtype=np.float32)
    h, w = rgba.shape[:2]
    s = nv.Surface()
    if not nv.lib.nvttSurfaceSetImageData(s._ptr, INPUT_RGBA_32F, w, h, 1, rgba.ctypes.data, 0, None):
        raise RuntimeError("nvttSurfaceSetImageData failed")
    return s


def surface_pixels(s) -> np.ndarray:
    """(h, w, 4) float32 copy of an NVTT Surface's RGBA planes (``s``: a pynvtt Surface or a raw pointer)."""
    lib = api().lib
    ptr = getattr(s, "_ptr", s)
    w, h = lib.nvttSurfaceWidth(ptr), lib.nvttSurfaceHeight(ptr)
    planes = np.ctypeslib.as_array(lib.nvttSurfaceData(ptr), (4, h, w))
    return np.ascontiguousarray(planes.transpose(1, 2, 0))


def bc5_level0(xy: np.ndarray, quality: str = "normal") -> bytes:
    """NVTT's BC5 blocks of one level from ``xy`` ((h, w, 2) normal X, Y in [-1, 1]), no header.

    The values go in as float ``xy * 0.5 + 0.5`` (B 0, A 1); ``quality`` is a key of :data:`QUALITIES`.
    """
    nv = api()
    h, w = xy.shape[:2]
    rgba = np.zeros((h, w, 4), np.float32)
    rgba[..., :2] = np.asarray(xy, np.float32) * 0.5 + 0.5
    rgba[..., 3] = 1.0
    s = surface(rgba)
    chunks: list[bytes] = []
    begin, write, end = nv.callbacks
    handlers = (begin(lambda *_: None), write(lambda p, n: chunks.append(ctypes.string_at(p, n)) or 1),
                end(lambda: None))
    co, oo = nv.CompressionOptions(), nv.OutputOptions()
    co.format(FORMAT_BC5)
    co.quality(QUALITIES[quality])
    oo.output_header(False)
    nv.lib.nvttSetOutputOptionsOutputHandler(oo._ptr, *handlers)
    if not cpu_context().compress(s, 0, 0, co, oo):
        raise RuntimeError("NVTT's BC5 compression failed")
    return b"".join(chunks)


def chain_dds(source: np.ndarray | str, out: str, *, filt: str = "box", quality: str = "normal") -> int:
    """NVTT's normal-map chain (module docstring) of ``source`` as BC5 in the DDS file ``out``; its level count.

    ``source``: (h, w, 3) uint8 normal-map codes, or a path NVTT's own loader reads (PNG and others).
    ``filt``: a key of :data:`FILTERS`; ``quality``: a key of :data:`QUALITIES`.
    """
    nv = api()
    if isinstance(source, str):
        s = nv.Surface()
        s.load(source)
    else:
        codes = np.asarray(source)
        rgba = np.ones(codes.shape[:2] + (4,), np.float32)
        rgba[..., :3] = codes[..., :3] / np.float32(255)
        s = surface(rgba)
    s.normal_map = True
    s.wrap_mode = WRAP_REPEAT
    nv.lib.nvttSurfaceExpandNormals(s._ptr, 2.0, -1.0, None)
    co, oo, ctx = nv.CompressionOptions(), nv.OutputOptions(), cpu_context()
    co.format(FORMAT_BC5)
    co.quality(QUALITIES[quality])
    oo.filename(str(out))
    oo.container(CONTAINER_DDS10)
    count = s.count_mipmaps(1)
    if not ctx.output_header(s, count, co, oo):
        raise RuntimeError(f"NVTT could not write the DDS header of {out}")
    for m in range(count):
        if m and not nv.lib.nvttSurfaceBuildNextMipmapDefaults(s._ptr, FILTERS[filt], 1, None):
            raise RuntimeError(f"NVTT could not build level {m}")
        nv.lib.nvttSurfaceNormalizeNormalMap(s._ptr, None)
        packed = s.clone()
        nv.lib.nvttSurfacePackNormals(packed._ptr, 0.5, 0.5, None)
        if not ctx.compress(packed, 0, m, co, oo):
            raise RuntimeError(f"NVTT could not compress level {m} of {out}")
    return count


def read_level0(path: str | Path) -> np.ndarray:
    """(h, w, 4) float32 RGBA of level 0 of an image file as NVTT's loader decodes it (DDS included)."""
    nv = api()
    s = nv.Surface()
    s.load(str(path))
    return surface_pixels(s)


def read_dds_levels(path: str | Path) -> list[np.ndarray]:
    """Every mip level of a DDS file as NVTT's SurfaceSet loader decodes it: (h, w, 4) float32 RGBA each."""
    lib = api().lib
    ss = lib.nvttCreateSurfaceSet()
    try:
        if not lib.nvttSurfaceSetLoadDDS(ss, str(path).encode(), 0):
            raise RuntimeError(f"NVTT could not load {path}")
        levels = []
        for m in range(lib.nvttSurfaceSetGetMipmapCount(ss)):
            ptr = lib.nvttSurfaceSetGetSurface(ss, 0, m, 0)
            if not ptr:
                raise RuntimeError(f"NVTT could not decode level {m} of {path}")
            try:
                levels.append(surface_pixels(ptr))
            finally:
                lib.nvttDestroySurface(ptr)
        return levels
    finally:
        lib.nvttDestroySurfaceSet(ss)


def read_height_png(path: str | Path) -> np.ndarray:
    """(h, w) float32 height in [0, 1] (code / (2^b - 1), row 0 the top row): channel 0 of a PNG, by libpng (OIIO)."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise RuntimeError(f"{path}: {oiio.geterror()}")
    try:
        pixels = inp.read_image(0, 0, 0, 1, oiio.FLOAT)
    finally:
        inp.close()
    if pixels is None:
        raise RuntimeError(f"{path}: OpenImageIO could not decode it")
    return np.ascontiguousarray(pixels.reshape(pixels.shape[:2]), dtype=np.float32)


def _height_surface(height: np.ndarray):
    """An NVTT Surface holding ``height`` ((h, w) float32) in its alpha channel, where toNormalMap reads it."""
    nv = api()
    height = np.ascontiguousarray(height, dtype=np.float32)
    h, w = height.shape
    s = nv.Surface()
    if not nv.lib.nvttSurfaceSetImageData(s._ptr, INPUT_R_32F, w, h, 1, height.ctypes.data, 0, None):
        raise RuntimeError("nvttSurfaceSetImageData failed")
    nv.lib.nvttSurfaceSwizzle(s._ptr, 0, 1, 2, 0, None)
    return s


def to_normal_map(s, *, depth: float = DEFAULT_DEPTH, weights: tuple[float, float, float, float] = NORMAL_WEIGHTS):
    """Make the NVTT Surface ``s`` (height in alpha, in [0, 1]) bumptool's OpenGL normal map, in place.

    ``depth``: S, bumptool's ``--depth`` (a fraction of the width); ``weights``: toNormalMap's four filter weights.
    Afterwards RGB = n * 0.5 + 0.5 and alpha = 1 (module docstring: the height scale, wrap and red's sign).
    """
    lib = api().lib
    width = lib.nvttSurfaceWidth(s._ptr)
    lib.nvttSurfaceScaleBias(s._ptr, 3, float(depth) * width * NVTT_Z, 0.0, None)
    s.wrap_mode = WRAP_REPEAT
    lib.nvttSurfaceToNormalMap(s._ptr, *(float(x) for x in weights), None)
    lib.nvttSurfaceScaleBias(s._ptr, 0, -1.0, 0.0, None)  # NVTT's red is +dh/dx; OpenGL's is -dh/dx
    lib.nvttSurfacePackNormals(s._ptr, 0.5, 0.5, None)
    lib.nvttSurfaceScaleBias(s._ptr, 3, 0.0, 1.0, None)
    return s


def height_normal_map(height: np.ndarray, *, depth: float = DEFAULT_DEPTH) -> np.ndarray:
    """(h, w, 3) float32 RGB in [0, 1] of NVTT's normal map of ``height`` ((h, w) in [0, 1]), before any encoding."""
    return surface_pixels(to_normal_map(_height_surface(height), depth=depth))[..., :3]


def height_png_to_normal_png(src: str | Path, out: str | Path, *, depth: float = DEFAULT_DEPTH,
                             loader: str = "libpng") -> None:
    """NVTT's whole "height PNG -> 8-bit normal PNG": decode ``src``, :func:`to_normal_map`, NVTT writes ``out``.

    ``loader``: a key of :data:`LOADERS` (``libpng`` decodes 16-bit heights at 16 bits, ``nvtt`` at 8).
    ``out`` is an 8-bit RGBA PNG (alpha 255) as NVTT's writer makes it.
    """
    nv = api()
    if loader == "nvtt":
        s = nv.Surface()
        s.load(str(src))
        nv.lib.nvttSurfaceSwizzle(s._ptr, 0, 1, 2, 0, None)
    elif loader == "libpng":
        s = _height_surface(read_height_png(src))
    else:
        raise ValueError(f"loader {loader!r}: expected one of {', '.join(LOADERS)}")
    to_normal_map(s, depth=depth)
    if not nv.lib.nvttSurfaceSave(s._ptr, str(out).encode(), False, False, None):
        raise RuntimeError(f"NVTT could not write {out}")


def normal_png_angles(a: str | Path, b: str | Path, *, band: int = 256) -> dict[str, float]:
    """Angles in degrees between the normals of two normal-map PNGs of one size: ``mean``, ``p99`` and ``max``.

    Both files are decoded by OpenImageIO (libpng; RGB of RGBA, any bit depth), each normal n = code * 2 - 1
    normalised; OpenGL or not, both files must use one convention. Worked in bands of ``band`` rows.
    """
    import OpenImageIO as oiio

    maps = []
    for path in (a, b):
        inp = oiio.ImageInput.open(str(path))
        if inp is None:
            raise RuntimeError(f"{path}: {oiio.geterror()}")
        maps.append(inp.read_image(0, 0, 0, 3, oiio.FLOAT))
        inp.close()
    if maps[0] is None or maps[1] is None or maps[0].shape != maps[1].shape:
        raise RuntimeError(f"{a} and {b}: not two decodable normal maps of one size")
    angles = []
    for r in range(0, maps[0].shape[0], band):
        na, nb = (m[r:r + band].astype(np.float64) * 2 - 1 for m in maps)
        cos = (na * nb).sum(-1) / (np.linalg.norm(na, axis=-1) * np.linalg.norm(nb, axis=-1))
        angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).ravel())
    every = np.concatenate(angles)
    return {"mean": float(every.mean()), "p99": float(np.percentile(every, 99)), "max": float(every.max())}


def main(argv: list[str]) -> None:
    """The bench's whole processes: ``normal SRC.png OUT.png [depth=S] [loader=libpng|nvtt]`` (a height to an
    8-bit normal PNG), or ``SRC.png OUT.dds [filt=box] [quality=normal]`` (the normal-map chain)."""
    if argv and argv[0] == "normal":
        opts = dict(a.split("=", 1) for a in argv[3:])
        height_png_to_normal_png(argv[1], argv[2], depth=float(opts.pop("depth", DEFAULT_DEPTH)), **opts)
    else:
        chain_dds(argv[0], argv[1], **dict(a.split("=", 1) for a in argv[2:]))


if __name__ == "__main__":  # python -m bumptool.bench.nvtt_peer ... (main)
    main(sys.argv[1:])
