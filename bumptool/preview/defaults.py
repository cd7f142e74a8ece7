"""Defaults of the preview, importable without numba (the CLI's --help reads them).

The technique, layer-mode and shading names are in :mod:`bumptool.names`.
"""

from __future__ import annotations

from bumptool.names import MAX_DEPTH  # noqa: F401 - re-exported (the range of every depth option)

SEED_LAYERS = {"steep": (5, 15), "relief": (10, 15), "pom": (10, 15), "pom-zink": (10, 15)}
"""(min, max) layer counts of the seed's shaders (one per :data:`bumptool.names.LAYERED_TECHNIQUES`),
used by ``layers='seed'``."""
MAX_LAYERS = 4096
"""Upper bound on any layer count (the iteration cap of every layer loop)."""
DEFAULT_TARGET_TEXELS = 0.5
"""Largest layer step, in texels, that ``layers='auto'`` allows."""
CONE_STEPS = 256
"""Iteration cap of the cone techniques' stepping loop (both); see docs/cone.md for the bench figures."""
CONE_SEARCHES = 8
"""Most binary-search steps of the cone techniques after the step that crossed the surface; they stop once
the bracket is under :data:`CONE_SEARCH_TEXELS` (``layers='auto'``: under ``target_texels``, at most 24)."""
CONE_SEARCH_TEXELS = 0.25
"""Bracket length, in texels (horizontal, as the error is measured), under which the cone techniques' binary
search stops. Measured (bench ``cone``, 512² texture, 256² image; relaxed-cone fetches a pixel, p99 in
texels): against 8 fixed halvings, bricks 18.6 -> 11.5 at 70° (p99 0.000 -> 0.013) and 22.2 -> 15.1 at 80°
(p99 0.033), pillars 41.3 -> 34.0 at 70° (p99 0.058) and 56.9 -> 49.8 at 80° (p99 0.076); the shares over a
texel do not change. 0.125 costs one fetch more (p99 <= 0.03), 0.5 one less (p99 up to 0.16)."""

CONE_MIN_TEXELS = 0.25
"""Shortest cone step, in texels along the ray (see :func:`bumptool.preview.techniques.cone_march`)."""

DEFAULT_SIZE = 512
DEFAULT_FOV = 45.0
DEFAULT_TILT = 50.0
DEFAULT_DISTANCE = 3.0
DEFAULT_LIGHT = (0.5, 2.0, -1.0)
DEFAULT_TILE = 384
"""Contact-sheet tile size in pixels (the longer side of each image); ``preview --tile``."""
MAX_TILE = 4096

MAX_SIZE = 8192
"""Largest preview side in pixels: the per-pixel G-buffer costs about 64 bytes a pixel (4.3 GB at 8192²)."""
