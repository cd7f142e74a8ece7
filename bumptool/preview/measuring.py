"""Measuring a rendered technique against the exact reference: texel error, fetches, NaNs, speed."""

from __future__ import annotations

import numpy as np


def measure(rendered, reference, mask, width: int, height: int) -> dict:
    """Report entry for one technique: error stats vs ``reference``, fetches, NaNs, speed."""
    from bumptool.preview.report import error_stats, error_texels

    err = error_texels(rendered.uv, reference.uv, mask, width, height)
    stats = error_stats(err, mask)
    fetch = rendered.fetches[mask]
    pixels = mask.shape[0] * mask.shape[1]
    nan_colour = int(np.count_nonzero(~np.isfinite(rendered.rgba[mask])))
    entry = {
        "error_texels": stats,
        "nan": int(stats["nan"]) + nan_colour,
        "fetches_per_pixel": {"mean": round(float(fetch.mean()), 4) if fetch.size else 0.0,
                              "max": int(fetch.max()) if fetch.size else 0},
        "seconds": round(rendered.seconds, 6),
        "ms_per_mpix": round(rendered.seconds * 1e3 / (pixels / 1e6), 3),
        "covered_pixels": int(mask.sum()),
    }
    return entry, err


def _rule_summary(entry: dict) -> dict:
    e = entry["error_texels"]
    return {"mean": e["mean"], "p99": e["p99"], "over_1_texel": e["over_1_texel"], "nan": entry["nan"],
            "fetches_mean": entry["fetches_per_pixel"]["mean"], "fetches_max": entry["fetches_per_pixel"]["max"],
            "ms_per_mpix": entry["ms_per_mpix"]}


def compare_rules(name, rendered, reference, gbuf, tex, layer_rule, opts) -> dict:
    """What the 'seed' and 'auto' layer rules (and the one asked for) cost and achieve for one technique."""
    from bumptool.preview.render import render_technique

    h, w = tex.depth.shape
    key = layer_rule if isinstance(layer_rule, str) else "{},{}".format(*layer_rule)
    out = {key: _rule_summary(measure(rendered, reference, gbuf.mask, w, h)[0])}
    for rule in ("seed", "auto"):
        if rule not in out:
            r = render_technique(name, gbuf, tex, **dict(opts, layers=rule))
            out[rule] = _rule_summary(measure(r, reference, gbuf.mask, w, h)[0])
    return out
