"""The compiled per-pixel kernel: technique -> UV -> lit colour, over a G-buffer.

The scene (:mod:`bumptool.preview.scene`) produces a G-buffer: for each pixel
the fragment's UV ``t`` (v up), the unit tangent-space vectors to the eye and
to the light, and a coverage mask. One ``numba`` kernel over a range of rows
runs any technique on it; the technique is an integer so there is one
compiled signature for all of them (cached on disk). Rows are dealt to
Python threads in bands (:func:`bumptool.row_bands.run_bands`; the kernel
releases the GIL) rather than ``prange``: on an empty numba cache the
``parallel=True`` kernel took 272 s to compile and this one 79 s (the same
loaded 2-core machine, one after the other; ``warm_up()`` in a fresh
``NUMBA_CACHE_DIR``), for the same pixels.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from bumptool.names import CONE_TECHNIQUES
from bumptool.preview import techniques as tq
from bumptool.preview.defaults import CONE_MIN_TEXELS, CONE_SEARCH_TEXELS, CONE_SEARCHES, CONE_STEPS, SEED_LAYERS
from bumptool.preview.reference import reference_hit
from bumptool.preview.sampler import sample, sample3
from bumptool.preview.shading import emboss_factor, light_factor, normalize3
from bumptool.row_bands import run_bands


@dataclass
class GBuffer:
    """Per-pixel inputs of the technique kernel, for an (H, W) image.

    uv : (H, W, 2) float64, the fragment's UV (v up) on the undisplaced surface.
    view : (H, W, 3) float64, unit vector to the eye in tangent space (T, B, N).
    light : (H, W, 3) float64, unit vector to the light in tangent space.
    mask : (H, W) bool, True where the surface covers the pixel.
    """

    uv: np.ndarray
    view: np.ndarray
    light: np.ndarray
    mask: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.mask.shape


@dataclass
class Textures:
    """The textures every technique reads, all sampled by the same sampler.

    depth : (H, W) float32, D in [0, 1] (0 = top, 1 = deepest).
    normals : (Hn, Wn, 3) float32 unit tangent-space normals, OpenGL (+Y = up).
    diffuse : (Hd, Wd, 3) float32 colour in [0, 1].
    scale : the relief depth S in UV units (fraction of the depth texture's width).
    cones : technique ('cone', 'relaxed-cone') -> (H, W) float32 cone ratios at ``scale``
        (:mod:`bumptool.preview.cones` fills the missing ones).
    """

    depth: np.ndarray
    normals: np.ndarray
    diffuse: np.ndarray
    scale: float
    cones: dict = field(default_factory=dict)


@njit(cache=True, nogil=True, fastmath=False)
def _kernel(tech, depth, normals, diffuse, cone, uv0, view, light, mask, scale,
            layer_mode, lo, hi, target, shading, cone_steps, cone_searches, cone_min_texels, cone_search_texels,
            out_rgba, out_uv, out_fetch, i0, i1):
    h, w = mask.shape
    dh, dw = depth.shape
    aspect = dw / dh
    for i in range(i0, i1):
        for j in range(w):
            if not mask[i, j]:
                out_uv[i, j, 0] = np.nan
                out_uv[i, j, 1] = np.nan
                continue
            tu = uv0[i, j, 0]
            tv = uv0[i, j, 1]
            vx = view[i, j, 0]
            vy = view[i, j, 1]
            vz = max(view[i, j, 2], tq.MIN_VZ)
            lx = light[i, j, 0]
            ly = light[i, j, 1]
            lz = light[i, j, 2]
            u = tu
            v = tv
            fetches = 0
            nx, ny, nz = 0.0, 0.0, 1.0
            use_map = True
            ou, ov = tq.offset_per_depth(vx, vy, vz, scale, aspect)
            n_layers = tq.layer_count(layer_mode, lo, hi, vx, vy, vz, scale, dw, target)
            if tech == tq.T_FLAT:
                use_map = False
            elif tech == tq.T_BUMP:
                use_map = False
                du = 1.0 / dw
                dv = 1.0 / dh
                gx = (sample(depth, tu + du, tv) - sample(depth, tu - du, tv)) * dw * 0.5
                gy = (sample(depth, tu, tv + dv) - sample(depth, tu, tv - dv)) * dw * 0.5
                fetches += 4
                nx, ny, nz = normalize3(scale * gx, scale * gy, 1.0)
            elif tech == tq.T_EMBOSS:
                use_map = False
            elif tech == tq.T_PARALLAX:
                u, v, f = tq.parallax_uv(depth, tu, tv, ou, ov)
                fetches += f
            elif tech == tq.T_OFFSET_LIMITED:
                u, v, f = tq.parallax_uv(depth, tu, tv, scale * vx, scale * vy * aspect)
                fetches += f
            elif tech == tq.T_STEEP:
                u, v, _, _, f = tq.steep_search(depth, tu, tv, ou, ov, n_layers)
                fetches += f
            elif tech == tq.T_RELIEF:
                u, v, f = tq.relief_uv(depth, tu, tv, ou, ov, n_layers, tq.RELIEF_SEARCHES)
                fetches += f
            elif tech == tq.T_POM:
                u, v, f = tq.pom_uv(depth, tu, tv, ou, ov, n_layers)
                fetches += f
            elif tech == tq.T_ZINK:
                u, v, f = tq.zink_uv(depth, tu, tv, vx, vy, vz, scale, aspect, n_layers)
                fetches += f
            elif tech == tq.T_CONE or tech == tq.T_RELAXED_CONE:
                texels_per_k = math.sqrt((ou * dw) ** 2 + (ov * dh) ** 2)
                tr = texels_per_k / (scale * dw)
                min_k = cone_min_texels / texels_per_k if texels_per_k > 0.0 else 1.0
                searches = 24 if layer_mode == tq.M_AUTO else cone_searches
                stop = target if layer_mode == tq.M_AUTO else cone_search_texels
                u, v, f = tq.cone_march(depth, cone, tu, tv, ou, ov, tr, cone_steps, searches, min_k, stop,
                                        texels_per_k)
                fetches += f
            elif tech == tq.T_REFERENCE:
                u, v, _, f = reference_hit(depth, tu, tv, -scale * dw * vx / vz, scale * dw * vy / vz)
                fetches += f
            dr, dg, db = sample3(diffuse, u, v)
            fetches += 1
            if tech == tq.T_EMBOSS:
                m = sample(depth, tu + scale * lx, tv + scale * ly * aspect) - sample(depth, tu, tv)
                fetches += 2
                k = emboss_factor(lz, m)
                spec = 0.0
            else:
                if use_map:
                    mx, my, mz = sample3(normals, u, v)
                    nx, ny, nz = normalize3(mx, my, mz)
                    fetches += 1
                k, spec = light_factor(shading, nx, ny, nz, lx, ly, lz, view[i, j, 0], view[i, j, 1], view[i, j, 2])
            out_rgba[i, j, 0] = min(max(dr * k + spec, 0.0), 1.0)
            out_rgba[i, j, 1] = min(max(dg * k + spec, 0.0), 1.0)
            out_rgba[i, j, 2] = min(max(db * k + spec, 0.0), 1.0)
            out_rgba[i, j, 3] = 1.0
            out_uv[i, j, 0] = u
            out_uv[i, j, 1] = v
            out_fetch[i, j] = fetches


_NO_CONE = np.zeros((1, 1), np.float32)


@dataclass
class Rendered:
    """One technique's image and what it measured.

    rgba : (H, W, 4) float32 in [0, 1], alpha 0 where the surface is absent.
    uv : (H, W, 2) float64, the UV each pixel was shaded with (NaN outside).
    fetches : (H, W) int32 texture lookups per pixel (bilinear lookups; a
        reference cell, 4 texels, counts as one).
    seconds : wall time of the kernel.
    """

    rgba: np.ndarray
    uv: np.ndarray
    fetches: np.ndarray
    seconds: float


def layer_rule(technique: str, layers: str | tuple[int, int]) -> tuple[int, float, float]:
    """(mode, lo, hi) for the kernel from ``layers`` = 'seed', 'auto' or (MIN, MAX)."""
    if layers == "seed":
        lo, hi = SEED_LAYERS.get(technique, (1, 1))
        return tq.M_SEED, float(lo), float(hi)
    if layers == "auto":
        return tq.M_AUTO, 1.0, float(tq.MAX_LAYERS)
    lo, hi = layers
    return tq.M_RANGE, float(lo), float(hi)


def render_technique(technique: str, gbuf: GBuffer, tex: Textures, *, layers="seed",
                     target_texels: float = tq.DEFAULT_TARGET_TEXELS, shading: str = "seed",
                     cone_steps: int = CONE_STEPS, cone_searches: int = CONE_SEARCHES,
                     cone_min_texels: float = CONE_MIN_TEXELS,
                     cone_search_texels: float = CONE_SEARCH_TEXELS) -> Rendered:
    """Run ``technique`` over every covered pixel of ``gbuf``.

    layers : 'seed' (the seed's per-technique rules), 'auto' (from the texels
        the ray crosses, for ``target_texels``), or a (MIN, MAX) pair used in
        the seed's ``mix(MAX, MIN, |v.z|)``. For the cone techniques, 'auto' runs the binary search
        until the bracket is under ``target_texels`` (at most 24 halvings).
    cone_steps, cone_searches, cone_min_texels, cone_search_texels : the cone techniques' iteration cap,
        most binary-search steps, shortest step (texels along the ray) and the bracket length (texels) at
        which the search stops early (0: always ``cone_searches``). A cone technique reads
        ``tex.cones[technique]``, baked there first if missing.
    Returns a :class:`Rendered`. Deterministic: each pixel is computed
    independently, so the thread count never changes a value.
    """
    from bumptool.names import SHADINGS

    tech = tq.TECHNIQUE_ID[technique]
    mode, lo, hi = layer_rule(technique, layers)
    h, w = gbuf.shape
    rgba = np.zeros((h, w, 4), np.float32)
    uv = np.empty((h, w, 2), np.float64)
    fetch = np.zeros((h, w), np.int32)
    cone = _NO_CONE
    if technique in CONE_TECHNIQUES:
        if technique not in tex.cones:
            from bumptool.preview.cones import ensure_cones

            ensure_cones(tex, [technique])
        cone = tex.cones[technique]
    t0 = time.perf_counter()
    args = (tech, np.ascontiguousarray(tex.depth, np.float32), np.ascontiguousarray(tex.normals, np.float32),
            np.ascontiguousarray(tex.diffuse, np.float32), np.ascontiguousarray(cone, np.float32), gbuf.uv,
            gbuf.view, gbuf.light, gbuf.mask, float(tex.scale), mode, lo, hi, float(target_texels),
            SHADINGS.index(shading), int(cone_steps), int(cone_searches), float(cone_min_texels),
            float(cone_search_texels), rgba, uv, fetch)
    run_bands(_kernel, args, h, chunk=4)
    return Rendered(rgba, uv, fetch, time.perf_counter() - t0)


def warm_up() -> float:
    """Compile (or load from the cache) the kernel on a 1-pixel input; returns seconds."""
    t0 = time.perf_counter()
    g = GBuffer(np.full((1, 1, 2), 0.5), np.array([[[0.0, 0.0, 1.0]]]), np.array([[[0.0, 0.0, 1.0]]]),
                np.ones((1, 1), bool))
    t = Textures(np.zeros((2, 2), np.float32), np.zeros((2, 2, 3), np.float32), np.zeros((2, 2, 3), np.float32), 0.05)
    render_technique("flat", g, t)
    return time.perf_counter() - t0


def trace_rays(technique: str, depth: np.ndarray, uv: np.ndarray, view: np.ndarray, *, scale: float,
               light: np.ndarray | None = None, normals: np.ndarray | None = None,
               diffuse: np.ndarray | None = None, cones: dict | None = None, **render) -> Rendered:
    """Run ``technique`` on N arbitrary rays (no scene): for tests and the bench.

    uv : (N, 2) entry UVs; view : (N, 3) unit tangent-space vectors to the eye;
    light : (N, 3) unit vectors to the light (default +Z). normals default to
    +Z everywhere and diffuse to white. cones: as :attr:`Textures.cones`. ``render``: the keywords of
    :func:`render_technique` (layers, target_texels, shading, cone_steps, cone_searches, cone_min_texels,
    cone_search_texels),
    with its defaults. Returns a :class:`Rendered` of shape (1, N).
    """
    uv = np.ascontiguousarray(np.asarray(uv, np.float64).reshape(1, -1, 2))
    view = np.ascontiguousarray(np.asarray(view, np.float64).reshape(1, -1, 3))
    if light is None:
        light = np.zeros_like(view)
        light[..., 2] = 1.0
    light = np.ascontiguousarray(np.asarray(light, np.float64).reshape(1, -1, 3))
    if normals is None:
        normals = np.zeros((1, 1, 3), np.float32)
        normals[..., 2] = 1.0
    if diffuse is None:
        diffuse = np.ones((1, 1, 3), np.float32)
    gbuf = GBuffer(uv, view, light, np.ones(uv.shape[:2], bool))
    return render_technique(technique, gbuf, Textures(depth, normals, diffuse, scale, dict(cones or {})), **render)
