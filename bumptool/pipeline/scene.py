"""Scene files: TOML → validated :class:`Scene`, every error with its line and key.

A scene names materials (textures + a technique) and meshes (a source file + a
material). See docs/scene.md for the format. Validation happens here, before
any work: unknown keys, techniques and materials get a "did you mean", files
must exist, outputs must stay inside the output folder and be unique, and no
input may be an output of the same build (that would be a cycle).

Design notes: ``tomllib`` gives no positions for keys, so :func:`key_lines`
scans the text once for table headers and ``key =`` lines. Parsing imports
nothing heavy (no numpy), so a no-op rebuild stays fast.
"""

from __future__ import annotations

import math
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the same parser, published as tomli
    import tomli as tomllib

from bumptool import fileio
from bumptool.names import (  # noqa: F401 (re-exported)
    ALPHA_MODES,
    CHANNEL_CHOICES,
    COMPRESS_FORMATS,
    CONE_MODES,
    EDGE_MODES,
    HEIGHT_TECHNIQUES,
    KERNELS,
    MESH_SUFFIXES,
    NORMAL_MAP_TECHNIQUES,
    PARALLAX_TECHNIQUES,
    PREVIEW_MODES,
    TECHNIQUES,
    UNWRAP_MODES,
    WEIGHTINGS,
)
from bumptool.names import NORMAL_CONVENTIONS as CONVENTIONS
from bumptool.pipeline.diagnostics import Checker as _Checker
from bumptool.pipeline.diagnostics import SceneError, did_you_mean, key_lines  # noqa: F401 (re-exported)

DEFAULT_PREVIEW_SIZE = 256
NAME_MAX_BYTES = 255
"""The longest file name most file systems allow (ext4, XFS, APFS, NTFS: 255)."""
NAME_LIMIT = 180
"""Longest material/mesh name and output path part: the build appends up to ~11 characters
(``_normal.png``) and a temp name adds ~40 more (``.<name>.<mark><token>.png``), all within NAME_MAX_BYTES."""
PREVIEW_TILT_LIMIT = 90.0
"""Preview camera tilt must lie strictly inside (-90, 90) degrees (at 90 the square is seen edge on)."""
RESERVED_OUTPUT_PARTS = ("build-report.json",)


_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")

# key -> (kind, extra) ; kinds: float+, relief (a depth scale in (0, MAX_DEPTH]), bool,
# str (choices), int+, path, depth (relief or path)
_DEFAULT_KEYS: dict[str, tuple[str, Any]] = {
    "depth": ("relief", None),
    "previews": ("previews", None),
    "preview_size": ("size", None),
    "preview_tilt": ("tilt", None),
    "kernel": ("str", KERNELS),
    "edges": ("str", EDGE_MODES),
    "convention": ("str", CONVENTIONS),
    "alpha": ("str", ALPHA_MODES),
    "bits": ("bits", None),
    "unwrap": ("str", UNWRAP_MODES),
    "weighting": ("str", WEIGHTINGS),
    "bake_size": ("int+", None),
}
_MATERIAL_KEYS: dict[str, tuple[str, Any]] = {
    "technique": ("str", TECHNIQUES),
    "height": ("path", None),
    "depth": ("depth", None),
    "depth_scale": ("relief", None),
    "normal": ("path", None),
    "base_color": ("path", None),
    "kernel": ("str", KERNELS),
    "edges": ("str", EDGE_MODES),
    "invert": ("bool", None),
    "channel": ("str", CHANNEL_CHOICES),
    "convention": ("str", CONVENTIONS),
    "alpha": ("str", ALPHA_MODES),
    "bits": ("bits", None),
    "previews": ("bool", None),
    "gpu": ("gpu", None),
    "cone": ("str", CONE_MODES),
}
_MESH_KEYS: dict[str, tuple[str, Any]] = {
    "source": ("path", None),
    "high": ("path", None),
    "material": ("str", None),
    "unwrap": ("str", UNWRAP_MODES),
    "weighting": ("str", WEIGHTINGS),
    "output": ("str", None),
}
_TOP_KEYS = ("defaults", "materials", "meshes")


