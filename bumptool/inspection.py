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

from bumptool.conventions import decode_normals, vector_lengths

CONVENTION_MIN_SCORE = 0.2
"""Below this curl score the convention is reported as 'unknown'."""

TILE_RATIO_MAX = 3.0
"""A seam jump more than this many times the typical interior jump means 'does not tile'."""


BLOCK_ROWS = 256
"""Rows processed at a time, so a 4096^2 map needs a few row blocks of scratch, not image-sized copies."""


def _blocks(n: int):
    for r0 in range(0, n, BLOCK_ROWS):
        yield r0, min(n, r0 + BLOCK_ROWS)


def _rows_wrapped(x: np.ndarray, r0: int, r1: int, halo: int) -> np.ndarray:
    """Rows r0 - halo .. r1 + halo - 1 of x, wrapping around, as float32."""
    idx = np.arange(r0 - halo, r1 + halo) % x.shape[0]
    return np.asarray(x[idx], dtype=np.float32)


def describe_pixels(pixels: np.ndarray) -> dict:
    """Per-channel min / max / mean and NaN / inf counts of (H, W, C) pixels (NaN-tolerant)."""
    px = np.asarray(pixels)
    chans = []
    nan = inf = 0
    for c in range(px.shape[2]):
        ch = px[..., c]
        nan += int(np.count_nonzero(np.isnan(ch)))
        inf += int(np.count_nonzero(np.isinf(ch)))
        finite = np.isfinite(ch)
        has = bool(finite.any())
        all_finite = bool(finite.all())
        vals = ch if all_finite else ch[finite]
        chans.append({"min": float(vals.min()) if has else None,
                      "max": float(vals.max()) if has else None,
                      "mean": float(vals.mean(dtype=np.float64)) if has else None})
    return {"nan": nan, "inf": inf, "channel_stats": chans}


def unit_tolerance(bits: int, is_float: bool) -> float:
    """Largest length error |n| - 1 that quantisation of a unit normal to ``bits`` explains."""
    if is_float:
        return 1e-3
    return max(2e-3, 1.5 * np.sqrt(3.0) / ((1 << bits) - 1))


def looks_like_normal_map(pixels: np.ndarray) -> bool:
    """True if (H, W, >=3) pixels decode to mostly near-unit vectors facing +Z (judged on <= ~1M texels)."""
    px = np.asarray(pixels)
    if px.ndim != 3 or px.shape[2] < 3:
        return False
    step = max(1, int(np.sqrt(px.shape[0] * px.shape[1] / 1e6)))
    n = np.asarray(px[::step, ::step, :3], dtype=np.float32) * 2.0 - 1.0
    if not np.all(np.isfinite(n)):
        return False
    length = vector_lengths(n)
    return bool(np.median(np.abs(length - 1.0)) < 0.05 and np.mean(n[..., 2] > 0) > 0.9)


def non_unit_share(rgb: np.ndarray, *, tolerance: float) -> float:
    """Share of texels whose decoded vector rgb*2-1 has | |n| - 1 | > tolerance."""
    bad = 0
    for r0, r1 in _blocks(rgb.shape[0]):
        n = np.asarray(rgb[r0:r1, :, :3], dtype=np.float32) * 2.0 - 1.0
        bad += int(np.count_nonzero(np.abs(vector_lengths(n) - 1.0) > tolerance))
    return bad / float(rgb.shape[0] * rgb.shape[1])


