"""Mesh loading: formats, kept attributes, validation errors naming the file, --clean, normals."""

from __future__ import annotations

import numpy as np
import pytest

from bumptool.errors import BumptoolError
from bumptool.mesh_files import write_mesh
from bumptool.meshes import Mesh, load_mesh
from bumptool.vertex_normals import crease_normals, vertex_normals

QUAD_OBJ = """v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0.6 0.8
f 1/1/1 2/2/1 3/3/1
f 1/1/1 3/3/1 4/4/1
"""


def test_obj_keeps_file_normals_and_uvs(tmp_path):
    """Normals from the file are kept even when they differ from the face normals; UVs are v up."""
    p = tmp_path / "q.obj"
    p.write_text(QUAD_OBJ)
    m = load_mesh(p)
    assert m.notes["normals"] == "file"
    assert np.allclose(m.normals, [0, 0.6, 0.8])
    assert np.allclose(m.uvs[m.faces[0]], [[0, 0], [1, 0], [1, 1]])


@pytest.mark.parametrize("ext", [".glb", ".gltf", ".obj", ".ply"])
def test_roundtrip_formats(tmp_path, ext):
    """Writing and re-reading keeps positions, faces, UVs (v up) and normals."""
    m = load_mesh("samples/meshes/crate.glb")
    out = tmp_path / f"c{ext}"
    write_mesh(m, out)
    if ext in (".glb", ".gltf"):
        from oracles import assert_valid_gltf

        assert_valid_gltf(out)
    back = load_mesh(out)
    assert back.face_count == m.face_count
    assert np.allclose(back.positions[back.faces], m.positions[m.faces], atol=1e-6)
    assert np.allclose(back.uvs[back.faces], m.uvs[m.faces], atol=1e-6)
    assert np.allclose(back.normals[back.faces], m.normals[m.faces], atol=1e-6)


def test_stl_and_off(tmp_path):
    """STL and OFF load; missing normals are computed (angle-weighted)."""
    import trimesh

    box = trimesh.creation.box()
    for ext in (".stl", ".off"):
        p = tmp_path / f"b{ext}"
        box.export(p)
        m = load_mesh(p)
        assert m.face_count == 12 and m.notes["normals"] == "computed" and m.uvs is None
        assert np.allclose(np.linalg.norm(m.normals, axis=1), 1)


@pytest.mark.parametrize("name,text,message", [
    ("empty.obj", "", "no faces"),
    ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
    ("nan.off", "OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n", "not finite"),
    ("range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "range"),
    ("garbage.ply", "this is not a ply file\n", "cannot read"),
    ("mesh.xyz3", "1 2 3\n", "unsupported mesh format"),
])
def test_bad_inputs_one_line_error(tmp_path, cli, name, text, message):
    """Each bad mesh is exit 1 with one stderr line naming the file and the problem, and no output."""
    p = tmp_path / name
    p.write_text(text)
    out = tmp_path / "out.glb"
    r = cli("unwrap", p, "-o", out)
    assert r.code == 1
    assert r.err.count("\n") == 1 and name in r.err and message in r.err, r.err
    assert not out.exists()
    with pytest.raises(BumptoolError, match=message):
        load_mesh(p)


def test_missing_file(tmp_path):
    """A missing file is a BumptoolError naming it."""
    with pytest.raises(BumptoolError, match="no such file") as e:
        load_mesh(tmp_path / "nope.obj")
    assert "nope.obj" in str(e.value)


def test_clean_reports_what_it_removed(tmp_path):
    """--clean merges a duplicated vertex, drops a duplicate, a zero-area face and an unreferenced vertex."""
    p = tmp_path / "dirty.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 1 0 0\nv 5 5 5\nv 2 2 0\n"
                 "f 1 2 3\nf 1 3 4\nf 1 3 4\nf 5 3 1\nf 1 2 7\n")
    m = load_mesh(p, clean=True)
    c = m.notes["clean"]
    assert c["merged_vertices"] == 1 and c["duplicate_faces"] >= 1 and c["unreferenced_vertices"] >= 1
    assert c["zero_area_faces"] + c["duplicate_faces"] >= 2
    assert m.face_count == 3


def test_clean_keeps_uv_seams():
    """Merging close vertices never welds a UV seam: the crate keeps all its UVs per corner."""
    m = load_mesh("samples/meshes/crate.glb", clean=True)
    ref = load_mesh("samples/meshes/crate.glb")
    assert m.face_count == 12
    got = {tuple(np.round(np.concatenate([m.positions[i], m.uvs[i]]), 6)) for i in m.faces.ravel()}
    want = {tuple(np.round(np.concatenate([ref.positions[i], ref.uvs[i]]), 6)) for i in ref.faces.ravel()}
    assert got == want


