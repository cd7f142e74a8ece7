"""Benchmark subject ``unwrap``: xatlas speed against utilisation and stretch, per chart limit.

Meshes: an icosphere (smooth), a torus, a noisy scan-like sphere and a
CAD-like box assembly (flat faces, sharp edges, subdivided). Settings:
``max_chart_area`` = unlimited (xatlas's default) or the mesh area / k, and
``max_cost`` 2 (xatlas's default) or 1. ``error`` = 1 - utilisation, the
wasted fraction of the atlas (lower is better, like every bench error);
``utilisation``, ``stretch_l2``, ``stretch_linf``, ``charts`` and ``flipped``
too. bumptool's defaults
(:data:`bumptool.unwrap.DEFAULT_CHART_AREA_FRACTION`,
:data:`~bumptool.unwrap.DEFAULT_MAX_COST`) were picked from this sweep.
"""

from __future__ import annotations

import numpy as np

SUBJECT = "unwrap"
PLOTS = [{"name": "stretch", "x": "seconds", "y": "stretch_l2", "xlabel": "seconds", "ylabel": "L2 stretch",
          "aggregate": None, "pareto": False, "logx": True, "logy": False}]


def bench_meshes(quick: bool) -> dict:
    """name -> Mesh, procedural (about 2-5k triangles in quick mode, 20k in full)."""
    import trimesh

    from bumptool.meshes import Mesh
    from bumptool.vertex_normals import vertex_normals

    sub = 3 if quick else 5
    ico = trimesh.creation.icosphere(subdivisions=sub)
    rng = np.random.default_rng(11)
    noisy = ico.vertices * (1 + 0.005 * rng.standard_normal((len(ico.vertices), 1)))  # ~1/4 edge
    sections = (48, 24) if quick else (160, 64)
    torus = trimesh.creation.torus(1.0, 0.35, major_sections=sections[0], minor_sections=sections[1])
    parts = [trimesh.creation.box(extents=(2.0, 1.0, 0.2)), trimesh.creation.box(extents=(0.3, 0.3, 1.5))]
    parts[1].apply_translation([0.6, 0.0, 0.85])
    parts.append(trimesh.creation.box(extents=(0.3, 0.3, 1.5)))
    parts[2].apply_translation([-0.6, 0.0, 0.85])
    cad = trimesh.util.concatenate(parts)
    for _ in range(3 if quick else 5):
        cad = cad.subdivide()
    out = {}
    for name, (p, f) in {"sphere": (ico.vertices, ico.faces), "torus": (torus.vertices, torus.faces),
                         "scan": (noisy, ico.faces), "cad": (cad.vertices, cad.faces)}.items():
        p = np.asarray(p, float)
        f = np.asarray(f, np.int64)
        out[name] = Mesh(p, f, vertex_normals(p, f))
    return out


def sweep(*, quick: bool, progress=None) -> list[dict]:
    """One row per mesh x (max_chart_area, max_cost) setting."""
    from bumptool.unwrap import unwrap_mesh

    settings = [(0, 2.0), (32, 2.0)] if quick else [(0, 2.0), (8, 2.0), (16, 2.0), (24, 2.0), (32, 2.0), (64, 2.0),
                                                        (0, 1.0), (32, 1.0)]
    rows = []
    for name, mesh in bench_meshes(quick).items():
        area = 0.5 * np.linalg.norm(np.cross(mesh.positions[mesh.faces[:, 1]] - mesh.positions[mesh.faces[:, 0]],
                                             mesh.positions[mesh.faces[:, 2]] - mesh.positions[mesh.faces[:, 0]]),
                                    axis=1).sum()
        for k, cost in settings:
            _, r = unwrap_mesh(mesh, max_chart_area=(area / k if k else 0.0), max_cost=cost)
            label = ("area unlimited" if not k else f"area/{k}") + f", cost {cost:g}"
            rows.append({"series": name, "setting": label, "triangles": mesh.face_count, "seconds": r["seconds"],
                         "error": 1.0 - r["utilisation"], "error_unit": "1 - utilisation",
                         "utilisation": r["utilisation"], "stretch_l2": r["stretch_l2"],
                         "stretch_linf": r["stretch_linf"], "charts": r["charts"], "flipped": r["flipped"],
                         "chart_area_divisor": k, "max_cost": cost})
            if progress:
                progress()
    return rows
