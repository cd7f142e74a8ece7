"""The cone maps of the preview's cone techniques: read from ``--cone`` or baked on the fly.

A map baked here is the one ``bumptool cone`` writes by default (8-bit, sqrt codes rounded down, at the
preview's depth S and wrap edges, as the preview samples), so a preview with and without ``--cone``
measures the same thing.
"""

from __future__ import annotations

import math
import time

import numpy as np

from bumptool.errors import BumptoolError
from bumptool.names import CONE_TECHNIQUE_MODE as TECHNIQUE_MODE


def bake_preview_cone(depth: np.ndarray, scale: float, mode: str) -> np.ndarray:
    """(H, W) float32 ratios of ``bumptool cone --<mode> --bits 8`` for depth D (0 = top) at depth S."""
    from bumptool.cone import cone_map, decode_cone, encode_cone

    ratio = cone_map(depth, depth=scale, relaxed=mode == "relaxed", is_depth=True)
    exact = decode_cone(encode_cone(ratio, bits=8), bits=8)
    r32 = exact.astype(np.float32)
    return np.where(r32 > exact, np.nextafter(r32, np.float32(0)), r32)


def ensure_cones(tex, names, cone_path=None) -> dict:
    """Fill ``tex.cones`` for the cone techniques among ``names``; returns {technique: {"source", "mode",
    "seconds"}}. ``cone_path`` (a ``bumptool cone`` file) serves the technique of its recorded mode; it
    must be the depth texture's size and record the preview's depth S. BumptoolError naming it otherwise.
    """
    info: dict = {}
    given = None
    if cone_path is not None:
        from bumptool.cone_files import read_cone_map

        ratio, meta = read_cone_map(cone_path)
        if ratio.shape != tex.depth.shape:
            raise BumptoolError(f"cone map is {ratio.shape[1]}x{ratio.shape[0]}, the depth is "
                                f"{tex.depth.shape[1]}x{tex.depth.shape[0]}", cone_path)
        if not math.isclose(meta["depth"], tex.scale, rel_tol=1e-6):
            raise BumptoolError(f"cone map was baked at depth {meta['depth']:g}, the preview uses "
                                f"{tex.scale:g} (a cone map holds only at its depth; bake it again)", cone_path)
        given = meta["mode"]
        tech = next(t for t, m in TECHNIQUE_MODE.items() if m == given)
        tex.cones[tech] = ratio
        info[tech] = {"source": str(cone_path), "mode": given, "seconds": 0.0}
    for tech, mode in TECHNIQUE_MODE.items():
        if tech in names and tech not in tex.cones:
            t0 = time.perf_counter()
            tex.cones[tech] = bake_preview_cone(tex.depth, tex.scale, mode)
            info[tech] = {"source": "baked", "mode": mode, "seconds": round(time.perf_counter() - t0, 6)}
    return info
