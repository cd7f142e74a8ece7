"""The texture-coordinate part of every parallax technique of the seed notes (section 4).

Each function takes the fragment's UV ``t`` (v up), the unit tangent-space
vector ``v`` from the fragment to the eye (T = +u, B = +v, N = out), the depth
field D (H, W) in [0, 1], and the depth scale S (UV units, a fraction of the
texture width), and returns ``(u, v, fetches)``: the UV to shade with and the
number of depth lookups it made. They all read D through the one sampler in
:mod:`bumptool.preview.sampler` (bilinear, wrap, level 0).

Where this differs from the seed's shader code, and why (docs/preview.md):

* Offsets along v are multiplied by W/H: S is a fraction of the texture
  *width*, so a non-square texture keeps square texels (docs/conventions.md).
* ``parallax`` is eq. 19, ``t - v.xy/v.z * D(t) * S``: what the seed's
  ``pallaxWithOffsetLimit`` actually computes. ``offset-limited`` is Welsh's
  true offset limiting, ``t - v.xy * D(t) * S`` (no division by v.z).
* Layer positions are computed as ``t - i*dtex`` and depths as ``i/n`` rather
  than accumulated (equal in exact arithmetic, no drift at hundreds of layers),
  and every layer loop is capped at ``ceil(n) + 1`` iterations.
* ``pom``: the weight's 0/0 (both deltas zero) is guarded (weight 0).
* ``pom-zink`` (occlusionPallaxMapping2) reads height = 1 - D, marches *away*
  from the eye (the port adds the offset and so marches toward it), starts at
  its argument ``t`` (the port reads the global TexVertUV), and uses a zero
  direction when v.xy = 0 (normalize(0) is NaN).
* v.z is clamped to at least :data:`MIN_VZ` so a ray at the horizon stays finite.
"""

from __future__ import annotations

import math

from numba import njit

from bumptool.names import LAYER_MODES, TECHNIQUE_ID
from bumptool.preview.defaults import DEFAULT_TARGET_TEXELS, MAX_LAYERS  # noqa: F401 (used by render)
from bumptool.preview.sampler import sample, texel_cell, to_texel

RELIEF_SEARCHES = 5
"""Binary-search steps of the seed's reliefParallaxMapping."""
MIN_VZ = 1e-3

# Kernel ids (compile-time constants of the render kernel), all from the one table in bumptool.names.
T_FLAT = TECHNIQUE_ID["flat"]
T_BUMP = TECHNIQUE_ID["bump"]
T_EMBOSS = TECHNIQUE_ID["emboss"]
T_NORMAL = TECHNIQUE_ID["normal"]
T_PARALLAX = TECHNIQUE_ID["parallax"]
T_OFFSET_LIMITED = TECHNIQUE_ID["offset-limited"]
T_STEEP = TECHNIQUE_ID["steep"]
T_RELIEF = TECHNIQUE_ID["relief"]
T_POM = TECHNIQUE_ID["pom"]
T_ZINK = TECHNIQUE_ID["pom-zink"]
T_CONE = TECHNIQUE_ID["cone"]
T_RELAXED_CONE = TECHNIQUE_ID["relaxed-cone"]
T_REFERENCE = TECHNIQUE_ID["reference"]
M_SEED = LAYER_MODES.index("seed")
M_AUTO = LAYER_MODES.index("auto")
M_RANGE = LAYER_MODES.index("range")


@njit(cache=True, inline="always")
def layer_count(mode, lo, hi, vx, vy, vz, scale, width, target):
    """Layer count n (float) for one ray.

    mode 0 (seed) and 2 (range): ``mix(hi, lo, |v.z|)`` as in the seed.
    mode 1 (auto): ``ceil(L / target)`` where ``L = S*W*|v.xy|/v.z`` is the
    length in texels of the ray's path through the relief, so one layer step
    is at most ``target`` texels. Always in [1, MAX_LAYERS].
    """
    if mode == 1:
        length = scale * width * math.sqrt(vx * vx + vy * vy) / vz
        n = math.ceil(length / target)
    else:
        n = hi + (lo - hi) * abs(vz)
    return min(max(n, 1.0), float(MAX_LAYERS))