@dataclass(frozen=True)
class Defaults:
    """Scene-wide options; a material or mesh key of the same name wins."""

    depth: float = 0.05
    previews: str = "used"
    preview_size: int = DEFAULT_PREVIEW_SIZE
    preview_tilt: float = 50.0
    kernel: str | None = None
    edges: str = "wrap"
    convention: str = "opengl"
    alpha: str = "depth"
    bits: int | None = None
    unwrap: str = "auto"
    weighting: str = "angle"
    bake_size: int = 1024
    """Size of the maps baked for meshes with ``high``."""


@dataclass(frozen=True)
class Material:
    """One material. Paths are absolute; ``height_is_depth`` means the map is white = deep."""

    name: str
    technique: str
    depth: float
    height: Path | None = None
    height_is_depth: bool = False
    normal: Path | None = None
    base_color: Path | None = None
    kernel: str | None = None
    edges: str = "wrap"
    invert: bool = False
    channel: str = "auto"
    convention: str = "opengl"
    alpha: str = "depth"
    bits: int | None = None
    previews: bool | None = None
    gpu: tuple[str, ...] = ()
    """GPU files asked for, each ``[normal/|packed/]FORMAT.ktx2|dds`` (:func:`parse_gpu_entry`)."""
    cone: str | None = None
    """A cone map to write (``textures/<m>_cone.png``): a :data:`bumptool.names.CONE_MODES` name, or None."""
    line: int = 0


GPU_TEXTURES = ("normal", "packed")
"""The material textures a ``gpu`` entry can name."""


def parse_gpu_entry(entry: str) -> tuple[str | None, str, str]:
    """``[TEXTURE/]FORMAT.CONTAINER`` -> (texture or None, format, container); ValueError saying what is wrong.

    TEXTURE is one of :data:`GPU_TEXTURES` (None: the material's normal map if it has one, else its pack),
    FORMAT one of :data:`bumptool.names.COMPRESS_FORMATS`, CONTAINER ``ktx2`` or ``dds``.
    """
    texture, _, rest = entry.rpartition("/")
    fmt, dot, container = rest.rpartition(".")
    if texture and texture not in GPU_TEXTURES:
        raise ValueError(f"unknown texture {texture!r} in {entry!r}; expected {' or '.join(GPU_TEXTURES)}")
    if not dot or container not in ("ktx2", "dds"):
        raise ValueError(f"{entry!r} must end in .ktx2 or .dds")
    if fmt not in COMPRESS_FORMATS:
        raise ValueError(f"unknown format {fmt!r} in {entry!r}; expected one of {', '.join(COMPRESS_FORMATS)}")
    return texture or None, fmt, container


@dataclass(frozen=True)
class MeshEntry:
    """One mesh: its source file, its material and its output path relative to the output folder."""

    name: str
    source: Path
    material: str
    output: str
    unwrap: str = "auto"
    weighting: str = "angle"
    high: Path | None = None
    """A high-poly mesh whose detail is baked into this mesh's normal map (``bumptool bake``)."""
    line: int = 0


@dataclass
class Scene:
    """A validated scene. ``root`` is the folder of the scene file (paths are relative to it)."""

    path: Path
    root: Path
    defaults: Defaults
    materials: dict[str, Material] = field(default_factory=dict)
    meshes: dict[str, MeshEntry] = field(default_factory=dict)


