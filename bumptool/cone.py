"""Cone step maps: for each texel, the widest cone of empty space above its surface point (Dummer 2006),
or the relaxed cone (Policarpo & Oliveira, GPU Gems 3 ch. 18), baked on the CPU in O(L·N²).

Definitions (texel model: the surface is the set of texel-centre points p with depth z_p = D_p · S · W
in texels; horizontal distances in texels, so the ratio is dimensionless and equal to the UV-unit ratio
at depth scale S):

* **conservative** ratio c(p) = min over q with z_q < z_p of |q - p| / (z_p - z_q): the cone with its apex
  at p's surface point, opening upward, holds no surface point. None above: the cap ``max_ratio``.
* **relaxed** (bumptool's definition, after Policarpo): along every lattice ray from p (q = p + j·(a, b),
  (a, b) primitive), the ray from the top (depth 0) down the cone's edge to the apex enters the surface at
  most once: once below a texel it stays below the texels nearer the apex. With slopes
  g_j = (z_p - z_q) / |q - p|, that holds for 1/c if 1/c >= g_j for every g_j that is not a record low of
  its ray (g_j > min of g before it). Conservative cones satisfy it (1/c >= every g).

The bake (``s`` = 1 / ratio, the steepest slope the cone must clear):

1. **Near disc, exact.** Every texel q with |q - p| < R (``radius``, default 5) is visited along the
   primitive lattice rays of the disc (about pi·R² ≈ 80 texels): the largest slope (conservative) and the
   largest non-record slope (relaxed), O(R²·N²).
2. **Far, by depth levels.** The depth range is cut into L equal levels (``levels``, default 32). For
   each level one exact 2-D Euclidean distance transform gives d_l(p), the distance to the level's
   nearest texel (on blocks of b² texels from 1024² on, b = 2 or 4: then d_l is the block distance
   times b minus (b - 1)·sqrt(2), still a lower bound; 16 times less transform work at b = 4);
   every texel q of the level at distance >= R has (z_p - z_q) / |q - p| <= (z_p - min_l) / max(d_l, R),
   with min_l the level's shallowest depth. The max over levels bounds every far slope from above, so
   the cone is never wider than the true one (the quantisation error is the level's depth span, at most
   range / L, over a distance of at least R: absorbed analytically, never rounded the unsafe way).
   O(L·N²). Both maps treat every far texel as a constraint (the relaxed rule is applied in the disc),
   so a relaxed cone is narrower than its definition allows beyond R, never wider.
3. A relaxed ratio is at most :data:`RELAXED_WIDENING` times the conservative one (measured guard).
4. The ratio is min(1/s, ``max_ratio``) (a wider cone is stored as the cap, still conservative), rounded
   down to float32.

Rejected: brute force (O(N⁴), hours at 2048²); marching 16-32 directions per texel for the relaxed
cone (misses thin features between directions, and costs ~R·K samples per texel with R up to
max_ratio · S · W texels, 25 G samples at 2048²).

``edges``: ``wrap`` tiles the texture (periodic distances); ``clamp`` and ``mirror`` use the image only:
a clamped or mirrored copy of q outside is never nearer to p than q itself, so it adds no constraint
to the conservative cone; relaxed rays end at the border.
"""

from __future__ import annotations

import math

import numpy as np

from bumptool.names import CONE_BITS, EDGE_MODES

DEFAULT_MAX_RATIO = 4.0
"""Widest stored cone (ratio = horizontal / depth): 76° from the vertical. A ray at 80° tilt (tan = 5.7)
steps 41 % of its height gap with it; wider cones buy little and cost storage precision."""
RELAXED_WIDENING = 1.5
"""A relaxed cone is at most this many times as wide as the conservative one. The relaxed definition holds
for rays from the top through the apex; a cone step starts on the axis at any depth, and on the bilinear
surface between texel centres. Measured on sharp 3×3 pillars at 70° (512², bench ``cone``): uncapped,
2.1 % of pixels were over a texel off (p99 49 texels); capped at 1.5, 0.18 % (p99 0) for 3 % more fetches.
With the search stopping at a quarter texel (512², 256² image), a cap of 2 saves 1-2 % of the fetches
(pillars 34.0 -> 33.5 at 70°, 49.8 -> 49.0 at 80°) and raises the pillars' share over a texel
(0.19 -> 0.27 % at 70°, 0.35 -> 0.54 % at 80°), 3 takes it past relief's; a near disc of radius 8 instead of
5 saves under 1 %."""
DEFAULT_LEVELS = 32
"""Depth levels of the far bound (one distance transform each)."""
DEFAULT_RADIUS = 5.0
"""Radius of the exact near disc, texels."""


