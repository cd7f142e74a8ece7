"""``bumptool preview``: render every technique on the CPU and measure it against the exact reference."""

from __future__ import annotations

import argparse

from bumptool.cli.common import depth_scale, finite_float

HELP = "render each bump/normal/parallax technique on the CPU and measure it against the exact reference"
EXAMPLE = """
bumptool pack samples/textures/bricks_height.png -o bricks_pack.png
bumptool preview bricks_pack.png --diffuse samples/textures/bricks_color.png -o out/preview
bumptool preview --height bricks_height.png -o out/grazing --tilt 80 --layers auto --technique steep,pom,reference
bumptool preview bricks_pack.png --mesh samples/meshes/crate.glb --tilt 30 -o out/crate
"""


def _light(text: str) -> tuple[float, float, float]:
    try:
        parts = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y,Z, got {text!r}") from None
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected X,Y,Z, got {text!r}")
    return parts


def add_arguments(p: argparse.ArgumentParser) -> None:
    from bumptool.names import ALPHA_MODES, NORMAL_CONVENTIONS, PREVIEW_TECHNIQUES, SHADINGS
    from bumptool.preview.defaults import (
        CONE_SEARCH_TEXELS,
        CONE_SEARCHES,
        CONE_STEPS,
        DEFAULT_DISTANCE,
        DEFAULT_FOV,
        DEFAULT_SIZE,
        DEFAULT_TARGET_TEXELS,
        DEFAULT_TILE,
        DEFAULT_TILT,
    )

    p.add_argument("packed", nargs="?", metavar="PACKED",
                   help="RGBA pack from `bumptool pack` (normal RGB + depth alpha)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--height", metavar="H", help="heightmap (white = high) instead of PACKED")
    p.add_argument("--mip", type=int, default=None, metavar="K",
                   help="render level K of a DDS / KTX2 pack (from `bumptool compress`; default level 0)")
    p.add_argument("--normal", metavar="N", help="normal map to go with --height (default: computed from the height)")
    p.add_argument("--diffuse", metavar="D",
                   help="diffuse colour texture (default: neutral grey, with a faint grid on the square)")
    p.add_argument("--technique", default="all", metavar="LIST",
                   help="comma-separated techniques or 'all': " + ", ".join(PREVIEW_TECHNIQUES))
    p.add_argument("--depth", type=depth_scale, default=None, metavar="S",
                   help="relief depth in UV units, in (0, 1] (default: the pack's metadata, else 0.05)")
    p.add_argument("--invert", action="store_true", default=None,
                   help="--height is a depth map (white = deep) (default: --normal's bumptool:invert, else no)")
    p.add_argument("--alpha", choices=ALPHA_MODES, default=None,
                   help="how PACKED's alpha is read (default: its metadata, else depth)")
    p.add_argument("--convention", choices=NORMAL_CONVENTIONS, default=None,
                   help="normal map green convention (default: the file's metadata, else opengl)")
    p.add_argument("--layers", default="seed", metavar="seed|auto|MIN,MAX",
                   help="layer count rule of steep/relief/pom/pom-zink (default: seed)")
    p.add_argument("--target-texels", type=finite_float, default=DEFAULT_TARGET_TEXELS, metavar="T",
                   help=f"target error per layer step for --layers auto (default {DEFAULT_TARGET_TEXELS})")
    p.add_argument("--shading", choices=SHADINGS, default="seed",
                   help="lighting model (default: the notes' fragment shader)")
    p.add_argument("--size", default=str(DEFAULT_SIZE), metavar="W[xH]",
                   help=f"image size in pixels (default {DEFAULT_SIZE})")
    p.add_argument("--tilt", type=finite_float, default=DEFAULT_TILT, metavar="DEG",
                   help=f"square tilt away from the camera, degrees (default {DEFAULT_TILT:g})")
    p.add_argument("--fov", type=finite_float, default=DEFAULT_FOV, metavar="DEG",
                   help=f"vertical field of view, degrees (default {DEFAULT_FOV:g})")
    p.add_argument("--distance", type=finite_float, default=None, metavar="D",
                   help=f"camera distance (default {DEFAULT_DISTANCE:g} for the square; a mesh is framed to fit)")
    p.add_argument("--light", type=_light, default=None, metavar="X,Y,Z",
                   help="point light position in world space (default 0.5,2,-1 for the square; for a mesh a "
                        "raking light from the left, about 20 degrees above the surface facing the camera)")
    p.add_argument("--tile", type=int, default=DEFAULT_TILE, metavar="PX",
                   help=f"contact-sheet tile size in pixels, the longer side of each image (default {DEFAULT_TILE})")
    p.add_argument("--cone", metavar="CONE",
                   help="cone map from `bumptool cone` for the cone or relaxed-cone technique (its recorded mode); "
                        "without it the cone maps are baked on the fly, as `bumptool cone --bits 8` would")
    p.add_argument("--cone-steps", type=int, default=CONE_STEPS, metavar="N",
                   help=f"iteration cap of cone and relaxed-cone (default {CONE_STEPS})")
    p.add_argument("--cone-searches", type=int, default=CONE_SEARCHES, metavar="N",
                   help=f"most binary-search steps of cone and relaxed-cone, stopping once the bracket is "
                        f"under {CONE_SEARCH_TEXELS:g} texel (default {CONE_SEARCHES}; --layers auto: under "
                        "--target-texels)")
    p.add_argument("--mesh", metavar="M",
                   help="render this mesh (OBJ/PLY/glTF/GLB with UVs; tangents computed if absent) "
                        "instead of the square")


def run(args: argparse.Namespace) -> int:
    from bumptool.cli.common import Report, finish, options_of, say
    from bumptool.preview import PreviewOptions, render_preview
    from bumptool.preview.table import preview_table

    report = Report(command="preview", inputs=[x for x in (args.packed, args.height, args.normal, args.diffuse,
                                                         args.mesh, args.cone) if x], options=options_of(args))
    packed = args.packed
    if args.mip is not None:
        from bumptool.errors import UsageError
        from bumptool.gpu.decode import GpuLevel, is_gpu_file

        if packed is None or not is_gpu_file(packed) or args.mip < 0:
            raise UsageError("--mip K renders level K >= 0 of a DDS / KTX2 pack given as PACKED")
        packed = GpuLevel(packed, args.mip)
    with report.stage("preview"):
        result = render_preview(args.output, PreviewOptions(
            packed=packed, height=args.height, normal=args.normal, diffuse=args.diffuse,
            techniques=args.technique, depth=args.depth, alpha=args.alpha, layers=args.layers,
            size=args.size, tilt=args.tilt, shading=args.shading, mesh=args.mesh, fov=args.fov,
            distance=args.distance, light=args.light, target_texels=args.target_texels,
            convention=args.convention, invert=args.invert, cone=args.cone, cone_steps=args.cone_steps,
            cone_searches=args.cone_searches, tile=args.tile))
    report.outputs = result["outputs"]
    for w in result["warnings"]:
        report.warn(w)
    report.results = {k: result[k] for k in ("textures", "scene", "techniques")}
    for name, entry in result["techniques"].items():
        report.seconds[name] = entry["seconds"]
    if not args.json and not args.quiet:
        for line in preview_table(result["techniques"]):
            say(line)
    n = len(result["techniques"])
    return finish(args, report, f"{n} technique{'' if n == 1 else 's'} rendered -> {args.output} "
                                "(sheet.png, report.json)")