def test_angle_weighting_ignores_triangulation():
    """A vertex's normal does not change when one of its faces is split into two (angle weighting)."""
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0.5, 0.0]], float)
    f1 = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2]])
    f2 = np.array([[0, 2, 4], [0, 4, 1], [0, 1, 3], [0, 3, 2]])
    assert np.allclose(vertex_normals(p, f1)[0], vertex_normals(p, f2)[0], atol=1e-12)
    assert np.allclose(vertex_normals(p, f1)[0], -np.ones(3) / np.sqrt(3))


def test_crease_angle_splits_box():
    """With a 30 degree crease a cube gets 24 vertices with axis-aligned normals; smooth keeps 8."""
    import trimesh

    box = trimesh.creation.box()
    corner_v, normals, src = crease_normals(np.asarray(box.vertices), np.asarray(box.faces), crease_angle=30)
    assert len(normals) == 24 and len(src) == 24
    assert np.allclose(np.abs(normals).max(axis=1), 1)
    m = load_mesh_from(box, crease=None)
    assert m.vertex_count == 8


def load_mesh_from(tm, crease):
    from bumptool.meshes import with_computed_normals

    return with_computed_normals(Mesh(np.asarray(tm.vertices, float), np.asarray(tm.faces, np.int64)),
                                 crease_angle=crease)


def test_non_manifold_accepted(tmp_path, cli):
    """Three triangles on one edge (non-manifold) are accepted: tangents finite, glTF valid (documented)."""
    from oracles import assert_valid_gltf

    p = tmp_path / "fin.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nvt 0 0\nvt 1 0\nvt 0 1\nvt 0 1\nvt 1 1\n"
                 "f 1/1 2/2 3/3\nf 2/2 1/1 4/4\nf 1/1 2/2 5/5\n")
    out = tmp_path / "fin.glb"
    r = cli("tangents", p, "-o", out)
    assert r.code == 0, r.err
    assert_valid_gltf(out)


def test_tangents_without_uvs_suggests_unwrap(tmp_path, cli):
    """tangents on a mesh without UVs: one-line error suggesting `bumptool unwrap`; --unwrap does both."""
    out = tmp_path / "p.glb"
    r = cli("tangents", "samples/meshes/pillar.obj", "-o", out)
    assert r.code == 1 and "bumptool unwrap" in r.err and "pillar.obj" in r.err and not out.exists()
    r = cli("tangents", "samples/meshes/pillar.obj", "-o", out, "--unwrap", "--json")
    assert r.code == 0, r.err
    from oracles import assert_valid_gltf

    assert_valid_gltf(out)


def test_validate_mesh_out_of_range_and_nan_uvs():
    """validate_mesh rejects indices past the vertex count and non-finite UVs, naming the path."""
    from bumptool.meshes import validate_mesh

    pos = np.eye(3)
    with pytest.raises(BumptoolError, match="out of range: found 0..5") as e:
        validate_mesh(Mesh(pos, np.array([[0, 1, 5]])), "m.obj")
    assert str(e.value).startswith("m.obj:")
    with pytest.raises(BumptoolError, match="uvs contain non-finite"):
        validate_mesh(Mesh(pos, np.array([[0, 1, 2]]), uvs=np.array([[0, 0], [1, np.nan], [0, 1]])), "m.obj")


def test_all_degenerate_uvs_documented_repair(tmp_path, cli):
    """All UVs equal: tangents still succeed (fallback tangents, a warning), glTF valid, no NaN."""
    from oracles import assert_valid_gltf
    from test_gltf import accessor, read_gltf

    p = tmp_path / "flatuv.obj"
    p.write_text(QUAD_OBJ.replace("vt 1 0", "vt 0 0").replace("vt 1 1", "vt 0 0").replace("vt 0 1", "vt 0 0"))
    out = tmp_path / "flatuv.glb"
    r = cli("tangents", p, "-o", out)
    assert r.code == 0 and "fallback tangent" in r.err
    assert_valid_gltf(out)
    doc, blob = read_gltf(out)
    t = accessor(doc, blob, doc["meshes"][0]["primitives"][0]["attributes"]["TANGENT"])
    assert np.isfinite(t).all() and set(np.unique(t[:, 3])) <= {-1.0, 1.0}


