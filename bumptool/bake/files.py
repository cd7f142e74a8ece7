"""``bumptool bake`` on files: read HIGH and LOW, make the LOW ready (UVs, tangents), bake, write the maps.

The LOW gets exactly the tangents ``bumptool gltf LOW`` writes (its stored ones
when :func:`bumptool.tangents.tangents_are_good` accepts them, else
:func:`bumptool.tangents.mesh_with_tangents`), and the bake is done in that
frame. ``DIR/low.glb`` is that LOW with the baked normal map: a glTF/GLB LOW
edited (everything else carried through), any other written anew (unwrapped
if it had to be): the asset whose shading matches HIGH's. UVs outside [0, 1]
are baked by tile (:mod:`bumptool.bake.tiles`); a bake that covers no texel
is an error.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from bumptool import __version__
from bumptool.bake.options import BAKE_DEFAULTS, MAX_SIZE, BakeOptions
from bumptool.errors import BumptoolError, UsageError

LOW_GLB = "low.glb"


def map_file(name: str) -> str:
    """The file name of a map: ``normal.png``, ``object_normal.png``..."""
    return name.replace("-", "_") + ".png"


def _check(size, samples, max_distance, cage, padding, ao_rays, convention, unwrap, low_path):
    from bumptool.names import NORMAL_CONVENTIONS, UNWRAP_MODES

    if not (1 <= int(size) <= MAX_SIZE):
        raise UsageError(f"--size must be in 1..{MAX_SIZE}, got {size}")
    if int(samples) < 1:
        raise UsageError(f"--samples must be >= 1, got {samples}")
    if max_distance is not None and cage is not None:
        raise UsageError("give --max-distance or --cage, not both")
    if max_distance is not None and not (math.isfinite(max_distance) and max_distance > 0):
        raise UsageError(f"--max-distance must be > 0, got {max_distance}")
    if padding is not None and int(padding) < 0:
        raise UsageError(f"--padding must be >= 0, got {padding}")
    if int(ao_rays) < 1:
        raise UsageError(f"--ao-rays must be >= 1, got {ao_rays}")
    if convention not in NORMAL_CONVENTIONS:
        raise UsageError(f"unknown convention {convention!r}; expected one of {', '.join(NORMAL_CONVENTIONS)}")
    if unwrap not in UNWRAP_MODES:
        raise UsageError(f"unknown unwrap mode {unwrap!r}; expected one of {', '.join(UNWRAP_MODES)}", low_path)


def prepare_low(low, *, unwrap: str, size: int, path) -> tuple[Any, dict, list[str]]:
    """The LOW as it is baked and written: UVs (unwrapped with xatlas if needed), normals, tangents.

    unwrap : "auto" (only without UVs), "force", "never" (no UVs is an error).
    Tangents follow every mesh job's rule (:func:`bumptool.mesh_job.settle_tangents`).
    Returns (mesh, info, warnings).
    """
    from bumptool.mesh_job import settle_tangents

    info: dict[str, Any] = {"unwrapped": False}
    had_tangents = low.tangents is not None
    if unwrap == "force" or (unwrap == "auto" and low.uvs is None):
        from bumptool.unwrap import unwrap_mesh

        low, report = unwrap_mesh(low, resolution=size)
        info["unwrapped"] = True
        info["unwrap"] = {k: report[k] for k in ("charts", "utilisation", "stretch_l2", "flipped")}
    elif low.uvs is None:
        raise BumptoolError("LOW has no UVs (use --unwrap auto, or run `bumptool unwrap`)", path)
    low, tangent_info, warnings = settle_tangents(low, stored=had_tangents, unwrapped=info["unwrapped"],
                                                  src=os.fspath(path))
    stats = tangent_info.get("tangent_stats") or {}
    if stats.get("fallback_vertices"):
        warnings.append(f"{path}: {stats['fallback_vertices']} vertices have no usable UV direction; "
                        "their tangents (and the normal map there) are arbitrary")
    info.update(tangent_info)
    return low, info, warnings


def cage_warnings(cage_corners: np.ndarray, low_corners: np.ndarray, where: str) -> list[str]:
    """``inspect``-style checks of a cage against its LOW, one warning line each.

    cage_corners, low_corners : (F, 3, 3) corner positions, paired by face and corner (a cage is the LOW
    with its vertices moved). Lines: corners on or behind the LOW face (along its geometric normal: the
    ray there starts on or under the surface), cage faces turned against the LOW's (the pairing or the
    winding is wrong), and a cage far from its LOW (median push over a quarter of the LOW's diagonal).
    Degenerate LOW faces (no normal) are not judged.
    """
    cage, low = np.asarray(cage_corners, np.float64), np.asarray(low_corners, np.float64)
    if len(low) == 0:
        return []
    n_low = np.cross(low[:, 1] - low[:, 0], low[:, 2] - low[:, 0])
    area = np.linalg.norm(n_low, axis=1)
    good = area > 0
    if not good.any():
        return []
    unit = n_low[good] / area[good, None]
    span = low.reshape(-1, 3)
    diag = float(np.linalg.norm(span.max(axis=0) - span.min(axis=0))) or 1.0
    push = np.einsum("fcj,fj->fc", cage[good] - low[good], unit)
    out = []
    inside = int(np.count_nonzero(push <= 1e-9 * diag))
    if inside:
        out.append(f"{where}: {inside} of {push.size} cage corners ({inside / push.size:.1%}) are on or inside "
                   "the LOW (along its face normals): rays there start on or under its surface; push the cage out")
    n_cage = np.cross(cage[good, 1] - cage[good, 0], cage[good, 2] - cage[good, 0])
    turned = int(np.count_nonzero(np.einsum("fj,fj->f", n_cage, unit) < 0))
    if turned:
        out.append(f"{where}: {turned} of {len(unit)} cage faces face against the LOW's: its faces are not the "
                   "LOW's in the same order and winding (a cage is the LOW with its vertices moved)")
    far = float(np.median(np.linalg.norm(cage[good] - low[good], axis=2)))
    if far > 0.25 * diag:
        out.append(f"{where}: the cage's corners lie a median {far:.3g} from the LOW's (over a quarter of its "
                   f"{diag:.3g} diagonal): it does not follow the LOW")
    return out


def _cage_corners(cage_path, low) -> tuple[np.ndarray, list[str]]:
    """The cage's (F, 3, 3) corners, paired with ``low``'s faces, and :func:`cage_warnings` on them."""
    from bumptool.meshes import load_mesh

    cage = load_mesh(cage_path)
    if cage.face_count != low.face_count:
        raise BumptoolError(f"the cage has {cage.face_count} faces, the LOW {low.face_count}; a cage is the "
                            "LOW with its vertices moved (same faces)", cage_path)
    corners = cage.positions[cage.faces]
    return corners, cage_warnings(corners, low.positions[low.faces], os.fspath(cage_path))


def _write_low(low, low_path, glb: Path, normal: str | None, *, unwrapped: bool) -> dict[str, Any]:
    """Write ``DIR/low.glb``: a glTF/GLB LOW whose UVs the bake kept is **edited** (the document rule:
    everything carried through, its images kept, the baked normal map in every material's normalTexture
    slot, tangents by the same rule as the bake's); any other LOW (or an unwrapped one) is written anew
    from the baked mesh. Returns the writer's result plus ``written_as`` ("edited" | "rebuilt")."""
    from bumptool.gltf.edit_file import is_gltf_path
    from bumptool.mesh_job import GLTF

    if is_gltf_path(low_path) and not unwrapped:
        from bumptool.mesh_run import run_mesh_job

        g = run_mesh_job(low_path, glb, GLTF.but(normal_map=normal, unwrap="never"))
        g["warnings"] = [w for w in g["warnings"] if "no --material given" not in w]
        return dict(g, written_as="edited")
    from bumptool.gltf import export_gltf

    g = export_gltf(low, glb, GLTF.but(normal_map=normal, unwrap="never"))
    return dict(g, written_as="rebuilt")


def bake_files(high_path, low_path, out_dir, options: BakeOptions = BAKE_DEFAULTS) -> dict[str, Any]:
    """Bake HIGH onto LOW as ``options`` (:class:`~bumptool.bake.options.BakeOptions`) say and write
    ``DIR/<map>.png`` for each map, and ``DIR/low.glb``.

    Maps (16-bit PNG, raw/linear): ``normal`` (tangent space, OpenGL unless
    ``convention='directx'``), ``height`` (h in [0, 1]; ``bumptool:depth`` = S in UV
    units, so pack/preview read it at its true scale; ``bumptool:height_zero`` = the
    LOW surface's h), ``object-normal`` (model space, rgb = n/2 + 1/2), ``ao``
    (1 = open) and ``mask`` (8-bit, 255 = baked). The normal map records the same depth.
    jobs : compiled threads (None = all cores); the maps do not depend on it.

    Returns a JSON-safe dict: outputs, warnings, seconds, and the bake's stats
    (rays, rays_per_second, texels_missed, miss_share, ...), depth, tangents.
    Raises BumptoolError naming the file for bad meshes, UsageError for bad options.
    """
    import time

    from bumptool.bake.core import bake_arrays
    from bumptool.bake.maps import check_maps, encode_height
    from bumptool.conventions import encode_normals
    from bumptool.images import write_image
    from bumptool.meshes import load_mesh

    t_start = time.perf_counter()
    maps, size, max_distance, cage_path = options.maps, options.size, options.max_distance, options.cage_path
    samples, padding, convention, unwrap = options.samples, options.padding, options.convention, options.unwrap
    ao_rays, jobs = options.ao_rays, options.jobs
    high_path, low_path, out_dir = os.fspath(high_path), os.fspath(low_path), Path(out_dir)
    try:
        maps = check_maps(maps)
    except ValueError as e:
        raise UsageError(f"--maps: {e}") from None
    _check(size, samples, max_distance, cage_path, padding, ao_rays, convention, unwrap, low_path)
    planned = {(out_dir / map_file(m)).resolve() for m in maps} | {(out_dir / LOW_GLB).resolve()}
    for p in (high_path, low_path, cage_path):
        if p is not None and Path(p).resolve() in planned:
            raise UsageError("the bake would overwrite this input; choose another -o", p)
    if out_dir.exists() and not out_dir.is_dir():
        raise BumptoolError("output exists and is not a folder", out_dir)
    if jobs is not None:
        import numba

        numba.set_num_threads(max(1, min(int(jobs), numba.config.NUMBA_NUM_THREADS)))

    seconds: dict[str, float] = {}
    t0 = time.perf_counter()
    high = load_mesh(high_path)
    low_in = load_mesh(low_path)
    seconds["read"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    cage, cage_lines = (None, []) if cage_path is None else _cage_corners(cage_path, low_in)
    low, info, warnings = prepare_low(low_in, unwrap=unwrap, size=int(size), path=low_path)
    warnings = cage_lines + warnings
    seconds["prepare"] = time.perf_counter() - t0
    import dataclasses

    from bumptool.bake.raster import inside_share
    from bumptool.bake.tiles import choose_tile, parse_tile, shifted_uvs

    offset, tile_info = choose_tile(low.uvs, low.faces, parse_tile(options.uv_tile))
    baked_low = low if offset == (0, 0) else dataclasses.replace(low, uvs=shifted_uvs(low.uvs, offset))
    name = f"UDIM {tile_info['udim']}" if tile_info["udim"] else f"u + {offset[0]}, v + {offset[1]}"
    if offset != (0, 0):
        warnings.append(f"{low_path}: the UVs sit in tile {name} (u in [{offset[0]}, {offset[0] + 1}], v in "
                        f"[{offset[1]}, {offset[1] + 1}], v up): that tile is baked, which a viewer's REPEAT "
                        "sampler shows there")
    outside = 1.0 - inside_share(baked_low.uvs, baked_low.faces)
    if outside > 0:
        warnings.append(f"{low_path}: {outside:.1%} of the faces have UVs outside the baked tile ({name}); only "
                        "their part inside it is baked (--uv-tile chooses the tile)")

    res = bake_arrays(high, baked_low, width=int(size), height=int(size), maps=maps, max_distance=max_distance,
                      cage_corners=cage, samples=int(samples), padding=padding, ao_rays=int(ao_rays))
    st = res.stats
    seconds["bake"] = st["seconds"]["total"]
    if st["texels_covered"] == 0:
        raise BumptoolError(f"the UV layout covers no texel of the {size} x {size} map in tile {name}, so "
                            "nothing was baked (check the UVs, or --uv-tile)", low_path)
    reach = "the cage" if cage is not None else f"--max-distance {st['max_distance']:.6g}"
    if st["texels_missed"] == st["texels_covered"]:
        raise BumptoolError(f"no ray from the LOW reached HIGH within {reach}: none of the "
                            f"{st['texels_covered']} texels was baked (check that HIGH and LOW overlap, or "
                            "widen the reach)", high_path)
    if st["texels_missed"] > 0:
        warnings.append(f"{high_path}: HIGH does not enclose LOW within {reach}: {st['miss_share']:.2%} of the "
                        f"baked texels ({st['texels_missed']} of {st['texels_covered']}) found no hit and took "
                        "their nearest neighbour's value (they are 0 in the mask)")

    height_info = None
    if res.distance is not None:
        h, height_info = encode_height(res.distance, res.baked, res.world_per_uv)
    depth = None if height_info is None else height_info["depth"]
    common = {"source": Path(high_path).name, "low": Path(low_path).name, "version": __version__, "baked": "true"}
    images: list[tuple[str, np.ndarray, int, dict]] = []
    if res.normal is not None:
        meta = dict(common, kind="normal", convention=convention)
        if depth is not None:
            meta["depth"] = repr(float(depth))
        images.append(("normal", encode_normals(res.normal, convention=convention), 16, meta))
    if res.distance is not None:
        images.append(("height", h, 16, dict(common, kind="height", depth=repr(float(depth)),
                                             height_zero=repr(height_info["zero"]),
                                             height_min=repr(height_info["min"]), height_max=repr(height_info["max"]),
                                             world_per_uv=repr(res.world_per_uv))))
    if res.object_normal is not None:
        images.append(("object-normal", res.object_normal * 0.5 + 0.5, 16, dict(common, kind="object-normal")))
    if res.ao is not None:
        images.append(("ao", res.ao, 16, dict(common, kind="ao")))
    if "mask" in maps:
        images.append(("mask", res.baked.astype(np.float64), 8, dict(common, kind="mask")))

    t0 = time.perf_counter()
    made_dir = not out_dir.exists()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise BumptoolError(f"cannot create the output folder: {e.strerror or e}", out_dir) from None
    outputs: list[str] = []
    try:
        for name, pixels, bits, meta in images:
            path = out_dir / map_file(name)
            write_image(path, pixels, bits=bits, metadata=meta)
            outputs.append(str(path))
        glb = out_dir / LOW_GLB
        normal = str(out_dir / map_file("normal")) if res.normal is not None else None
        g = _write_low(low, low_path, glb, normal, unwrapped=bool(info.get("unwrapped")))
        outputs.extend(g["outputs"])
        warnings.extend(w for w in g["warnings"] if "no texture uses the UVs" not in w)
    except BaseException:
        for p in outputs:
            Path(p).unlink(missing_ok=True)
        if made_dir:
            import contextlib

            with contextlib.suppress(OSError):
                out_dir.rmdir()
        raise
    seconds["write"] = time.perf_counter() - t0
    seconds["total"] = time.perf_counter() - t_start
    return {
        "inputs": [p for p in (high_path, low_path, cage_path) if p is not None], "outputs": outputs,
        "warnings": warnings, "seconds": {k: round(v, 6) for k, v in seconds.items()},
        "maps": list(maps), "convention": convention, "depth": depth,
        "height": None if height_info is None else {k: height_info[k] for k in ("zero", "min", "max")},
        "world_per_uv": res.world_per_uv, "high": {"faces": high.face_count, "vertices": high.vertex_count,
                                                   "normals": high.notes.get("normals")},
        "low": {"faces": low.face_count, "vertices": low.vertex_count, **info, "uv_tile": tile_info,
                "written_as": g["written_as"]},
        "bake": {k: v for k, v in st.items() if k != "seconds"}, "bake_seconds": st["seconds"],
    }
