"""UV unwrap: xatlas results are sound (no flips, aspect kept, nothing dropped) and the stats are right."""

from __future__ import annotations

import numpy as np
import pytest

from bumptool.meshes import Mesh, load_mesh
from bumptool.unwrap import unwrap_mesh, uv_stats
from bumptool.vertex_normals import vertex_normals


def tri_mesh(tm):
    p, f = np.asarray(tm.vertices, float), np.asarray(tm.faces, np.int64)
    return Mesh(p, f, vertex_normals(p, f))


def test_uv_stats_analytic():
    """Identity map: stretch 1; u = 2x, v = y: L2 = sqrt(1.25) and Linf = sqrt(2) after area normalisation."""
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    s = uv_stats(p, p[:, :2], f)
    assert s["flipped"] == 0 and s["zero_area"] == 0
    assert s["stretch_l2"] == pytest.approx(1.0) and s["stretch_linf"] == pytest.approx(1.0)
    s = uv_stats(p, p[:, :2] * [2, 1], f)
    assert s["stretch_l2"] == pytest.approx(np.sqrt(1.25)) and s["stretch_linf"] == pytest.approx(np.sqrt(2))
    s = uv_stats(p, p[:, :2] * [-1, 1], f)
    assert s["flipped"] == 2
    s = uv_stats(p, np.zeros((4, 2)), f)
    assert s["zero_area"] == 2


def test_unwrap_sphere_sound():
    """Icosphere: no flipped or zero-area UV triangles, UVs in [0, 1], every face kept on its positions."""
    import trimesh

    m = tri_mesh(trimesh.creation.icosphere(subdivisions=2))
    out, r = unwrap_mesh(m)
    assert r["flipped"] == 0 and r["zero_area"] == 0 and r["degenerate_faces"] == 0
    assert out.face_count == m.face_count and r["vertices_out"] >= r["vertices_in"]
    assert out.uvs.min() >= 0 and out.uvs.max() <= 1
    assert np.allclose(out.positions[out.faces], m.positions[m.faces])
    assert 0.3 < r["utilisation"] <= 1 and 1 <= r["stretch_l2"] < 1.1 and r["charts"] >= 1
    s = uv_stats(out.positions, out.uvs, out.faces)
    assert s["stretch_l2"] == pytest.approx(r["stretch_l2"])


def test_non_square_atlas_keeps_aspect():
    """A long box packs into a non-square atlas; the per-axis normalisation is undone (stretch ~ 1)."""
    import trimesh

    m = tri_mesh(trimesh.creation.box(extents=(12.0, 1.0, 1.0)))
    out, r = unwrap_mesh(m, max_chart_area=0.0)
    assert r["width"] != r["height"]
    assert r["stretch_linf"] < 1.02 and r["flipped"] == 0
    assert max(out.uvs.max(axis=0)) <= 1.0 and min(out.uvs.max(axis=0)) < 0.9


def test_degenerate_faces_kept():
    """Zero-area faces are neither dropped nor given out-of-range indices."""
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [3, 0, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 5], [4, 4, 5]])
    out, r = unwrap_mesh(Mesh(p, f, vertex_normals(p, f)))
    assert out.face_count == 4 and out.faces.max() < out.vertex_count
    assert np.allclose(out.positions[out.faces], p[f])
    assert r["zero_area"] >= 2 and r["flipped"] == 0


def test_parts_unwrapped_separately():
    """Two disjoint boxes are two xatlas meshes packed into one atlas."""
    import trimesh

    a = trimesh.creation.box()
    b = trimesh.creation.box()
    b.apply_translation([3, 0, 0])
    m = tri_mesh(trimesh.util.concatenate([a, b]))
    out, r = unwrap_mesh(m)
    assert r["parts"] == 2 and r["atlases"] == 1 and out.face_count == 24 and r["flipped"] == 0


def test_cli_unwrap_and_skip(tmp_path, cli):
    """unwrap writes a validator-clean GLB; a mesh with UVs is passed through with a message; --force unwraps."""
    from oracles import assert_valid_gltf

    out = tmp_path / "pillar.glb"
    r = cli("unwrap", "samples/meshes/pillar.obj", "-o", out, "--padding", "4", "--json")
    assert r.code == 0, r.err
    assert_valid_gltf(out)
    assert load_mesh(out).uvs is not None
    out2 = tmp_path / "wall.obj"
    r = cli("unwrap", "samples/meshes/wall.obj", "-o", out2)
    assert r.code == 0 and "skipped" in r.err and out2.exists()
    assert np.allclose(load_mesh(out2).uvs, load_mesh("samples/meshes/wall.obj").uvs)
    r = cli("unwrap", "samples/meshes/wall.obj", "-o", out2, "--force", "--json")
    assert r.code == 0 and '"skipped": false' in r.out


def test_invalid_faces_replaced():
    """Faces xatlas marks 0xFFFFFFFF keep their original vertices, with zero-area UVs, none dropped."""
    from bumptool.unwrap import INVALID, replace_invalid_faces

    idx = np.array([[0, 1, 2], [INVALID, INVALID, INVALID], [2, 1, INVALID]], dtype=np.int64)
    uv = np.array([[0.1, 0.1], [0.9, 0.1], [0.5, 0.9]])
    src = np.array([10, 11, 12])
    original = np.array([[10, 11, 12], [13, 14, 15], [12, 11, 16]])
    idx2, uv2, src2, n = replace_invalid_faces(idx, uv, src, original)
    assert n == 2 and (idx2 != INVALID).all() and idx2.max() < len(src2)
    assert (src2[idx2] == original).all()
    assert np.allclose(uv2[idx2[1:]], 0) and np.allclose(uv2[idx2[0]], uv)


def test_unwrap_deterministic_with_parts():
    """Three separate parts unwrapped twice give identical UVs and faces (xatlas threads or not)."""
    import trimesh

    parts = []
    for k in range(3):
        s = trimesh.creation.icosphere(subdivisions=2)
        s.apply_translation([3.0 * k, 0, 0])
        parts.append(s)
    m = tri_mesh(trimesh.util.concatenate(parts))
    a, ra = unwrap_mesh(m)
    b, _ = unwrap_mesh(m)
    assert ra["parts"] == 3
    assert a.uvs.tobytes() == b.uvs.tobytes() and a.faces.tobytes() == b.faces.tobytes()