def test_gltf_node_transform_applied(tmp_path):
    """A glTF node matrix (rotation + non-uniform scale + translation) moves positions and normals."""
    import json

    from bumptool.gltf import build_gltf, save_gltf

    m = load_mesh("samples/meshes/crate.glb")
    doc, blob = build_gltf(m.positions, m.faces, normals=m.normals)
    c, s = np.cos(0.5), np.sin(0.5)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([2.0, 1.0, 0.5])
    mat = np.eye(4)
    mat[:3, :3] = rot
    mat[:3, 3] = (1, 2, 3)
    doc["nodes"][0]["matrix"] = [float(x) for x in mat.T.ravel()]  # glTF: column-major
    out = tmp_path / "moved.gltf"
    save_gltf(out, json.loads(json.dumps(doc)), blob)
    back = load_mesh(out)
    assert np.allclose(back.positions, m.positions @ rot.T + (1, 2, 3), atol=1e-6)
    want = m.normals @ np.linalg.inv(rot)
    want /= np.linalg.norm(want, axis=1, keepdims=True)
    assert np.allclose(back.normals, want, atol=1e-6)


# ---------------------------------------------------------------- stored tangents

def _mirrored_strip_mesh():
    """u = |x| mirrored at x = 0 on a bumpy strip, normals computed, tangents by mesh_with_tangents (seam split)."""
    from bumptool.tangents import mesh_with_tangents

    xs, ys = np.linspace(-1, 1, 9), np.linspace(0, 1, 5)
    X, Y = np.meshgrid(xs, ys)
    pos = np.column_stack([X.ravel(), Y.ravel(), 0.1 * np.sin(3 * X.ravel()) * np.cos(2 * Y.ravel())])
    idx = np.arange(X.size).reshape(X.shape)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)
    uv = np.column_stack([np.abs(pos[:, 0]), pos[:, 1]])
    mesh, _ = mesh_with_tangents(Mesh(pos, faces, vertex_normals(pos, faces), uv, source="strip.obj"))
    return mesh


@pytest.mark.parametrize("ext", [".glb", ".gltf", ".ply"])
def test_stored_tangents_read_in_vertex_order(tmp_path, ext):
    """glTF TANGENT and PLY tx ty tz tw come back exactly as written (float32), in the mesh's vertex order."""
    mesh = _mirrored_strip_mesh()
    out = tmp_path / f"s{ext}"
    write_mesh(mesh, out, force_tangents=True)
    back = load_mesh(out)
    assert back.notes.get("file_tangents") == "read"
    assert np.array_equal(back.positions, mesh.positions.astype(np.float32).astype(np.float64))
    assert np.array_equal(back.tangents, mesh.tangents.astype(np.float32).astype(np.float64))
    assert (back.tangents[:, 3] == -1).any() and (back.tangents[:, 3] == 1).any()


def test_files_without_tangents_have_none(tmp_path):
    """OBJ, a glTF without TANGENT and a PLY without tx..tw load with tangents None."""
    for src in ("samples/meshes/crate.glb", "samples/meshes/wall.obj", "samples/meshes/rock.ply"):
        assert load_mesh(src).tangents is None


def _two_node_gltf(tmp_path, mesh, matrices, *, tangent_on_second=True):
    """A .gltf whose mesh has two primitives (the same arrays), one node per 4x4 matrix, textured so UVs load."""
    import copy
    import json

    from bumptool.gltf import MaterialSpec, build_gltf, save_gltf
    from bumptool.mesh_files import checker_texture

    doc, blob = build_gltf(mesh.positions, mesh.faces, normals=mesh.normals, uvs=mesh.uvs, tangents=mesh.tangents,
                           force_tangents=True, material=MaterialSpec(base_color=checker_texture()))
    second = copy.deepcopy(doc["meshes"][0]["primitives"][0])
    if not tangent_on_second:
        del second["attributes"]["TANGENT"]
    doc["meshes"][0]["primitives"].append(second)
    doc["nodes"] = [{"mesh": 0, "matrix": [float(x) for x in np.asarray(m).T.ravel()]} for m in matrices]
    doc["scenes"] = [{"nodes": list(range(len(matrices)))}]
    out = tmp_path / "two.gltf"
    save_gltf(out, json.loads(json.dumps(doc)), blob)
    return out