@njit(cache=True, inline="always")
def offset_per_depth(vx, vy, vz, scale, aspect):
    """UV shift per unit depth along the view ray: S * (vx/vz, vy/vz * W/H)."""
    return scale * vx / vz, scale * vy / vz * aspect


@njit(cache=True)
def parallax_uv(depth, tu, tv, ou, ov):
    """Eq. 19: ``t - v.xy/v.z * D(t) * S`` (ou, ov from :func:`offset_per_depth`)."""
    d = sample(depth, tu, tv)
    return tu - ou * d, tv - ov * d, 1


@njit(cache=True)
def steep_search(depth, tu, tv, ou, ov, n):
    """The seed's layer search: first layer i with D(t - i*dtex) <= i/n.

    Returns (u, v, i, D at the returned point, fetches).
    """
    layer_h = 1.0 / n
    du = ou / n
    dv = ov / n
    cap = int(math.ceil(n)) + 1
    i = 0
    cu, cv = tu, tv
    d = sample(depth, cu, cv)
    fetches = 1
    while d > i * layer_h and i < cap:
        i += 1
        cu = tu - i * du
        cv = tv - i * dv
        d = sample(depth, cu, cv)
        fetches += 1
    return cu, cv, i, d, fetches


@njit(cache=True)
def relief_uv(depth, tu, tv, ou, ov, n, searches):
    """Steep search, then ``searches`` binary-search steps (the seed's reliefParallaxMapping)."""
    layer_h = 1.0 / n
    cu, cv, i, d, fetches = steep_search(depth, tu, tv, ou, ov, n)
    layer = i * layer_h
    ddu = ou / n * 0.5
    ddv = ov / n * 0.5
    dh = layer_h * 0.5
    cu += ddu
    cv += ddv
    layer -= dh
    for _ in range(searches):
        ddu *= 0.5
        ddv *= 0.5
        dh *= 0.5
        d = sample(depth, cu, cv)
        fetches += 1
        if d > layer:  # the ray is above the surface: go deeper
            cu -= ddu
            cv -= ddv
            layer += dh
        else:
            cu += ddu
            cv += ddv
            layer -= dh
    return cu, cv, fetches


@njit(cache=True)
def pom_uv(depth, tu, tv, ou, ov, n):
    """The seed's occlusionPallaxMapping1: steep search, then linear interpolation of the last two layers."""
    layer_h = 1.0 / n
    cu, cv, i, d, fetches = steep_search(depth, tu, tv, ou, ov, n)
    layer = i * layer_h
    pu = cu + ou / n
    pv = cv + ov / n
    next_h = d - layer
    prev_h = sample(depth, pu, pv) - layer + layer_h
    fetches += 1
    denom = next_h - prev_h
    weight = next_h / denom if denom != 0.0 else 0.0  # 0/0 guard
    return pu * weight + cu * (1.0 - weight), pv * weight + cv * (1.0 - weight), fetches