def _value(ck: _Checker, root: Path, key: tuple[str, ...], value: Any, kind: str, choices) -> Any:
    """Check one value; return it converted (paths resolved), or None after recording an error."""
    if kind in ("float+", "float"):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            return ck.error(key, f"expected a number, found {value!r}")
        if kind == "float+" and value <= 0:
            return ck.error(key, f"must be > 0, found {value!r}")
        return float(value)
    if kind == "size":
        from bumptool.preview.defaults import MAX_SIZE

        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_SIZE:
            return ck.error(key, f"expected a whole number of pixels in 1..{MAX_SIZE}, found {value!r}")
        return value
    if kind == "tilt":
        value = _value(ck, root, key, value, "float", None)
        if value is not None and not -PREVIEW_TILT_LIMIT < value < PREVIEW_TILT_LIMIT:
            return ck.error(key, f"a tilt in degrees strictly between -{PREVIEW_TILT_LIMIT:g} and "
                            f"{PREVIEW_TILT_LIMIT:g}, found {value!r}")
        return value
    if kind == "int+":
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            return ck.error(key, f"expected a whole number >= 1, found {value!r}")
        return value
    if kind == "bits":
        if value not in (8, 16) or isinstance(value, bool):
            return ck.error(key, f"expected 8 or 16, found {value!r}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            return ck.error(key, f"expected true or false, found {value!r}")
        return value
    if kind == "previews":
        if isinstance(value, bool):
            return "used" if value else "none"
        if value in PREVIEW_MODES:
            return value
        return ck.error(key, f"expected true, false or one of {', '.join(PREVIEW_MODES)}, found {value!r}"
                        + (did_you_mean(value, PREVIEW_MODES) if isinstance(value, str) else ""))
    if kind == "relief":
        from bumptool.preview.defaults import MAX_DEPTH

        value = _value(ck, root, key, value, "float+", None)
        if value is not None and value > MAX_DEPTH:
            return ck.error(key, f"a depth scale is a fraction of the texture width, at most {MAX_DEPTH:g}; "
                                 f"found {value!r}")
        return value
    if kind == "depth":
        if isinstance(value, str):
            return _value(ck, root, key, value, "path", None)
        return _value(ck, root, key, value, "relief", None)
    if kind == "gpu":
        entries = [value] if isinstance(value, str) else value
        if not isinstance(entries, list) or not all(isinstance(e, str) for e in entries):
            return ck.error(key, f'expected a list of strings such as ["bc5.ktx2", "packed/bc7.dds"], found {value!r}')
        for e in entries:
            try:
                parse_gpu_entry(e)
            except ValueError as err:
                return ck.error(key, str(err))
        if len(set(entries)) < len(entries):
            return ck.error(key, f"an entry is listed twice: {value!r}")
        return tuple(entries)
    if not isinstance(value, str):
        return ck.error(key, f"expected a string, found {value!r}")
    if kind == "path":
        if not value:
            return ck.error(key, "empty path")
        p = Path(value) if os.path.isabs(value) else root / value
        if not p.is_file():
            return ck.error(key, f"file not found: {value}" + ("" if p.exists() else _nearby(p)))
        return p.resolve()
    if callable(choices):
        choices = choices()
    if choices and value not in choices:
        what = "technique" if choices is TECHNIQUES else "value"
        return ck.error(key, f"unknown {what} {value!r}; expected one of {', '.join(choices)}"
                             f"{did_you_mean(value, choices)}")
    return value


def _nearby(p: Path) -> str:
    if not p.parent.is_dir():
        return ""
    return did_you_mean(p.name, [c.name for c in p.parent.iterdir()])


def _table(ck: _Checker, key: tuple[str, ...], value: Any) -> dict:
    if not isinstance(value, dict):
        ck.error(key, f"expected a table ([{'.'.join(key)}]), found {type(value).__name__}")
        return {}
    return value


def _known_keys(ck: _Checker, key: tuple[str, ...], table: dict, allowed) -> None:
    for k in table:
        if k not in allowed:
            ck.error(key + (k,), f"unknown key {k!r}{did_you_mean(k, allowed)}; expected one of {', '.join(allowed)}")


def load_scene(path: str | os.PathLike) -> Scene:
    """Read and validate a scene file.

    Raises :class:`SceneError` (a BumptoolError naming the scene file) whose
    message starts with ``line N: key:`` for the first problem found, and counts
    the others; ``err.all_errors`` lists them all.
    """
    path = Path(path)
    if not path.is_file():
        raise SceneError("scene file not found", path)
    text = path.read_text(encoding="utf-8", errors="replace")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"not valid TOML: {e}", path) from None
    return parse_scene(data, text=text, path=path)


