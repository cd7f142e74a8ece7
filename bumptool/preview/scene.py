"""The preview scene: camera, the textured square, the model matrix and the light.

The default scene is a contract (docs/preview.md):

* Camera at the origin looking down -Z, +Y up; View = identity (as the seed's
  vertex shaders assume). Perspective with vertical field of view ``fov``.
  Pixel (row i, column j), row 0 at the top, looks along
  ``normalize(x, y, -1)`` with ``x = (2(j+0.5)/W - 1) * tan(fov/2) * W/H`` and
  ``y = (1 - 2(i+0.5)/H) * tan(fov/2)``.
* The square: corners (+-1, +-1, 0) in model space, T = +X, B = +Y, N = +Z,
  ``uv = ((x+1)/2, (y+1)/2)``: v grows along +Y, so the image's top row is v = 1.
* Model = Translate(0, 0, -distance) . RotateX(-tilt): tilt 0 faces the camera;
  a larger tilt turns the square's top edge away, like a floor.
* A point light at ``light`` in world space. l and v are computed per pixel
  from the pixel's point on the square.
* Pixels that miss the square are transparent (mask False).
"""

from __future__ import annotations

import math

import numpy as np

from bumptool.preview.defaults import (DEFAULT_DISTANCE, DEFAULT_FOV, DEFAULT_LIGHT,  # noqa: F401
                                       DEFAULT_SIZE, DEFAULT_TILT)
from bumptool.preview.render import GBuffer


def rotate_x(degrees: float) -> np.ndarray:
    """3x3 rotation about +X by ``degrees`` (right-handed)."""
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def model_matrix(*, tilt: float = DEFAULT_TILT, distance: float = DEFAULT_DISTANCE) -> np.ndarray:
    """4x4 Model = Translate(0, 0, -distance) . RotateX(-tilt)."""
    m = np.eye(4)
    m[:3, :3] = rotate_x(-tilt)
    m[2, 3] = -distance
    return m


def camera_rays(width: int, height: int, *, fov: float = DEFAULT_FOV) -> np.ndarray:
    """(H, W, 3) float64 unit ray directions from the origin through each pixel centre."""
    th = math.tan(math.radians(fov) / 2.0)
    x = (2.0 * (np.arange(width) + 0.5) / width - 1.0) * th * (width / height)
    y = (1.0 - 2.0 * (np.arange(height) + 0.5) / height) * th
    d = np.empty((height, width, 3))
    d[..., 0] = x[None, :]
    d[..., 1] = y[:, None]
    d[..., 2] = -1.0
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return d


def tangent_space(vectors: np.ndarray, t: np.ndarray, b: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Unit (..., 3) vectors expressed in the (T, B, N) frame (rows of TBN^T), re-normalised."""
    out = np.stack([np.sum(vectors * t, -1), np.sum(vectors * b, -1), np.sum(vectors * n, -1)], axis=-1)
    length = np.linalg.norm(out, axis=-1, keepdims=True)
    return out / np.where(length == 0.0, 1.0, length)


def square_gbuffer(width: int, height: int, *, fov: float = DEFAULT_FOV, tilt: float = DEFAULT_TILT,
                   distance: float = DEFAULT_DISTANCE, light=DEFAULT_LIGHT) -> GBuffer:
    """G-buffer of the default scene's square for a ``width`` x ``height`` image.

    Returns a :class:`~bumptool.preview.render.GBuffer`: per pixel the UV
    where the camera ray meets the square, and the unit tangent-space vectors
    to the eye and to the light from that point. Only the front face is drawn.
    """
    m = model_matrix(tilt=tilt, distance=distance)
    rot = m[:3, :3]
    centre = m[:3, 3]
    tw, bw, nw = rot[:, 0], rot[:, 1], rot[:, 2]
    d = camera_rays(width, height, fov=fov)
    denom = d @ nw
    facing = float(centre @ nw) < 0.0  # the camera is on the +N side
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom < 0.0, (centre @ nw) / denom, np.nan)
    p = d * s[..., None]
    rel = p - centre
    x = rel @ tw
    y = rel @ bw
    mask = facing & np.isfinite(s) & (s > 0) & (np.abs(x) <= 1.0) & (np.abs(y) <= 1.0)
    uv = np.stack([(x + 1.0) * 0.5, (y + 1.0) * 0.5], axis=-1)
    uv[~mask] = 0.5
    p[~mask] = centre
    to_eye = -p
    to_light = np.asarray(light, dtype=np.float64) - p
    view = tangent_space(to_eye / np.linalg.norm(to_eye, axis=-1, keepdims=True), tw, bw, nw)
    lvec = tangent_space(to_light / np.maximum(np.linalg.norm(to_light, axis=-1, keepdims=True), 1e-300), tw, bw, nw)
    view[~mask] = (0.0, 0.0, 1.0)
    lvec[~mask] = (0.0, 0.0, 1.0)
    return GBuffer(np.ascontiguousarray(uv), np.ascontiguousarray(view), np.ascontiguousarray(lvec),
                   np.ascontiguousarray(mask))
