"""What ``bumptool inspect`` says about a DDS or KTX2 file: format, levels, and per level how unit and how
renormalised its normals are and how much variance each level averaged away.

A texture is a normal map when its KTX2 ``bumptool:kind`` says normal / packed, or (DDS, no metadata) when
it is BC5 or RG8. Per level of a normal map, from the decoded pixels (:mod:`bumptool.gpu.decode`):

* ``non_unit_share``: RGB formats, the share of texels whose ``|rgb * 2 - 1|`` is off 1 by more than the
  tolerance; two-channel formats, the share with ``x^2 + y^2 > 1`` (Z cannot be rebuilt).
* ``mean_length``: the mean over the level's texels of ``r``, the length of the mean of the decoded
  level-0 unit normals over the texel's footprint (:mod:`bumptool.gpu.mips`): 1 = no variance lost.
* ``deg_from_renormalised_mean``: mean and max angle between the level's normals and the renormalised
  footprint mean of level 0 (a chain that is not renormalised, or filtered otherwise, shows here).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from bumptool.conventions import vector_lengths
from bumptool.names import NORMAL_CONVENTIONS

UNIT_TOLERANCE_8BIT = 0.02
"""Length tolerance of an 8-bit-per-channel decoded normal (a code step is 2/255 per axis)."""


def inspect_gpu_file(path: str | os.PathLike) -> dict[str, Any]:
    """The ``inspect`` report of a DDS / KTX2 file as a JSON-safe dict.

    Keys: container, format, size [W, H], levels (count), metadata (KTX2 key/values that are text),
    normal_map (bool), convention, per_level: [{level, size, bytes, non_unit_share, mean_length,
    deg_from_renormalised_mean: {mean, max}} for normal maps; {level, size, bytes, channel_means} otherwise].
    """
    from bumptool.gpu.decode import decode_level, level_normals, read_gpu_file
    from bumptool.gpu.formats import get_format, level_sizes
    from bumptool.gpu.mips import footprint_means, renormalise

    path = os.fspath(path)
    tex = read_gpu_file(path)
    kv = tex.metadata.get("key_values") or {}
    meta = {k.removeprefix("bumptool:"): v for k, v in kv.items() if isinstance(v, str)}
    fmt = get_format(tex.fmt)
    base = fmt.name.removesuffix("-srgb")
    kind = meta.get("kind")
    is_normal = kind in ("normal", "packed") if kind else base in ("bc5", "rg8")
    convention = meta.get("convention", "opengl")
    convention = convention if convention in NORMAL_CONVENTIONS else "opengl"
    sizes = level_sizes(tex.width, tex.height, len(tex.levels))
    res: dict[str, Any] = {"container": "ktx2" if "vk_format" in tex.metadata else "dds", "format": fmt.name,
                           "size": [tex.width, tex.height], "levels": len(tex.levels), "metadata": meta,
                           "normal_map": bool(is_normal), "convention": convention if is_normal else None}
    rows = []
    if is_normal:
        n0 = level_normals(decode_level(tex, 0), fmt.name, convention=convention)
        u0, _ = renormalise(n0)
        means = footprint_means(u0, len(tex.levels))
    for k, (w, h) in enumerate(sizes):
        px = decode_level(tex, k)
        row: dict[str, Any] = {"level": k, "size": [w, h], "bytes": len(tex.levels[k])}
        if is_normal:
            n = level_normals(px, fmt.name, convention=convention)
            if px.shape[2] == 2:
                bad = (px[..., :2] * 2 - 1) ** 2
                share = float(np.mean(bad.sum(-1) > 1.0 + UNIT_TOLERANCE_8BIT))
            else:
                share = float(np.mean(np.abs(vector_lengths(n) - 1.0) > UNIT_TOLERANCE_8BIT))
            ref, r = renormalise(means[k])
            unit, _ = renormalise(n)
            deg = np.degrees(np.arccos(np.clip((unit * ref).sum(-1), -1.0, 1.0)))
            row.update({"non_unit_share": round(share, 6), "mean_length": round(float(r.mean()), 6),
                        "deg_from_renormalised_mean": {"mean": round(float(deg.mean()), 4),
                                                       "max": round(float(deg.max()), 4)}})
        else:
            row["channel_means"] = [round(float(px[..., c].mean()), 6) for c in range(px.shape[2])]
        rows.append(row)
    res["per_level"] = rows
    return res
