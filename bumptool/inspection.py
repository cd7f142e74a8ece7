"""Diagnostics for textures: value statistics, and for normal maps unit length, green convention, tiling.

Convention guess. A normal map that comes from a height has slopes
p = -n_x / n_z = S dh/dx and q = -n_y / n_z = S dh/dy (y up, OpenGL), so the
field (p, q) is a gradient and its curl dp/dy - dq/dx vanishes (integrability).
Read with the wrong green sign, q flips and the curl becomes dp/dy + dq/dx,
which is as large as the map's mixed second derivatives. The guess compares the
two curl energies; score = (E_wrong - E_right) / (E_wrong + E_right) in [0, 1]
(0: no evidence, e.g. a flat map or one varying along one axis only).

Tiling: the jump across the wrap seam (last column -> first, last row -> first)
compared with the median jump between neighbouring interior texels.
"""

from __future__ import annotations

import numpy as np

from bumptool.conventions import decode_normals

CONVENTION_MIN_SCORE = 0.2
"""Below this curl score the convention is reported as 'unknown'."""

TILE_RATIO_MAX = 3.0
"""A seam jump more than this many times the typical interior jump means 'does not tile'."""


def describe_pixels(pixels: np.ndarray) -> dict:
    """Per-channel min / max / mean and NaN / inf counts of (H, W, C) pixels (NaN-tolerant)."""
    px = np.asarray(pixels, dtype=np.float32)
    finite = np.isfinite(px)
    chans = []
    for c in range(px.shape[2]):
        vals = px[..., c][finite[..., c]]
        chans.append({"min": float(vals.min()) if vals.size else None,
                      "max": float(vals.max()) if vals.size else None,
                      "mean": float(vals.mean(dtype=np.float64)) if vals.size else None})
    return {"nan": int(np.count_nonzero(np.isnan(px))), "inf": int(np.count_nonzero(np.isinf(px))),
            "channel_stats": chans}


def unit_tolerance(bits: int, is_float: bool) -> float:
    """Largest length error |n| - 1 that quantisation of a unit normal to ``bits`` explains."""
    if is_float:
        return 1e-3
    return max(2e-3, 1.5 * np.sqrt(3.0) / ((1 << bits) - 1))


def looks_like_normal_map(pixels: np.ndarray) -> bool:
    """True if (H, W, >=3) pixels decode to mostly near-unit vectors facing +Z."""
    px = np.asarray(pixels)
    if px.ndim != 3 or px.shape[2] < 3 or not np.all(np.isfinite(px[..., :3])):
        return False
    n = px[..., :3].astype(np.float32) * 2.0 - 1.0
    length = np.linalg.norm(n, axis=-1)
    return bool(np.median(np.abs(length - 1.0)) < 0.05 and np.mean(n[..., 2] > 0) > 0.9)


def non_unit_share(rgb: np.ndarray, *, tolerance: float) -> float:
    """Share of texels whose decoded vector rgb*2-1 has | |n| - 1 | > tolerance."""
    n = np.asarray(rgb, dtype=np.float32)[..., :3] * 2.0 - 1.0
    return float(np.mean(np.abs(np.linalg.norm(n, axis=-1) - 1.0) > tolerance))


def _slopes(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    nz = np.maximum(normals[..., 2].astype(np.float64), 1e-3)
    return -normals[..., 0] / nz, -normals[..., 1] / nz


def curl_energies(normals: np.ndarray) -> tuple[float, float]:
    """Mean squared curl of the slope field read as OpenGL and as DirectX: (E_opengl, E_directx).

    normals : (H, W, 3) decoded as OpenGL (green up). Central differences with wrap,
    d/dy = -d/drow (v up). Per-texel units; only the ratio matters.
    """
    p, q = _slopes(normals)
    dp_dy = -(np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)) / 2.0
    dq_dx = (np.roll(q, -1, axis=1) - np.roll(q, 1, axis=1)) / 2.0
    return float(np.mean((dp_dy - dq_dx) ** 2)), float(np.mean((dp_dy + dq_dx) ** 2))


def guess_convention(normals: np.ndarray) -> dict:
    """Guess whether a map decoded as OpenGL is really OpenGL or DirectX, from its curl.

    Returns {"convention": "opengl" | "directx" | "unknown", "score": float in [0, 1],
    "curl_opengl": E, "curl_directx": E}.
    """
    e_gl, e_dx = curl_energies(normals)
    total = e_gl + e_dx
    score = 0.0 if total <= 1e-20 else abs(e_dx - e_gl) / total
    guess = "unknown" if score < CONVENTION_MIN_SCORE else ("opengl" if e_gl < e_dx else "directx")
    return {"convention": guess, "score": round(score, 4), "curl_opengl": e_gl, "curl_directx": e_dx}


def tiling(values: np.ndarray) -> dict:
    """Seam jump over typical interior jump, per axis, for (H, W) or (H, W, C) values.

    Returns {"tiles": bool, "ratio_u": float, "ratio_v": float}; an axis shorter
    than 3 texels counts as tiling (ratio 0).
    """
    x = np.asarray(values, dtype=np.float64)
    if x.ndim == 2:
        x = x[..., None]

    def ratio(axis: int) -> float:
        n = x.shape[axis]
        if n < 3:
            return 0.0
        jumps = np.abs(np.diff(x, axis=axis)).sum(axis=-1)
        seam = np.abs(np.take(x, 0, axis=axis) - np.take(x, n - 1, axis=axis)).sum(axis=-1)
        typical = float(np.mean(jumps))
        return float(np.mean(seam)) / max(typical, 1e-6)

    ru, rv = ratio(1), ratio(0)
    return {"tiles": bool(ru <= TILE_RATIO_MAX and rv <= TILE_RATIO_MAX), "ratio_u": round(ru, 3),
            "ratio_v": round(rv, 3)}


