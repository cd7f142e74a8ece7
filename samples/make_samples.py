"""Regenerate samples/textures/: small, deterministic, tileable procedural textures.

    python samples/make_samples.py [OUT_DIR]     (default: samples/textures)

bricks_height.png  512x512 16-bit gray  running-bond bricks, bevelled, mortar low
bricks_color.png   512x512 8-bit RGB    per-brick colour, grey mortar
rivets_height.png  256x256 8-bit gray   rivet domes on a plate with panel seams (8-bit on purpose:
                                        `bumptool normal` warns about banding at the default depth)
sine_height.png    256x256 16-bit gray  a sum of three periodic sines (analytic normal known)
metal_normal.png   256x256 8-bit RGB    an existing OpenGL normal map (hammered metal, depth 0.02)
paint_color.png    256x256 8-bit RGB    smooth paint colour

Every texture tiles (periodic in u and v). Same script, same bytes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from bumptool.conventions import encode_normals
from bumptool.heightfield import height_to_normal
from bumptool.images import write_image

SEED = 20260101


def _smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """u (columns) and v (rows, v up) at texel centres, (n, n) each."""
    c = (np.arange(n) + 0.5) / n
    return np.meshgrid(c, 1.0 - c)


def _periodic_noise(n: int, rng: np.random.Generator, *, terms: int, max_freq: int) -> np.ndarray:
    """Smooth periodic noise in about [-1, 1]: a sum of random integer-frequency sines."""
    u, v = _grid(n)
    out = np.zeros((n, n))
    for _ in range(terms):
        fu, fv = rng.integers(-max_freq, max_freq + 1, size=2)
        amp = 1.0 / max(1.0, np.hypot(fu, fv))
        out += amp * np.sin(2 * np.pi * (fu * u + fv * v) + rng.uniform(0, 2 * np.pi))
    return out / np.abs(out).max()


def bricks(n: int = 512, rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(height (n, n) in [0, 1], colour (n, n, 3) in [0, 1]) of 4 x 8 running-bond bricks."""
    rng = rng or np.random.default_rng(SEED)
    bw, bh = n // 4, n // 8
    rows, cols = np.mgrid[0:n, 0:n] + 0.5
    course = (rows // bh).astype(int)
    shifted = (cols + (course % 2) * (bw / 2)) % n
    brick = (shifted // bw).astype(int)
    du = np.minimum(shifted % bw, bw - shifted % bw)
    dv = np.minimum(rows % bh, bh - rows % bh)
    dist = np.minimum(du, dv)  # texels to the nearest joint centre line
    mortar, bevel = 3.0, 5.0
    profile = _smoothstep(mortar, mortar + bevel, dist)
    ids = course * 8 + brick
    level = rng.uniform(0.72, 0.9, size=8 * 8)[ids]
    tilt_u = rng.uniform(-0.03, 0.03, size=64)[ids] * ((shifted % bw) / bw - 0.5)
    grain = 0.02 * _periodic_noise(n, rng, terms=24, max_freq=24)
    height = 0.12 + profile * (level + tilt_u - 0.12) + grain * profile
    base = rng.uniform([0.45, 0.16, 0.10], [0.70, 0.30, 0.18], size=(64, 3))[ids]
    mortar_rgb = np.array([0.55, 0.53, 0.50])
    color = mortar_rgb + profile[..., None] * (base - mortar_rgb)
    color *= 1.0 + 0.15 * _periodic_noise(n, rng, terms=16, max_freq=32)[..., None]
    return np.clip(height, 0, 1), np.clip(color, 0, 1)


def rivets(n: int = 256) -> np.ndarray:
    """(n, n) height: a plate at 0.35 with 4 x 4 rivet domes and a seam every half tile."""
    rows, cols = np.mgrid[0:n, 0:n] + 0.5
    pitch = n / 4
    dy = (rows % pitch) - pitch / 2
    dx = (cols % pitch) - pitch / 2
    r = np.hypot(dx, dy) / (pitch * 0.18)
    dome = np.sqrt(np.clip(1.0 - r * r, 0.0, 1.0))
    def groove(x: np.ndarray) -> np.ndarray:  # 1 on the seam lines at n/4 and 3n/4, 0 away from them
        t = (x + n / 4) % (n / 2)
        return 1.0 - _smoothstep(0.0, 2.5, np.minimum(t, n / 2 - t))

    seams = np.maximum(groove(rows), groove(cols))
    return np.clip(0.35 + 0.55 * dome - 0.2 * seams, 0.0, 1.0)


def sine_field(n: int = 256) -> np.ndarray:
    """(n, n) height 0.5 + 0.2 sin 2pi(2u + v) + 0.15 cos 2pi(3v - u) + 0.1 sin 2pi(4u)."""
    u, v = _grid(n)
    return (0.5 + 0.2 * np.sin(2 * np.pi * (2 * u + v)) + 0.15 * np.cos(2 * np.pi * (3 * v - u))
            + 0.1 * np.sin(2 * np.pi * 4 * u))


def hammered_metal(n: int = 256, rng: np.random.Generator | None = None) -> np.ndarray:
    """(n, n) height of periodic round dents plus fine brushing, in [0, 1]."""
    rng = rng or np.random.default_rng(SEED + 1)
    rows, cols = np.mgrid[0:n, 0:n] + 0.5
    h = np.zeros((n, n))
    for cy, cx, rad in zip(rng.uniform(0, n, 60), rng.uniform(0, n, 60), rng.uniform(6, 16, 60), strict=True):
        dy = (rows - cy + n / 2) % n - n / 2
        dx = (cols - cx + n / 2) % n - n / 2
        h -= np.exp(-(dx * dx + dy * dy) / (2 * rad * rad))
    u, v = _grid(n)
    brush = sum(np.sin(2 * np.pi * (k * v + rng.uniform())) / k for k in range(20, 60, 7))
    h = h + 0.03 * brush
    return (h - h.min()) / (h.max() - h.min())


def paint(n: int = 256, rng: np.random.Generator | None = None) -> np.ndarray:
    """(n, n, 3) smooth colour in [0, 1]."""
    rng = rng or np.random.default_rng(SEED + 2)
    chans = [0.5 + 0.35 * _periodic_noise(n, rng, terms=10, max_freq=4) for _ in range(3)]
    return np.clip(np.stack(chans, axis=-1) * [1.0, 0.8, 0.6] + [0.0, 0.1, 0.2], 0, 1)


def main(argv: list[str]) -> int:
    """Write every sample into argv[0] (default samples/textures) and list the sizes."""
    out = Path(argv[0]) if argv else Path(__file__).resolve().parent / "textures"
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(SEED)
    bh, bc = bricks(512, rng)
    write_image(out / "bricks_height.png", bh, bits=16)
    write_image(out / "bricks_color.png", bc, bits=8, colorspace="srgb")
    write_image(out / "rivets_height.png", rivets(256), bits=8)
    write_image(out / "sine_height.png", sine_field(256), bits=16)
    metal = height_to_normal(hammered_metal(256), depth=0.02)
    write_image(out / "metal_normal.png", encode_normals(metal), bits=8,
                metadata={"kind": "normal", "depth": "0.02", "convention": "opengl"})
    write_image(out / "paint_color.png", paint(256), bits=8, colorspace="srgb")
    for p in sorted(out.glob("*.png")):
        print(f"{p}  {p.stat().st_size / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