def parse_scene(data: dict, *, text: str = "", path: Path = Path("scene.toml")) -> Scene:
    """Validate parsed TOML ``data``; ``text`` (for line numbers) and ``path`` (root folder) as in the file."""
    ck = _Checker(path, text)
    root = path.resolve().parent
    _known_keys(ck, (), data, _TOP_KEYS)

    raw_defaults = _table(ck, ("defaults",), data.get("defaults", {}))
    _known_keys(ck, ("defaults",), raw_defaults, _DEFAULT_KEYS)
    dvals = {}
    for k, v in raw_defaults.items():
        if k in _DEFAULT_KEYS:
            conv = _value(ck, root, ("defaults", k), v, *_DEFAULT_KEYS[k])
            if conv is not None:
                dvals[k] = conv
    defaults = Defaults(**dvals)
    scene = Scene(path=path.resolve(), root=root, defaults=defaults)

    raw_materials = _table(ck, ("materials",), data.get("materials", {}))
    for name, raw in raw_materials.items():
        key = ("materials", name)
        raw = _table(ck, key, raw)
        _check_name(ck, key, name)
        _known_keys(ck, key, raw, _MATERIAL_KEYS)
        vals = {k: _value(ck, root, key + (k,), v, *_MATERIAL_KEYS[k]) for k, v in raw.items() if k in _MATERIAL_KEYS}
        if "technique" not in raw:
            ck.error(key, f"missing key 'technique' (one of {', '.join(TECHNIQUES)})")
            continue
        technique = vals.get("technique")
        if technique is None:
            continue
        depth_value = vals.get("depth")
        depth_map = depth_value if isinstance(depth_value, Path) else None
        if isinstance(raw.get("depth"), str) and depth_map is None:
            continue  # the missing depth map was reported
        if depth_map is not None and raw.get("height") is not None:
            ck.error(key + ("depth",),
                     "give either height (white = high) or depth (a depth map, white = deep), not both")
        scale = vals.get("depth_scale") if depth_map is not None else depth_value
        if scale is None:
            scale = vals.get("depth_scale", defaults.depth)
        height = vals.get("height") or depth_map
        if any(k in raw and vals.get(k) is None for k in raw if k in _MATERIAL_KEYS):
            continue  # an invalid value was reported
        m = Material(
            name=name, technique=technique, depth=float(scale), height=height,
            height_is_depth=depth_map is not None, normal=vals.get("normal"), base_color=vals.get("base_color"),
            kernel=vals.get("kernel", defaults.kernel), edges=vals.get("edges", defaults.edges),
            invert=vals.get("invert", False), channel=vals.get("channel", "auto"),
            convention=vals.get("convention", defaults.convention), alpha=vals.get("alpha", defaults.alpha),
            bits=vals.get("bits", defaults.bits), previews=vals.get("previews"), gpu=vals.get("gpu", ()),
            cone=vals.get("cone"), line=ck.line_of(key),
        )
        if technique in HEIGHT_TECHNIQUES and m.height is None:
            ck.error(key + ("technique",),
                     f'technique {technique!r} needs a height map (height = "...") or a depth map (depth = "...")')
        elif technique == "normal" and m.height is None and m.normal is None:
            ck.error(key + ("technique",),
                     """technique 'normal' needs a normal map (normal = "...") or a height map (height = "...")""")
        if m.cone is not None and m.height is None:
            ck.error(key + ("cone",), f'cone = {m.cone!r} bakes the cone map from the relief: the material needs '
                     'a height map (height = "...") or a depth map (depth = "...")')
        scene.materials[name] = m

    raw_meshes = _table(ck, ("meshes",), data.get("meshes", {}))
    for name, raw in raw_meshes.items():
        key = ("meshes", name)
        raw = _table(ck, key, raw)
        _check_name(ck, key, name)
        _known_keys(ck, key, raw, _MESH_KEYS)
        vals = {k: _value(ck, root, key + (k,), v, *_MESH_KEYS[k]) for k, v in raw.items() if k in _MESH_KEYS}
        for required in ("source", "material"):
            if required not in raw:
                ck.error(key, f"missing key {required!r}")
        material = vals.get("material")
        if material is not None and material not in scene.materials and material not in raw_materials:
            ck.error(key + ("material",), f"unknown material {material!r}{did_you_mean(material, raw_materials)}"
                     + ("" if raw_materials else " (the scene defines no materials)"))
        source = vals.get("source")
        if source is not None and source.suffix.lower() not in MESH_SUFFIXES:
            ck.error(key + ("source",), f"not a mesh format bumptool reads ({source.suffix or 'no extension'}); "
                     f"expected one of {', '.join(MESH_SUFFIXES)}")
        high = vals.get("high")
        if high is not None and high.suffix.lower() not in MESH_SUFFIXES:
            ck.error(key + ("high",), f"not a mesh format bumptool reads ({high.suffix or 'no extension'}); "
                     f"expected one of {', '.join(MESH_SUFFIXES)}")
        output = vals.get("output", f"meshes/{name}.glb")
        if "output" in raw and output is not None:
            output = _check_output(ck, key + ("output",), output)
        if None in (source, material, output) or material not in scene.materials:
            continue
        scene.meshes[name] = MeshEntry(
            name=name, source=source, material=material, output=output,
            unwrap=vals.get("unwrap", defaults.unwrap), weighting=vals.get("weighting", defaults.weighting),
            high=high, line=ck.line_of(key),
        )
    if not raw_materials and not raw_meshes:
        ck.error(("materials",), "the scene defines no materials and no meshes")
    ck.raise_if_any()
    return scene


