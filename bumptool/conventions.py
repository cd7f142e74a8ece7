"""The conventions every bumptool module shares, written once.

See docs/conventions.md for the prose. In short:

* UV: v grows *up* the image (OpenGL). The image's top row is v = 1. Row ``i``
  of an ``(H, W)`` array (row 0 at the top) has texel-centre
  ``v = 1 - (i + 0.5) / H``; column ``j`` has ``u = (j + 0.5) / W``.
  glTF stores v down (origin top-left): ``v_gltf = 1 - v``; convert only at
  the glTF boundary (:func:`uv_to_gltf`).
* Normal maps are tangent space, OpenGL (+Y = green = up the image) unless the
  DirectX convention is asked for, which negates green. RGB = n * 0.5 + 0.5.
* Relief: the depth scale ``S`` is in UV units, a fraction of the texture
  width. A height ``h`` in [0, 1] (white = high) displaces the surface by
  ``S * h``; depth ``D = 1 - h`` (0 = top, 1 = deepest).
* Packed textures hold depth in alpha unless ``alpha = "height"``.
* Tangents: glTF convention, bitangent = cross(N, T) * w, w = +-1, for glTF's
  v-down UVs.
* Data textures are linear ("raw"): never sRGB-converted.
"""

from __future__ import annotations

import numpy as np

from bumptool.names import ALPHA_MODES, DEFAULT_DEPTH, NORMAL_CONVENTIONS  # noqa: F401 - DEFAULT_DEPTH re-exported

# Metadata keys recorded in packed/normal textures (PNG tEXt, TIFF/EXR attributes).
META_DEPTH = "bumptool:depth"
META_ALPHA = "bumptool:alpha"
META_CONVENTION = "bumptool:convention"
META_KIND = "bumptool:kind"
META_VERSION = "bumptool:version"


def check_convention(convention: str) -> str:
    """Return ``convention`` lower-cased, or raise ValueError if unknown."""
    c = convention.lower()
    if c not in NORMAL_CONVENTIONS:
        raise ValueError(f"unknown normal convention {convention!r}; expected one of {NORMAL_CONVENTIONS}")
    return c


def check_alpha_mode(alpha: str) -> str:
    """Return ``alpha`` lower-cased, or raise ValueError if not 'depth' or 'height'."""
    a = alpha.lower()
    if a not in ALPHA_MODES:
        raise ValueError(f"unknown alpha mode {alpha!r}; expected one of {ALPHA_MODES}")
    return a


def encode_normals(normals: np.ndarray, *, convention: str = "opengl") -> np.ndarray:
    """Map unit tangent-space normals (..., 3) to RGB in [0, 1]: rgb = n * 0.5 + 0.5.

    ``convention='directx'`` negates the green (y) component first.
    """
    rgb = np.asarray(normals, dtype=np.float32) * 0.5 + 0.5
    if check_convention(convention) == "directx":
        rgb[..., 1] = 1.0 - rgb[..., 1]
    return rgb


def vector_lengths(v: np.ndarray) -> np.ndarray:
    """Euclidean lengths of (..., 3) vectors, shape (...), in v's float dtype: sqrt((x² + y²) + z²).

    The same bits as ``np.linalg.norm(v, axis=-1)`` (the same sums in the same order) at a tenth of its
    time on images, whose strided reduction over a last axis of 3 is slow.
    """
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.sqrt(x * x + y * y + z * z)


def decode_normals(rgb: np.ndarray, *, convention: str = "opengl", normalize: bool = True) -> np.ndarray:
    """Map RGB in [0, 1] (..., >=3) to OpenGL tangent-space normals: n = rgb * 2 - 1.

    DirectX maps have their green negated back. With ``normalize`` the result
    is unit length (a zero vector becomes +Z).
    """
    n = np.asarray(rgb, dtype=np.float32)[..., :3] * 2.0 - 1.0
    if check_convention(convention) == "directx":
        n[..., 1] = -n[..., 1]
    if normalize:
        length = vector_lengths(n)[..., None]
        flat = length[..., 0] < 1e-12
        n = n / np.where(length < 1e-12, 1.0, length)
        n[flat] = (0.0, 0.0, 1.0)
    return n


def height_to_depth(height: np.ndarray) -> np.ndarray:
    """Depth D = 1 - h (0 = top, 1 = deepest) from height h in [0, 1] (white = high)."""
    return 1.0 - np.asarray(height)


depth_to_height = height_to_depth
"""Height h = 1 - D; the map is its own inverse."""


def texel_centres(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """UV of texel centres: u for each column (W,), v for each row (H,), v up.

    Row 0 (the image's top row) has the largest v, ``1 - 0.5 / height``.
    """
    u = (np.arange(width, dtype=np.float64) + 0.5) / width
    v = 1.0 - (np.arange(height, dtype=np.float64) + 0.5) / height
    return u, v


def uv_to_gltf(uv: np.ndarray) -> np.ndarray:
    """Convert (N, 2) UVs from bumptool's v-up to glTF's v-down (and back): v' = 1 - v."""
    out = np.array(uv, dtype=np.float64, copy=True)
    out[:, 1] = 1.0 - out[:, 1]
    return out


uv_from_gltf = uv_to_gltf