def _primitive_dirs(radius: float) -> np.ndarray:
    r = int(math.ceil(radius))
    out = [(a, b) for a in range(-r, r + 1) for b in range(-r, r + 1)
           if (a or b) and math.gcd(a, b) == 1 and a * a + b * b < radius * radius]
    return np.array(out if out else [(1, 0)], np.int64).reshape(-1, 2)


def _block(shape: tuple[int, int], wrap: bool) -> int:
    """Texels per side of the far bound's blocks: 1 up to 512², then 2, then 4 from 1536² on (a side
    that the block does not divide keeps smaller blocks when wrapping, so the tiling stays exact)."""
    n = max(shape)
    block = 1 if n <= 512 else (2 if n < 1536 else 4)
    while wrap and block > 1 and (shape[0] % block or shape[1] % block):
        block //= 2
    return block


def _coarse_shape(shape: tuple[int, int], block: int) -> tuple[int, int]:
    return -(-shape[0] // block), -(-shape[1] // block)


def _block_any(mask: np.ndarray, block: int, coarse: tuple[int, int]) -> np.ndarray:
    """(h, w) bool: the block holds a True texel."""
    if block == 1:
        return np.ascontiguousarray(mask)
    h, w = mask.shape
    padded = np.zeros((coarse[0] * block, coarse[1] * block), bool)
    padded[:h, :w] = mask
    return np.ascontiguousarray(padded.reshape(coarse[0], block, coarse[1], block).any(axis=(1, 3)))


def _levels(z: np.ndarray, levels: int) -> np.ndarray:
    """Level index per texel (H, W) int64: ``levels`` equal slices of the depth range (0 = shallowest)."""
    lo, hi = float(z.min()), float(z.max())
    if not hi > lo:
        return np.zeros(z.shape, np.int64)
    return np.minimum(((z - lo) * (levels / (hi - lo))).astype(np.int64), levels - 1)


def _check(field: np.ndarray, depth: float, edges: str, levels: int, radius: float, max_ratio: float) -> None:
    if field.ndim != 2 or field.size == 0:
        raise ValueError(f"expected a non-empty (H, W) height, got shape {field.shape}")
    if not np.isfinite(field).all():
        raise ValueError("the height holds NaN or infinite values")
    if not (math.isfinite(depth) and depth > 0):
        raise ValueError(f"depth must be > 0 and finite (UV units), got {depth}")
    if edges not in EDGE_MODES:
        raise ValueError(f"unknown edge mode {edges!r}; expected one of {', '.join(EDGE_MODES)}")
    if not (isinstance(levels, int) and levels >= 1):
        raise ValueError(f"levels must be an integer >= 1, got {levels!r}")
    if not (math.isfinite(radius) and radius >= 1):
        raise ValueError(f"radius must be >= 1 texel, got {radius}")
    if not (math.isfinite(max_ratio) and max_ratio > 0):
        raise ValueError(f"max_ratio must be > 0, got {max_ratio}")


def cone_slopes(height_or_depth: np.ndarray, *, depth: float, edges: str = "wrap", is_depth: bool = False,
                levels: int = DEFAULT_LEVELS, radius: float = DEFAULT_RADIUS) -> tuple[np.ndarray, np.ndarray]:
    """(conservative, relaxed) steepest slopes s = 1 / ratio, each (H, W) float64 >= 0 (0: no constraint).

    Inputs as :func:`cone_map`. Both come from one bake (the near disc and the levels are shared).
    """
    from bumptool import _cone_kernels as k
    from bumptool.row_bands import run_bands

    field = np.asarray(height_or_depth, np.float64)
    _check(field, depth, edges, levels, radius, DEFAULT_MAX_RATIO)
    d = field if is_depth else 1.0 - field
    z = np.ascontiguousarray(d * (depth * field.shape[1]))  # depth in texels
    wrap = edges == "wrap"
    s_cons = np.empty_like(z)
    s_relax = np.empty_like(z)
    pad = int(math.ceil(radius))
    if wrap:
        zpad = np.pad(z, pad, mode="wrap")
    else:
        zpad = np.pad(z, pad, mode="constant", constant_values=np.nan)
    run_bands(k.near_search, (zpad, pad, _primitive_dirs(radius), float(radius), s_cons, s_relax), z.shape[0])
    del zpad
    s_far = np.zeros_like(z)
    idx = _levels(z, levels)
    block = _block(z.shape, wrap)
    coarse = _coarse_shape(z.shape, block)
    dist2 = np.empty(coarse)
    zmax = float(z.max())
    for level in range(levels):
        mask = idx == level
        if not mask.any():
            continue
        zmin = float(z[mask].min())
        if not zmin < zmax:  # nothing deeper than this level: it constrains no texel
            continue
        edt_squared(_block_any(mask, block, coarse), wrap, dist2)
        run_bands(k.far_update, (z, dist2, block, float(zmin), float(radius), s_far), z.shape[0])
    return np.maximum(s_cons, s_far), np.maximum(s_relax, s_far)


def edt_squared(mask: np.ndarray, wrap: bool, out: np.ndarray) -> None:
    """Squared Euclidean distance (texels²) from every texel to the nearest True texel of ``mask`` (H, W)
    bool, into ``out`` (H, W) float64: exact (Felzenszwalb and Huttenlocher's separable lower envelope of
    parabolas). ``wrap``: the image tiles (distances to the nearest periodic copy); else only texels inside
    count. No True texel: 1e30."""
    from bumptool import _cone_kernels as k
    from bumptool.row_bands import run_bands

    g = np.empty(mask.shape, np.float64)
    run_bands(k.edt_columns, (mask, bool(wrap), g), mask.shape[1])
    run_bands(k.edt_rows, (g, bool(wrap), out), mask.shape[0])


def _ratio(s: np.ndarray, max_ratio: float) -> np.ndarray:
    with np.errstate(divide="ignore"):
        c = np.where(s > 0, 1.0 / np.where(s > 0, s, 1.0), np.inf)
    c = np.minimum(c, max_ratio)
    c32 = c.astype(np.float32)
    return np.where(c32.astype(np.float64) > c, np.nextafter(c32, np.float32(0)), c32)  # never rounded up


def cone_map(height_or_depth: np.ndarray, *, depth: float, edges: str = "wrap", relaxed: bool = False,
             is_depth: bool = False, levels: int = DEFAULT_LEVELS, radius: float = DEFAULT_RADIUS,
             max_ratio: float = DEFAULT_MAX_RATIO) -> np.ndarray:
    """The cone ratio of every texel: (H, W) float32 in (0, max_ratio].

    height_or_depth : (H, W) array in [0, 1], a height (white = high) or, with ``is_depth``, a depth
        (0 = top). depth : the relief depth S in UV units (a fraction of the texture width), > 0.
    ratio = horizontal distance / depth difference (both in texels, or both in UV units at scale S) of the
    widest cone with its apex at the texel's surface point that holds no surface point (``relaxed``:
    that a ray down its edge enters the surface at most once; see the module header). Capped at
    ``max_ratio``; a constant height gives the cap everywhere (never NaN). Never wider than the exact
    cone of the texel model. ``levels``, ``radius``: the bake's accuracy/speed knobs (module header).
    """
    field = np.asarray(height_or_depth, np.float64)
    _check(field, depth, edges, levels, radius, max_ratio)
    s_cons, s_relax = cone_slopes(field, depth=depth, edges=edges, is_depth=is_depth, levels=levels,
                                  radius=radius)
    if relaxed:
        s_relax = np.maximum(s_relax, s_cons / RELAXED_WIDENING)
    return _ratio(s_relax if relaxed else s_cons, max_ratio)


def encode_cone(ratio: np.ndarray, *, bits: int, max_ratio: float = DEFAULT_MAX_RATIO) -> np.ndarray:
    """Integer codes of a ratio map: code = floor((2^bits - 1) · sqrt(ratio / max_ratio)), rounded down so
    that :func:`decode_cone` never gives a wider cone than ``ratio``. uint8 or uint16, same shape."""
    if bits not in CONE_BITS:
        raise ValueError(f"bits must be 8 or 16, got {bits}")
    top = (1 << bits) - 1
    r = np.clip(np.asarray(ratio, np.float64), 0.0, max_ratio)
    code = np.floor(np.sqrt(r / max_ratio) * top).astype(np.int64)
    code = np.clip(code, 0, top)
    code -= decode_cone(code, bits=bits, max_ratio=max_ratio) > r  # float rounding never widens a cone
    return np.clip(code, 0, top).astype(np.uint8 if bits == 8 else np.uint16)


def decode_cone(codes: np.ndarray, *, bits: int, max_ratio: float = DEFAULT_MAX_RATIO) -> np.ndarray:
    """Ratios of integer codes: max_ratio · (code / (2^bits - 1))², float64."""
    top = (1 << bits) - 1
    c = np.asarray(codes, np.float64) / top
    return max_ratio * c * c
