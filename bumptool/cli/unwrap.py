"""``bumptool unwrap MESH -o OUT``: UV-unwrap a mesh (xatlas charts it, bumptool packs the charts)."""

from __future__ import annotations

import argparse

from bumptool.cli._mesh_options import (
    add_load_options,
    add_unwrap_options,
    fill_report,
    mesh_job,
)
from bumptool.cli.common import add_batch_options, run_files

HELP = "UV-unwrap a mesh: xatlas charts, bumptool packs (charts, coverage, stretch, flips reported)"
EXAMPLE = """\
bumptool unwrap samples/meshes/pillar.obj -o pillar_uv.glb --json
bumptool unwrap 'scans/*.ply' -o 'out/{stem}_uv.obj' --padding 4 -j 2"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("inputs", nargs="+", metavar="MESH", help="OBJ, PLY, STL, OFF, glTF or GLB; globs allowed")
    parser.add_argument("-o", "--output", metavar="OUT",
                        help=".glb, .gltf, .obj or .ply (default: {dir}/{stem}_uv.glb); a template in batch mode")
    parser.add_argument("--force", action="store_true", help="unwrap even if the mesh already has UVs")
    parser.add_argument("--checker", action="store_true",
                        help=".glb/.gltf output of a mesh file: add a grey checker base-colour texture that shows the "
                             "UVs in a viewer (default: none)")
    parser.add_argument("--layout", metavar="PNG",
                        help="also draw the UV layout: charts coloured by stretch, flipped triangles magenta, "
                             "with a colour bar (a template such as 'out/{stem}_layout.png' in batch mode)")
    parser.add_argument("--layout-size", type=int, default=1024, metavar="PX",
                        help="side of the layout picture's square in pixels (16-8192, default 1024)")
    add_unwrap_options(parser)
    add_load_options(parser)
    add_batch_options(parser)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from bumptool.cli.common import has_placeholder, is_batch, output_for
    from bumptool.errors import UsageError
    from bumptool.mesh_job import UNWRAP
    from bumptool.mesh_run import run_mesh_job
    from bumptool.names import GLTF_SUFFIXES

    job = mesh_job(args, UNWRAP, unwrap="force" if args.force else "auto")
    if args.checker and args.output and not args.output.lower().endswith(GLTF_SUFFIXES):
        raise UsageError("--checker adds a base-colour texture, which only a .glb or .gltf output holds", args.output)
    if args.layout is not None:
        if not 16 <= args.layout_size <= 8192:
            raise UsageError(f"--layout-size must be 16-8192 pixels, got {args.layout_size}")
        if is_batch(args.inputs, args.output) and not has_placeholder(args.layout):
            raise UsageError(f"--layout {args.layout!r} names one file for a batch; use a template with {{stem}}")

    def work(inp: str, out: str, report) -> None:
        with report.stage("unwrap"):
            res = run_mesh_job(inp, out, job)
        fill_report(report, res)
        if args.layout is not None:
            with report.stage("layout"):
                report.outputs.append(_draw_layout(out, output_for(args.layout, inp), args.layout_size))

    def summary(report) -> str:
        res = report.results
        done = [res["unwrap"]] if res.get("unwrap") is not None else []
        done += [p["unwrap"] for p in res.get("primitives", []) if p.get("unwrapped")]
        head = f"wrote {', '.join(report.outputs)}"
        reused = sum(1 for p in res.get("primitives", []) if p.get("charted_like"))
        if not done:
            return f"{head}: nothing unwrapped (the UVs were kept; --force replaces them)"
        return _summary(head, done, reused)

    return run_files(args, "unwrap", args.inputs, args.output, work, summary=summary,
                     default_output=lambda i: str(Path(i).with_name(Path(i).stem + "_uv.glb")))


def _draw_layout(mesh_path: str, png_path: str, size: int) -> str:
    """Draw the UV layout of the unwrapped ``mesh_path`` (read back as written) into ``png_path``."""
    from bumptool.images import write_image
    from bumptool.meshes import load_mesh
    from bumptool.uv_layout import layout_picture

    mesh = load_mesh(mesh_path)
    write_image(png_path, layout_picture(mesh.positions, mesh.uvs, mesh.faces, size=size), bits=8,
                colorspace="display", make_dirs=True)
    return png_path


def _summary(inp: str, done: list[dict], reused: int = 0) -> str:
    """One line for a file: its unwrap, or all of its primitives' unwraps together (each its own square;
    ``reused`` of them took the UVs of an earlier primitive of the same geometry)."""
    if len(done) == 1:
        r = done[0]
        return (f"{inp}: {r['charts']} charts, {r['atlases']} atlas, coverage {r['coverage']:.1%} of the square "
                f"(packed by {r['options']['packer']}), "
                f"stretch L2 {r['stretch_l2']:.4f} Linf {r['stretch_linf']:.3f}, flipped {r['flipped']}, "
                f"zero-area {r['zero_area']}, vertices {r['vertices_in']} -> {r['vertices_out']}, "
                f"{r['seconds']:.2f} s")
    cover = [r["coverage"] for r in done]
    packers = sorted({r["options"]["packer"] for r in done})
    same = f" ({reused} repeat an earlier one's geometry and share its UVs)" if reused else ""
    return (f"{inp}: {len(done)} primitives, each its own square{same}: {sum(r['charts'] for r in done)} charts, "
            f"coverage {min(cover):.1%}-{max(cover):.1%} (packed by {', '.join(packers)}), "
            f"stretch L2 <= {max(r['stretch_l2'] for r in done):.4f} Linf <= "
            f"{max(r['stretch_linf'] for r in done):.3f}, flipped {sum(r['flipped'] for r in done)}, "
            f"zero-area {sum(r['zero_area'] for r in done)}, vertices {sum(r['vertices_in'] for r in done)} -> "
            f"{sum(r['vertices_out'] for r in done)}, {sum(r['seconds'] for r in done):.2f} s of unwrapping")