def _slopes(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    nz = np.maximum(normals[..., 2], np.float32(1e-3))
    return -normals[..., 0] / nz, -normals[..., 1] / nz


def curl_energies(normals: np.ndarray) -> tuple[float, float]:
    """Mean squared curl of the slope field read as OpenGL and as DirectX: (E_opengl, E_directx).

    normals : (H, W, 3) decoded as OpenGL (green up). Central differences with wrap,
    d/dy = -d/drow (v up). Per-texel units; only the ratio matters. Slopes p = -n_x/n_z,
    q = -n_y/n_z (n_z clamped to >= 1e-3). Processed in row blocks (float32, sums in float64).
    """
    e_gl = e_dx = 0.0
    for r0, r1 in _blocks(normals.shape[0]):
        p, q = _slopes(_rows_wrapped(normals, r0, r1, 1))
        dp_dy = (p[:-2] - p[2:]) * np.float32(0.5)  # row i-1 is up the image
        qi = q[1:-1]
        dq_dx = (np.roll(qi, -1, axis=1) - np.roll(qi, 1, axis=1)) * np.float32(0.5)
        e_gl += float(np.sum(np.square(dp_dy - dq_dx), dtype=np.float64))
        e_dx += float(np.sum(np.square(dp_dy + dq_dx), dtype=np.float64))
    count = float(normals.shape[0] * normals.shape[1])
    return e_gl / count, e_dx / count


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

    Jumps are summed over channels; ratio = mean seam jump (last column -> first,
    last row -> first) / mean jump between interior neighbours. Returns
    {"tiles": bool, "ratio_u": float, "ratio_v": float}; an axis shorter than
    3 texels counts as tiling (ratio 0).
    """
    x = np.asarray(values)
    if x.ndim == 2:
        x = x[..., None]
    rows, cols = x.shape[:2]
    ju = jv = 0.0
    for r0, r1 in _blocks(rows):
        blk = np.asarray(x[r0:min(rows, r1 + 1)], dtype=np.float32)  # one extra row for the v jumps
        ju += float(np.sum(np.abs(np.diff(blk[: r1 - r0], axis=1)), dtype=np.float64))
        jv += float(np.sum(np.abs(np.diff(blk, axis=0)), dtype=np.float64))

    def ratio(n: int, jumps: float, pairs: int, first, last) -> float:
        if n < 3:
            return 0.0
        seam = float(np.mean(np.abs(np.asarray(first, np.float64) - np.asarray(last, np.float64)).sum(axis=-1)))
        return seam / max(jumps / pairs, 1e-6)

    ru = ratio(cols, ju, rows * (cols - 1), x[:, 0], x[:, -1])
    rv = ratio(rows, jv, (rows - 1) * cols, x[0], x[-1])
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
    normals = np.empty(rgb.shape[:2] + (3,), dtype=np.float32)
    for r0, r1 in _blocks(rgb.shape[0]):
        normals[r0:r1] = decode_normals(rgb[r0:r1], convention=convention)
    return {"non_unit_share": non_unit_share(rgb, tolerance=tol), "unit_tolerance": round(tol, 5),
            "convention_guess": guess_convention(normals), "tiling": tiling(normals)}


def compare_with_height(rgb: np.ndarray, height: np.ndarray, *, depth: float, convention: str = "opengl",
                        kernel: str | None = None, edges: str = "wrap", invert: bool = False) -> dict:
    """Angle between a normal map and the normal a height implies at ``depth``.

    rgb : (H, W, >=3) encoded normal map; height : (H, W) in [0, 1], read as depth
    (white = deep, h -> 1 - h) with ``invert``, as ``bumptool normal --invert`` reads it.
    Returns {"mean_deg", "p95_deg", "max_deg"}. ValueError if the shapes differ.
    """
    from bumptool.heightfield import DEFAULT_KERNEL, height_to_normal

    if rgb.shape[:2] != height.shape:
        raise ValueError(f"sizes differ: normal {rgb.shape[1]}x{rgb.shape[0]}, "
                         f"height {height.shape[1]}x{height.shape[0]}")
    if invert:
        height = 1.0 - np.asarray(height, dtype=np.float32)
    implied = height_to_normal(height, depth=depth, kernel=kernel or DEFAULT_KERNEL, edges=edges)
    ang = np.empty(height.shape, dtype=np.float32)
    for r0, r1 in _blocks(height.shape[0]):
        ang[r0:r1] = angle_degrees(decode_normals(rgb[r0:r1], convention=convention), implied[r0:r1])
    finite = ang[np.isfinite(ang)]  # NaN texels (float maps) are left out, not allowed to poison the stats
    if finite.size == 0:
        return {"mean_deg": None, "p95_deg": None, "max_deg": None}
    return {"mean_deg": round(float(finite.mean(dtype=np.float64)), 4),
            "p95_deg": round(float(np.percentile(finite, 95)), 4), "max_deg": round(float(finite.max()), 4)}


def recorded_invert(metadata: dict) -> bool:
    """True if a map's metadata (``bumptool:invert``, written by normal and pack) says its height was read as
    depth (white = deep)."""
    return str(metadata.get("invert", "")).strip().lower() == "true"


def inspect_file(path: str, *, height: str | None = None, depth: float | None = None,
                 convention: str | None = None, force_normal: bool = False, invert: bool | None = None) -> dict:
    """Everything ``bumptool inspect`` reports about the image at ``path``, as a JSON-safe dict.

    Always: size [W, H], channels (names), bits, float, format, metadata
    (bumptool:* keys), nan, inf, channel_stats (min / max / mean per channel,
    NaN-tolerant), normal_map (bool). For a normal map (3+ channels and either
    bumptool metadata saying so, ``force_normal``, or mostly unit vectors facing
    +Z) without NaN: non_unit_share, unit_tolerance, convention_guess, tiling;
    otherwise tiling of the raw values. With ``height``: compare = {height, depth,
    convention, invert, kernel, edges, mean_deg, p95_deg, max_deg}, depth, convention, invert (``bumptool:invert``),
    kernel and edges defaulting to the map's metadata, then to 0.05 / opengl / false / the default kernel / wrap.
    BumptoolError naming the file for unreadable files or mismatched sizes.
    """
    from bumptool.errors import BumptoolError
    from bumptool.images import read_height, read_image
    from bumptool.names import DEFAULT_KERNEL, EDGE_MODES, KERNELS

    image = read_image(path, allow_nonfinite=True)
    res = {"size": [image.width, image.height], "channels": list(image.channel_names),
           "bits": image.bits, "float": image.is_float, "format": image.format,
           "metadata": image.metadata, **describe_pixels(image.pixels)}
    is_normal = image.nchannels >= 3 and (force_normal or image.metadata.get("kind") in ("normal", "packed")
                                          or looks_like_normal_map(image.pixels))
    res["normal_map"] = bool(is_normal)
    if not is_normal:  # no tiling verdict from NaN/inf data (it would be NaN, which JSON cannot hold)
        res["tiling"] = tiling(image.pixels) if res["nan"] == 0 and res["inf"] == 0 else None
    elif res["nan"] == 0 and res["inf"] == 0:
        res.update(normal_map_report(image.pixels[..., :3], bits=image.bits, is_float=image.is_float))
    if height is not None:
        if not is_normal:
            raise BumptoolError("--height compares a normal map with a height, but this is not a normal map "
                                "(pass --normal to force)", path)
        h, _ = read_height(height)
        from bumptool.packing import relief_settings

        rel = relief_settings(image.metadata, path, depth=depth, convention=convention,
                              keys=("depth", "convention"))  # a bad bumptool:* value is named, never replaced
        depth, conv = rel["depth"], rel["convention"]
        kernel = image.metadata.get("kernel")
        kernel = kernel if kernel in KERNELS else DEFAULT_KERNEL
        edges = image.metadata.get("edges")
        edges = edges if edges in EDGE_MODES else "wrap"
        inv = recorded_invert(image.metadata) if invert is None else bool(invert)
        try:
            cmp = compare_with_height(image.pixels[..., :3], h, depth=depth, convention=conv,
                                      kernel=kernel, edges=edges, invert=inv)
        except ValueError as e:
            raise BumptoolError(f"{e} ({height})", path) from None
        res["compare"] = {"height": height, "depth": depth, "convention": conv, "invert": inv, "kernel": kernel,
                          "edges": edges, **cmp}
    return res


NON_UNIT_WARN_SHARE = 0.05
"""A normal map given to a command with more than this share of non-unit texels gets a warning."""


def normal_map_warnings(pixels: np.ndarray, path: str, *, bits: int, is_float: bool,
                        read_as: str = "opengl") -> list[str]:
    """``inspect``'s normal-map checks on a map a command was given, as one warning line each.

    pixels : (H, W, C) encoded values in [0, 1] read from ``path``; ``read_as`` is the
    convention the command will read it as. Lines, at most one of each: the map does not
    look like a normal map (then nothing else is said); more than :data:`NON_UNIT_WARN_SHARE`
    of its texels are not unit length; its curl says it is the other convention. NaN/inf
    maps and maps of fewer than 3 channels give no line (the readers refuse those).
    """
    px = np.asarray(pixels)
    if px.ndim != 3 or px.shape[2] < 3 or not np.all(np.isfinite(px[..., :3])):
        return []
    if not looks_like_normal_map(px):
        return [f"{path}: does not look like a normal map (its texels do not decode to unit vectors facing +Z); "
                "check that it is the right file (`bumptool inspect` says what it holds)"]
    rep = normal_map_report(px[..., :3], bits=bits, is_float=is_float)
    out = []
    share = rep["non_unit_share"]
    if share > NON_UNIT_WARN_SHARE:
        out.append(f"{path}: {100 * share:.1f}% of its texels are not unit length (over "
                   f"{100 * NON_UNIT_WARN_SHARE:g}%): not normalised, or compressed; shading will be off by the "
                   "length error")
    guess = rep["convention_guess"]
    if guess["convention"] not in ("unknown", read_as):
        names = {"opengl": "OpenGL (+Y up)", "directx": "DirectX (+Y down)"}
        out.append(f"{path}: looks like a {names[guess['convention']]} normal map (curl score {guess['score']:.2f}) "
                   f"but is read as {names[read_as]}; if it is, flip its green channel or give its convention")
    return out


def height_tiling_warning(height: np.ndarray, path: str, *, edges: str) -> str | None:
    """The warning for a (H, W) height that does not tile under ``edges='wrap'`` (a seam band), or None."""
    if edges != "wrap":
        return None
    h = np.asarray(height)
    if not np.all(np.isfinite(h)):
        return None
    t = tiling(h)
    if t["tiles"]:
        return None
    return (f"{path}: the height does not tile (border jump {max(t['ratio_u'], t['ratio_v']):.1f} times the "
            "interior's) but --edges wrap joins opposite borders: expect a seam band; use --edges clamp or mirror")


def uv_outside_warning(uvs: np.ndarray, where: str) -> str | None:
    """The warning for (N, 2) UVs of which some lie outside [0, 1] (a texture then repeats or tiles), or None.

    NaN UVs are not counted (the mesh readers refuse them).
    """
    uv = np.asarray(uvs, dtype=np.float64)
    if uv.size == 0:
        return None
    outside = np.any((uv < 0.0) | (uv > 1.0), axis=-1)
    n = int(np.count_nonzero(outside))
    if n == 0:
        return None
    lo, hi = np.nanmin(uv, axis=0), np.nanmax(uv, axis=0)
    return (f"{where}: {n} of {len(uv)} UVs lie outside [0, 1] (u {lo[0]:.3g}..{hi[0]:.3g}, "
            f"v {lo[1]:.3g}..{hi[1]:.3g}): the texture repeats there (REPEAT wrapping)")