def _too_long(part: str) -> str | None:
    n = len(part.encode("utf-8"))
    if n > NAME_LIMIT:
        return (f"is {n} characters long; at most {NAME_LIMIT} (the build makes file names from it, adding "
                f"suffixes and temp marks, and file systems allow {NAME_MAX_BYTES})")
    return None


def _check_name(ck: _Checker, key: tuple[str, ...], name: str) -> None:
    if not _NAME_RE.match(name):
        ck.error(key, f"name {name!r} cannot be used in a file name; use letters, digits, '_', '-' and '.'")
    elif (why := _too_long(name)) is not None:
        ck.error(key, f"name {why}")
    elif fileio.is_temp_name(name):
        ck.error(key, f"name {name!r} is a temp-file name (a leading dot and {fileio.TEMP_MARK!r}); choose another")


def _check_output(ck: _Checker, key: tuple[str, ...], value: str) -> str | None:
    """An output path must be relative, stay inside the output folder and end in .glb."""
    if os.path.isabs(value) or value.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", value):
        return ck.error(key, f"absolute output path {value!r} refused: outputs stay inside the output folder")
    parts = PurePosixPath(value.replace("\\", "/")).parts
    if ".." in parts:
        return ck.error(key, f"output path {value!r} escapes the output folder ('..' refused)")
    if not value.lower().endswith(".glb"):
        return ck.error(key, f"output {value!r} must end in .glb")
    parts = tuple(p for p in parts if p not in (".", "/"))
    for part in parts:
        if (why := _too_long(part)) is not None:
            return ck.error(key, f"output path part {part[:24]!r}... {why}")
        if fileio.is_temp_name(part):
            return ck.error(key, f"output path {value!r} has a temp-file name ({part!r}: a leading dot and "
                            f"{fileio.TEMP_MARK!r}); such files count as unfinished writes, choose another name")
        if part.lower().startswith(".bumptool"):
            return ck.error(key, f"output path {value!r} is inside the build's own files ({part!r})")
    if parts and parts[0].lower() == "previews":
        return ck.error(key, f"output path {value!r} lies inside previews/, the folder the preview steps own; "
                        "put meshes elsewhere (the default is meshes/<mesh>.glb)")
    if "/".join(parts).lower() in RESERVED_OUTPUT_PARTS:
        return ck.error(key, f"output path {value!r} is the build report's name")
    return "/".join(parts)


def check_outputs(scene: Scene, outputs: list[tuple[str, str]], out_dir: Path) -> None:
    """Refuse duplicate outputs (also by case) and inputs that are outputs of the build (cycles).

    outputs : (relative output path, the scene key that makes it, e.g. 'meshes.wall').
    """
    text = scene.path.read_text(encoding="utf-8", errors="replace") if scene.path.is_file() else ""
    ck = _Checker(scene.path, text)
    seen: dict[str, tuple[str, str]] = {}
    for rel, owner in outputs:
        folded = rel.lower()
        if folded in seen and seen[folded][1] != owner:
            ck.error(tuple(owner.split(".")), f"duplicate output {rel!r}: also written by {seen[folded][1]}")
        seen.setdefault(folded, (rel, owner))
    out_resolved = out_dir.resolve()
    produced = {(out_resolved / rel).resolve(): owner for rel, owner in outputs}
    for m in scene.materials.values():
        for k in ("height", "normal", "base_color"):
            p = getattr(m, k)
            if p is not None and p in produced:
                ck.error(("materials", m.name, "depth" if (k == "height" and m.height_is_depth) else k),
                         f"cycle: this input is an output of the same build ({produced[p]})")
    for mesh in scene.meshes.values():
        if mesh.source in produced:
            ck.error(("meshes", mesh.name, "source"),
                     f"cycle: this input is an output of the same build ({produced[mesh.source]})")
    ck.raise_if_any()
