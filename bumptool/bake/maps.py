"""What each map stores per sample, and how a texel's K samples become its value.

* ``normal``: the HIGH's interpolated unit normal at the hit, in the LOW's viewer
  frame (:func:`bumptool.bake.frames.to_tangent_space`), OpenGL (green = +v);
  a texel's samples are summed and normalised.
* ``height``: the signed distance from the LOW surface to the hit along the ray
  (model units, > 0 outside); the mean of the samples.
* ``object-normal``: the HIGH normal itself (model space), summed and normalised.
* ``ao``: the share of cosine-distributed hemisphere rays around the HIGH normal
  that leave the HIGH unoccluded within the AO distance (1 = open); the mean.
* ``mask``: texels where at least one sample hit.

Encoding to [0, 1] for files: :func:`encode_height` (the depth scale S recorded
with it) and :func:`bumptool.conventions.encode_normals`.
"""

from __future__ import annotations

import numpy as np

from bumptool.names import BAKE_MAPS

GOLDEN = 0.6180339887498949


def check_maps(maps) -> tuple[str, ...]:
    """Map names from a list or a comma-separated string, in :data:`BAKE_MAPS` order; ValueError if unknown."""
    if isinstance(maps, str):
        maps = maps.split(",")
    names = {m.strip().lower() for m in maps if m.strip()}
    unknown = sorted(names - set(BAKE_MAPS))
    if unknown:
        raise ValueError(f"unknown map {unknown[0]!r}; expected some of {', '.join(BAKE_MAPS)}")
    if not names:
        raise ValueError("no map asked for")
    return tuple(m for m in BAKE_MAPS if m in names)


def hemisphere_pattern(rays: int) -> np.ndarray:
    """(R, 2) points in [0, 1)^2 (Hammersley: (i + 0.5)/R, radical inverse of i), the AO ray pattern."""
    i = np.arange(rays)
    inv = np.zeros(rays)
    f = 0.5
    n = i.copy()
    while n.any():
        inv += f * (n & 1)
        n >>= 1
        f *= 0.5
    return np.stack([(i + 0.5) / rays, inv], axis=1)


def orthonormal_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (S, 3) completing unit ``n`` (S, 3) to a right-handed frame (Duff et al. 2017)."""
    sign = np.where(n[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    x = np.stack([1.0 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    y = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return x, y


def ao_directions(normal: np.ndarray, texel: np.ndarray, pattern: np.ndarray) -> np.ndarray:
    """(S, R, 3) cosine-distributed unit directions about ``normal`` (S, 3).

    The pattern is rotated about the normal by frac(texel * golden ratio) turns,
    a fixed per-texel angle, so neighbouring texels do not share the same rays.
    """
    x, y = orthonormal_basis(normal)
    rot = np.mod(np.asarray(texel, np.float64) * GOLDEN, 1.0)[:, None]
    phi = 2.0 * np.pi * np.mod(pattern[None, :, 1] + rot, 1.0)
    r = np.sqrt(pattern[None, :, 0])
    z = np.sqrt(np.maximum(1.0 - pattern[None, :, 0], 0.0))
    return ((r * np.cos(phi))[..., None] * x[:, None, :] + (r * np.sin(phi))[..., None] * y[:, None, :]
            + z[..., None] * normal[:, None, :])


def encode_height(distance: np.ndarray, valid: np.ndarray, world_per_uv: float) -> tuple[np.ndarray, dict]:
    """Signed distances (H, W) in model units -> heights h in [0, 1] and the scale to record.

    h = (d - d_min) / (d_max - d_min) over the ``valid`` texels (white = highest
    hit). The relief depth S = (d_max - d_min) / world_per_uv is in UV units
    (a fraction of the texture width, docs/conventions.md), so the map describes
    the baked relief at its true scale; ``zero`` is the h of the LOW surface
    itself (d = 0). A flat bake (d_max = d_min) gets S from a range of 1e-9 of
    the LOW's UV scale and h = 1. Returns (h float64, {"depth", "zero", "min", "max"}).
    """
    d = np.asarray(distance, np.float64)
    if valid.any():
        lo, hi = float(d[valid].min()), float(d[valid].max())
    else:
        lo = hi = 0.0
    span = hi - lo
    if not span > 0:
        span = 1e-9 * world_per_uv
        lo = hi - span
    h = np.clip((d - lo) / span, 0.0, 1.0)
    return h, {"depth": span / world_per_uv, "zero": (0.0 - lo) / span, "min": lo, "max": hi}


def world_per_uv(positions, uvs, faces) -> float:
    """The LOW's model units per UV unit: sqrt(total 3D area / total UV area); 1 if the UVs have no area."""
    p = np.asarray(positions, np.float64)[faces]
    a3 = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    t = np.asarray(uvs, np.float64)[faces]
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    a2 = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
    return float(np.sqrt(a3 / a2)) if a2 > 0 and a3 > 0 else 1.0