def test_tangents_under_node_transforms_and_mirroring(tmp_path):
    """Nodes (rotation + scale, and a mirror): xyz follow the transform, w flips under det < 0 with the
    faces' winding, and the stored frames equal tangents recomputed from the transformed mesh."""
    from bumptool.tangents import mesh_with_tangents, tangents_are_good

    mesh = _mirrored_strip_mesh()
    c, s = np.cos(0.4), np.sin(0.4)
    rot = np.eye(4)
    rot[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) * 2.0
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
    mirror[:3, 3] = (5, 0, 0)
    back = load_mesh(_two_node_gltf(tmp_path, mesh, [rot, mirror]))
    assert back.tangents is not None and back.notes["file_tangents"] == "read"
    assert back.notes.get("mirrored_nodes") == 2  # two primitives under the mirroring node
    n = mesh.vertex_count
    assert back.vertex_count == 4 * n
    p32 = mesh.positions.astype(np.float32).astype(np.float64)
    t32 = mesh.tangents.astype(np.float32).astype(np.float64)
    seen = []
    for k in range(4):  # blocks come in trimesh's node order: identify each block's node by its positions
        block = slice(k * n, (k + 1) * n)
        m = next(m for m in (rot, mirror) if np.allclose(back.positions[block], p32 @ m[:3, :3].T + m[:3, 3]))
        seen.append(m is mirror)
        want = t32[:, :3] @ m[:3, :3].T
        want *= (np.linalg.norm(t32[:, :3], axis=1) / np.linalg.norm(want, axis=1))[:, None]
        assert np.allclose(back.tangents[block, :3], want, atol=1e-12)
        assert np.array_equal(back.tangents[block, 3], t32[:, 3] * np.sign(np.linalg.det(m[:3, :3])))
        faces = back.faces[k * mesh.face_count:(k + 1) * mesh.face_count] - k * n
        assert np.array_equal(faces, mesh.faces[:, [0, 2, 1]] if m is mirror else mesh.faces)
    assert sorted(seen) == [False, False, True, True]
    ok, why = tangents_are_good(back)
    assert ok, why
    fresh, _ = mesh_with_tangents(Mesh(back.positions, back.faces, back.normals, back.uvs))
    assert fresh.vertex_count == back.vertex_count  # already split at the mirror: nothing to split
    assert np.array_equal(fresh.tangents[:, 3], back.tangents[:, 3])
    assert np.abs(fresh.tangents[:, :3] - back.tangents[:, :3]).max() < 1e-5


def test_tangents_on_some_primitives_only_are_dropped(tmp_path):
    """A mesh whose second primitive lacks TANGENT has no tangents, and the notes say why."""
    mesh = _mirrored_strip_mesh()
    out = _two_node_gltf(tmp_path, mesh, [np.eye(4)], tangent_on_second=False)
    back = load_mesh(out)
    assert back.tangents is None and "only some parts" in back.notes["file_tangents"]


def test_unwrap_skip_carries_good_tangents_and_drops_bad(tmp_path):
    """`unwrap` of a mesh that has UVs: good stored tangents reach a PLY output; NaN ones are left out, with a
    warning."""
    import math

    from bumptool.mesh_files import unwrap_file

    mesh = _mirrored_strip_mesh()
    src = tmp_path / "s.ply"
    write_mesh(mesh, src)
    res = unwrap_file(src, tmp_path / "u.ply")
    assert res["skipped"] and np.array_equal(load_mesh(tmp_path / "u.ply").tangents, load_mesh(src).tangents)
    mesh.tangents[2, 1] = math.nan
    write_mesh(mesh, src)
    assert not np.isfinite(load_mesh(src).tangents).all()  # loading keeps them as stored
    res = unwrap_file(src, tmp_path / "u2.glb")
    assert any("left out" in w and "not finite" in w for w in res["warnings"])
    assert load_mesh(tmp_path / "u2.glb").tangents is None


def test_gltf_part_materials_recorded(tmp_path):
    """A GLB whose two primitives use two materials records each part's material index; one material records none."""
    from bumptool.gltf import MaterialSpec, write_gltf

    quad = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    m = Mesh(np.concatenate([quad, quad + [2, 0, 0]]), np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]))
    two = tmp_path / "two.glb"
    write_gltf(m, two, materials=[MaterialSpec(name="A"), MaterialSpec(name="B", base_color_factor=(0, 0, 1, 1))],
               face_material=np.array([1, 1, 0, 0]))
    back = load_mesh(two)
    # the writer orders primitives by material: A (faces 2-3) comes first
    assert back.material["part_materials"] == [0, 1] and back.parts.tolist() == [0, 0, 1, 1]
    assert back.material["name"] == "A"
    assert np.allclose(back.positions[back.faces[:2]], m.positions[m.faces[2:]])
    one = tmp_path / "one.glb"
    write_gltf(m, one, material=MaterialSpec(name="A"))
    assert "part_materials" not in load_mesh(one).material