@njit(cache=True)
def zink_uv(depth, tu, tv, vx, vy, vz, scale, aspect, n_float):
    """Zink's POM (the seed's occlusionPallaxMapping2) with the port's faults fixed.

    Marches the ray height from 1 down in ``int(n)`` steps, reading height
    h = 1 - D, away from the eye, from ``t``; interpolates the last two samples.
    """
    n = max(int(n_float), 1)
    step = 1.0 / n
    lxy = math.sqrt(vx * vx + vy * vy)
    limit = lxy / vz * scale
    if lxy > 0.0:
        max_u = -vx / lxy * limit
        max_v = -vy / lxy * limit * aspect
    else:
        max_u = 0.0
        max_v = 0.0
    ray_h = 1.0
    cur_u = 0.0
    cur_v = 0.0
    last_u = 0.0
    last_v = 0.0
    last_h = 1.0
    fetches = 0
    i = 0
    while i < n:
        h = 1.0 - sample(depth, tu + cur_u, tv + cur_v)
        fetches += 1
        if h > ray_h:
            delta1 = h - ray_h
            delta2 = (ray_h + step) - last_h
            total = delta1 + delta2
            ratio = delta1 / total if total != 0.0 else 0.0
            cur_u = ratio * last_u + (1.0 - ratio) * cur_u
            cur_v = ratio * last_v + (1.0 - ratio) * cur_v
            break
        i += 1
        ray_h = 1.0 - i * step
        last_u = cur_u
        last_v = cur_v
        cur_u = i * step * max_u
        cur_v = i * step * max_v
        last_h = h
    return tu + cur_u, tv + cur_v, fetches


@njit(cache=True, inline="always")
def footprint_min(tex, u, v):
    """The smallest of the four texels a bilinear lookup of ``tex`` at (u, v) reads (a GPU's textureGather):
    a cone that holds at every texel of the footprint, not an interpolated one wider than some of them."""
    h, w = tex.shape
    c, r = to_texel(u, v, w, h)
    c0, c1, r0, r1, _, _ = texel_cell(c, r, w, h)
    return min(min(tex[r0, c0], tex[r0, c1]), min(tex[r1, c0], tex[r1, c1]))


@njit(cache=True)
def cone_march(depth, cone, tu, tv, ou, ov, tr, steps, searches, min_k, target_texels, texels_per_k):
    """Cone stepping (Dummer; with a relaxed map, Policarpo & Oliveira), then a binary search if it crossed.

    At ray depth k (units of S) over D(x), the cone of ratio c holds no surface (relaxed: the step
    crosses it at most once), so the ray advances dk = c (D - k) / (tr + c), tr = the ray's horizontal
    texels per texel of depth, and at least ``min_k`` (a fixed fraction of a texel along the ray: it
    ends the Zeno crawl of cone stepping beside walls, where cones are narrow). Stops under the
    surface or after ``steps`` steps. A crossing is bracketed between the last point above and the
    first below: halvings until the bracket (``texels_per_k`` texels per unit of k) is under
    ``target_texels`` texels, at most ``searches`` (``target_texels`` <= 0: exactly ``searches``), then
    one secant step. One fetch per step (depth and cone are one two-channel texel, as the papers pack
    them), one per halving. Returns (u, v, fetches).
    """
    k = 0.0
    ka = 0.0
    ga = sample(depth, tu, tv)
    gb = 0.0
    fetches = 0
    crossed = False
    for _ in range(steps):
        d = sample(depth, tu - k * ou, tv - k * ov)
        c = footprint_min(cone, tu - k * ou, tv - k * ov)
        fetches += 1
        gap = d - k
        if gap <= 0.0:
            crossed = True
            gb = gap
            break
        ka = k
        ga = gap
        dk = c * gap / (tr + c) if tr + c > 0.0 else gap
        k += max(dk, min_k)
    if not crossed:
        return tu - k * ou, tv - k * ov, fetches
    kb = k
    n = searches
    if target_texels > 0.0:  # stop once the bracket is under target_texels (each halving halves it)
        length = (kb - ka) * texels_per_k
        n = min(int(math.ceil(math.log2(length / target_texels))), n) if length > target_texels else 0
    for _ in range(n):
        km = 0.5 * (ka + kb)
        gm = sample(depth, tu - km * ou, tv - km * ov) - km
        fetches += 1
        if gm > 0.0:
            ka, ga = km, gm
        else:
            kb, gb = km, gm
    denom = ga - gb
    kh = ka + (kb - ka) * (ga / denom) if denom > 0.0 else kb
    return tu - kh * ou, tv - kh * ov, fetches
