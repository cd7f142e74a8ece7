"""The preview's options: technique lists, layer rules and image sizes, parsed and checked (no numpy)."""

from __future__ import annotations

from bumptool.errors import UsageError
from bumptool.names import PREVIEW_TECHNIQUES as TECHNIQUES
from bumptool.preview.defaults import MAX_LAYERS


def parse_techniques(techniques) -> list[str]:
    """Technique names from a list / comma-separated string; 'all' means every one, in sheet order."""
    if isinstance(techniques, str):
        techniques = [techniques]
    names: list[str] = []
    for item in techniques:
        for name in str(item).split(","):
            name = name.strip().lower()
            if not name:
                continue
            if name == "all":
                names.extend(TECHNIQUES)
            elif name in TECHNIQUES:
                names.append(name)
            else:
                raise UsageError(f"--technique: unknown technique {name!r}; expected 'all' or some of "
                                 + ", ".join(TECHNIQUES))
    if not names:
        raise UsageError("--technique: no technique given")
    return [t for t in TECHNIQUES if t in set(names)]


def parse_layers(layers) -> str | tuple[int, int]:
    """'seed', 'auto' or 'MIN,MAX' (1 <= MIN <= MAX <= MAX_LAYERS) -> 'seed' | 'auto' | (MIN, MAX)."""
    if isinstance(layers, tuple):
        lo, hi = layers
    else:
        text = str(layers).strip().lower()
        if text in ("seed", "auto"):  # the named rules; MIN,MAX is the "range" mode
            return text
        try:
            lo, hi = (int(x) for x in text.split(","))
        except ValueError:
            raise UsageError(f"--layers: expected seed, auto or MIN,MAX, got {layers!r}") from None
    if not (1 <= lo <= hi <= MAX_LAYERS):
        raise UsageError(f"--layers: need 1 <= MIN <= MAX <= {MAX_LAYERS}, got {lo},{hi}")
    return int(lo), int(hi)


def parse_size(size) -> tuple[int, int]:
    """W, (W, H) or 'W' / 'WxH' -> (W, H) pixels; UsageError otherwise (the range is checked by the caller)."""
    if isinstance(size, int):
        return size, size
    if isinstance(size, (tuple, list)):
        return int(size[0]), int(size[1])
    text = str(size).lower()
    try:
        parts = [int(x) for x in text.split("x")]
    except ValueError:
        raise UsageError(f"--size: expected W or WxH, got {size!r}") from None
    if len(parts) == 1:
        return parts[0], parts[0]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise UsageError(f"--size: expected W or WxH, got {size!r}")
