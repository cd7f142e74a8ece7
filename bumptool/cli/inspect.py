"""``bumptool inspect FILE``: size, channels, bits, range, NaNs; normal-map checks; compare with a height."""

from __future__ import annotations

import argparse

from bumptool.cli.common import finite_float
from bumptool.names import DEFAULT_DEPTH, NORMAL_CONVENTIONS

HELP = "report what a texture holds; for normal maps, unit length, green convention and tiling"
EXAMPLE = """\
bumptool inspect samples/textures/metal_normal.png
bumptool inspect out/bricks_height_normal.png --height samples/textures/bricks_height.png --depth 0.05 --json"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """FILE, --height, --depth, --convention, --normal."""
    parser.add_argument("file", metavar="FILE", help="image to inspect")
    parser.add_argument("--height", metavar="H", default=None,
                        help="height map to compare a normal map with (angle mean and p95)")
    parser.add_argument("--depth", type=finite_float, default=None, metavar="S",
                        help=f"relief depth for --height (default: the file's bumptool:depth, else {DEFAULT_DEPTH})")
    parser.add_argument("--convention", choices=NORMAL_CONVENTIONS, default=None,
                        help="decode the map as this convention for --height (default: the file's, else opengl)")
    parser.add_argument("--normal", action="store_true",
                        help="treat FILE as a normal map even if it does not look like one")


def _print_human(path: str, r: dict) -> None:
    print(f"{path}: {r['size'][0]}x{r['size'][1]}, {len(r['channels'])} channels ({','.join(r['channels'])}), "
          f"{r['bits']}-bit {'float' if r['float'] else 'integer'} {r['format']}")
    ranges = "  ".join(f"{name}[{c['min']:.4g}, {c['max']:.4g}]" if c["min"] is not None else f"{name}[none]"
                       for name, c in zip(r["channels"], r["channel_stats"], strict=True))
    print(f"  range: {ranges}")
    print(f"  NaN: {r['nan']}  inf: {r['inf']}")
    if r["metadata"]:
        print("  metadata: " + ", ".join(f"{k}={v}" for k, v in sorted(r["metadata"].items())))
    if "non_unit_share" in r:
        g = r["convention_guess"]
        print(f"  normal map: {100 * r['non_unit_share']:.2f}% texels not unit length "
              f"(tolerance {r['unit_tolerance']})")
        print(f"  convention guess: {g['convention']} (curl score {g['score']:.3f})")
    t = r.get("tiling")
    if t:
        print(f"  tiles: {'yes' if t['tiles'] else 'no'} (seam/interior jump: u {t['ratio_u']}, v {t['ratio_v']})")
    c = r.get("compare")
    if c and c["mean_deg"] is None:
        print(f"  vs height {c['height']}: no finite texel to compare")
    elif c:
        print(f"  vs height {c['height']} at depth {c['depth']:g}: mean {c['mean_deg']:.3f} deg, "
              f"p95 {c['p95_deg']:.3f} deg, max {c['max_deg']:.3f} deg")


def run(args: argparse.Namespace) -> int:
    """Print :func:`bumptool.inspection.inspect_file`'s findings (text, or one JSON object with --json)."""
    from bumptool.cli.common import Report, emit_json, options_of, print_warnings
    from bumptool.inspection import inspect_file

    report = Report(command="inspect", inputs=[args.file], options=options_of(args))
    with report.stage("inspect"):
        res = inspect_file(args.file, height=args.height, depth=args.depth, convention=args.convention,
                           force_normal=args.normal)
    if args.height:
        report.inputs.append(args.height)
    elif args.depth is not None or args.convention is not None:
        report.warn("--depth and --convention only apply with --height H; ignored")
    report.results.update(res)
    if res["nan"] or res["inf"]:
        report.warn(f"{args.file}: {res['nan']} NaN and {res['inf']} inf values")
    if res.get("non_unit_share", 0) > 0.01:
        report.warn(f"{args.file}: {100 * res['non_unit_share']:.1f}% of texels are not unit normals")
    if args.json:
        emit_json(report.to_dict())
    else:
        _print_human(args.file, res)
    print_warnings(report)
    return 0

