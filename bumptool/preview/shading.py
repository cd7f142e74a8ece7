"""Per-pixel lighting of the preview: the seed's fragment shader and Blinn-Phong.

Vectors are in tangent space (T = +u, B = +v, N = +Z), unit length, and
computed per pixel: ``l`` from the shaded point to the light, ``v`` to the eye.
Colours are display values in [0, 1]; the result is clamped to [0, 1].
"""

from __future__ import annotations

import math

from numba import njit

AMBIENT = 0.1
"""The seed's ``iamb``."""
SPECULAR_POWER = 0.3
"""The seed's ``power`` (specular weight)."""
BLINN_EXPONENT = 32.0
EMBOSS_AMBIENT = AMBIENT
S_SEED, S_BLINN = 0, 1


@njit(cache=True, inline="always")
def _clamp01(x):
    return min(max(x, 0.0), 1.0)


@njit(cache=True, inline="always")
def normalize3(x, y, z):
    """(x, y, z) / |(x, y, z)|, or +Z for a zero vector (never NaN)."""
    length = math.sqrt(x * x + y * y + z * z)
    if length == 0.0 or not math.isfinite(length):
        return 0.0, 0.0, 1.0
    return x / length, y / length, z / length


@njit(cache=True, inline="always")
def light_factor(model, nx, ny, nz, lx, ly, lz, vx, vy, vz):
    """(diffuse multiplier, white specular) for normal n, light l, eye v.

    model 0, the seed (NormalMapping.frag): the diffuse colour is scaled by
    ``0.1 + clamp(n.l) + 0.3 * clamp((v + l).n)`` and there is no separate
    specular (the seed's unnormalised ``v + l`` is kept on purpose).
    model 1, Blinn-Phong: ``0.1 + clamp(n.l)`` on the diffuse colour plus
    ``0.3 * clamp(n.h)^32`` white, with ``h = normalize(l + v)``, lit side only.
    """
    ndotl = nx * lx + ny * ly + nz * lz
    if model == 0:
        spec = (nx * (vx + lx) + ny * (vy + ly) + nz * (vz + lz))
        return AMBIENT + _clamp01(ndotl) + SPECULAR_POWER * _clamp01(spec), 0.0
    hx, hy, hz = normalize3(lx + vx, ly + vy, lz + vz)
    spec = 0.0
    if ndotl > 0.0:
        ndoth = max(nx * hx + ny * hy + nz * hz, 0.0)
        spec = SPECULAR_POWER * ndoth ** BLINN_EXPONENT
    return AMBIENT + _clamp01(ndotl), spec


@njit(cache=True, inline="always")
def emboss_factor(fd, m):
    """Emboss (eqs. 9-11): diffuse multiplier ``ambient + clamp(F_d + m)``, diffuse only."""
    return EMBOSS_AMBIENT + _clamp01(fd + m)