def angle_degrees(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees between unit vectors (..., 3), computed with atan2 (accurate near 0)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.sum(a * b, axis=-1)
    return np.degrees(np.arctan2(cross, dot))


def normal_map_report(rgb: np.ndarray, *, bits: int, is_float: bool, convention: str = "opengl") -> dict:
    """The normal-map part of ``inspect``: non-unit share, convention guess, tiling.

    rgb : (H, W, >=3) encoded values in [0, 1]. ``convention`` is how to decode
    before the guess (the guess is about the file as stored, so use 'opengl').
    """
    tol = unit_tolerance(bits, is_float)
    normals = decode_normals(rgb, convention=convention)
    return {"non_unit_share": non_unit_share(rgb, tolerance=tol), "unit_tolerance": round(tol, 5),
            "convention_guess": guess_convention(normals), "tiling": tiling(normals)}


def compare_with_height(rgb: np.ndarray, height: np.ndarray, *, depth: float, convention: str = "opengl",
                        kernel: str | None = None, edges: str = "wrap") -> dict:
    """Angle between a normal map and the normal a height implies at ``depth``.

    rgb : (H, W, >=3) encoded normal map; height : (H, W) in [0, 1].
    Returns {"mean_deg", "p95_deg", "max_deg"}. ValueError if the shapes differ.
    """
    from bumptool.heightfield import DEFAULT_KERNEL, height_to_normal

    if rgb.shape[:2] != height.shape:
        raise ValueError(f"sizes differ: normal {rgb.shape[1]}x{rgb.shape[0]}, height {height.shape[1]}x{height.shape[0]}")
    implied = height_to_normal(height, depth=depth, kernel=kernel or DEFAULT_KERNEL, edges=edges)
    ang = angle_degrees(decode_normals(rgb, convention=convention), implied)
    return {"mean_deg": round(float(ang.mean()), 4), "p95_deg": round(float(np.percentile(ang, 95)), 4),
            "max_deg": round(float(ang.max()), 4)}


def inspect_file(path: str, *, height: str | None = None, depth: float | None = None,
                 convention: str | None = None, force_normal: bool = False) -> dict:
    """Everything ``bumptool inspect`` reports about the image at ``path``, as a JSON-safe dict.

    Always: size [W, H], channels (names), bits, float, format, metadata
    (bumptool:* keys), nan, inf, channel_stats (min / max / mean per channel,
    NaN-tolerant), normal_map (bool). For a normal map (3+ channels and either
    bumptool metadata saying so, ``force_normal``, or mostly unit vectors facing
    +Z) without NaN: non_unit_share, unit_tolerance, convention_guess, tiling;
    otherwise tiling of the raw values. With ``height``: compare = {height, depth,
    convention, mean_deg, p95_deg, max_deg}, depth and convention defaulting to
    the map's metadata, then to 0.05 / opengl. BumptoolError naming the file for
    unreadable files or mismatched sizes.
    """
    from bumptool.conventions import DEFAULT_DEPTH, NORMAL_CONVENTIONS
    from bumptool.errors import BumptoolError
    from bumptool.heightfield import KERNELS
    from bumptool.images import read_height, read_image

    image = read_image(path, allow_nonfinite=True)
    res = {"size": [image.width, image.height], "channels": list(image.channel_names),
           "bits": image.bits, "float": image.is_float, "format": image.format,
           "metadata": image.metadata, **describe_pixels(image.pixels)}
    is_normal = image.nchannels >= 3 and (force_normal or image.metadata.get("kind") in ("normal", "packed")
                                          or looks_like_normal_map(image.pixels))
    res["normal_map"] = bool(is_normal)
    if not is_normal:
        res["tiling"] = tiling(image.pixels)
    elif res["nan"] == 0 and res["inf"] == 0:
        res.update(normal_map_report(image.pixels[..., :3], bits=image.bits, is_float=image.is_float))
    if height is not None:
        if not is_normal:
            raise BumptoolError("--height compares a normal map with a height, but this is not a normal map "
                                "(pass --normal to force)", path)
        h, _ = read_height(height)
        if depth is None:
            try:
                depth = float(image.metadata.get("depth", DEFAULT_DEPTH))
            except ValueError:
                depth = DEFAULT_DEPTH
        conv = convention or image.metadata.get("convention") or "opengl"
        if conv not in NORMAL_CONVENTIONS:
            conv = "opengl"
        kernel = image.metadata.get("kernel")
        try:
            cmp = compare_with_height(image.pixels[..., :3], h, depth=depth, convention=conv,
                                      kernel=kernel if kernel in KERNELS else None)
        except ValueError as e:
            raise BumptoolError(f"{e} ({height})", path) from None
        res["compare"] = {"height": height, "depth": depth, "convention": conv, **cmp}
    return res
