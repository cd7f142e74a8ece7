"""gltf.unwrap_op: every primitive of a glTF unwrapped in one parallel pass, as if one after the other,
reported once per file."""

from __future__ import annotations

import json

import numpy as np
import trimesh

from bumptool.gltf import unwrap_op


def _many_primitives(path, count: int = 5) -> None:
    """A GLB of ``count`` meshes of one primitive each (icospheres and boxes of several sizes), no UVs."""
    scene = trimesh.Scene()
    for k in range(count):
        shape = trimesh.creation.icosphere(subdivisions=2, radius=0.003 * (k + 1)) if k % 2 == 0 \
            else trimesh.creation.box(extents=(0.004 * (k + 1), 0.002, 0.003))
        shape.apply_translation((0.02 * k, 0.0, 0.0))
        scene.add_geometry(shape, geom_name=f"part{k}")
    path.write_bytes(scene.export(file_type="glb"))


def test_parallel_pass_equals_one_after_the_other(tmp_path, cli, monkeypatch):
    """The file written with the primitives unwrapped in forked workers is byte-identical to the one
    written with each unwrapped in turn in this process; one summary line names the 5 primitives."""
    src = tmp_path / "parts.glb"
    _many_primitives(src)
    r = cli("unwrap", str(src), "-o", str(tmp_path / "parallel.glb"))
    assert r.code == 0, r.err
    lines = [line for line in r.out.splitlines() if "primitives, each its own square" in line]
    assert len(lines) == 1 and "5 primitives" in lines[0], r.out
    calls = []

    def one_after_the_other(function, jobs, **kwargs):
        calls.append(len(jobs))
        return [function(*job) for job in jobs]

    monkeypatch.setattr(unwrap_op, "run_forked", one_after_the_other)
    r = cli("unwrap", str(src), "-o", str(tmp_path / "serial.glb"))
    assert r.code == 0 and calls == [5]
    assert (tmp_path / "parallel.glb").read_bytes() == (tmp_path / "serial.glb").read_bytes()


def test_repeated_defects_are_one_warning_with_a_count():
    """Three primitives with flipped UV triangles give one line with the count and the total; one gives
    its own line."""
    reports = [{"mesh": k, "primitive": 0, "warnings": [], "unwrap": {"flipped": 2, "degenerate_faces": 0}}
               for k in range(3)]
    reports.append({"mesh": 3, "primitive": 0, "warnings": [], "unwrap": {"flipped": 0, "degenerate_faces": 4}})
    lines = unwrap_op._per_primitive_warnings(reports, "a.glb")
    assert lines == ["a.glb: 3 primitives: 6 UV triangles are flipped (mirrored) in all "
                     "(mesh 0 primitive 0, mesh 1 primitive 0, mesh 2 primitive 0)",
                     "a.glb: mesh 3 primitive 0: 4 faces could not be charted (degenerate) and got zero-area UVs"]
    assert all(len(rep["warnings"]) == 1 for rep in reports)  # each primitive's report still names its own


def test_unwrapped_uvs_are_finite_and_inside_the_square(tmp_path, cli):
    """Every primitive of the millimetre-scale asset gets finite TEXCOORD_0 in [0, 1] (--json report)."""
    src = tmp_path / "parts.glb"
    _many_primitives(src, 4)
    r = cli("unwrap", str(src), "-o", str(tmp_path / "out.glb"), "--json")
    assert r.code == 0, r.err
    report = json.loads(r.out.splitlines()[-1])
    prims = report["primitives"] if "primitives" in report else report["results"]["primitives"]
    assert sum(1 for p in prims if p["unwrapped"]) == 4
    from bumptool.gltf.reader import read_document

    doc = read_document(tmp_path / "out.glb")
    for mesh in doc.json["meshes"]:
        uv = doc.accessor(mesh["primitives"][0]["attributes"]["TEXCOORD_0"])
        assert np.isfinite(uv).all() and uv.min() >= 0.0 and uv.max() <= 1.0


def _spheres(path, moved: int | None = None, count: int = 3, only: int | None = None) -> None:
    """A GLB of ``count`` UV spheres (1 mm radius, one mesh and primitive each, no UVs) 5 mm apart; sphere
    ``moved`` has one vertex pushed out by 5 % of the radius; ``only``: that sphere alone, where it is."""
    scene = trimesh.Scene()
    for k in range(count) if only is None else (only,):
        sphere = trimesh.creation.uv_sphere(radius=1.0, count=[16, 16])
        sphere.apply_scale(0.001)
        if k == moved:
            v = sphere.vertices.copy()
            v[40] *= 1.05
            sphere.vertices = v
        sphere.apply_translation((0.005 * k, 0.0, 0.0))
        scene.add_geometry(sphere, geom_name=f"sphere{k}")
    path.write_bytes(scene.export(file_type="glb"))


def _texcoords(path) -> list[tuple[np.ndarray, np.ndarray]]:
    """(TEXCOORD_0, triangles) of every mesh's first primitive, as written."""
    from bumptool.gltf.document import primitive_triangles
    from bumptool.gltf.reader import read_document

    doc = read_document(path)
    return [(doc.accessor(m["primitives"][0]["attributes"]["TEXCOORD_0"]), primitive_triangles(doc, m["primitives"][0]))
            for m in doc.json["meshes"]]


def _json_primitives(out: str) -> list[dict]:
    report = json.loads(out.splitlines()[-1])
    return report["results"]["primitives"]


def test_repeated_geometry_is_charted_once_with_the_uvs_of_charting_it_alone(tmp_path, cli, monkeypatch):
    """Three translated copies of one sphere: one unwrap job; every copy's UVs and triangles equal those of
    the first sphere unwrapped alone; the report names the charted one; the file is valid glTF and the
    same bytes on a second run; the summary says it once."""
    from oracles import assert_valid_gltf

    src, alone = tmp_path / "spheres.glb", tmp_path / "one.glb"
    _spheres(src)
    _spheres(alone, count=1)
    jobs = []
    real = unwrap_op.run_forked

    def counting(function, job_list, **kwargs):
        jobs.append(len(job_list))
        return real(function, job_list, **kwargs)

    monkeypatch.setattr(unwrap_op, "run_forked", counting)
    r = cli("unwrap", str(src), "-o", str(tmp_path / "out.glb"), "--json")
    assert r.code == 0, r.err
    assert jobs == []  # one primitive left to chart: no fork
    prims = _json_primitives(r.out)
    assert [p.get("charted_like") for p in prims] == [None, {"mesh": 0, "primitive": 0}, {"mesh": 0, "primitive": 0}]
    assert all(p["unwrapped"] for p in prims)
    assert [p["unwrap"]["flipped"] for p in prims] == [0, 0, 0]
    assert cli("unwrap", str(alone), "-o", str(tmp_path / "one_out.glb")).code == 0
    (uv_alone, tri_alone), = _texcoords(tmp_path / "one_out.glb")
    for uv, tri in _texcoords(tmp_path / "out.glb"):
        assert np.array_equal(uv, uv_alone) and np.array_equal(tri, tri_alone)
    assert_valid_gltf(tmp_path / "out.glb", uvs_without_texture=True)
    r2 = cli("unwrap", str(src), "-o", str(tmp_path / "again.glb"))
    assert r2.code == 0, r2.err
    assert (tmp_path / "again.glb").read_bytes() == (tmp_path / "out.glb").read_bytes()
    lines = [line for line in r2.out.splitlines() if line.strip()]
    assert len(lines) == 1 and "3 primitives" in lines[0] and "2 repeat an earlier one's geometry" in lines[0], r2.out


def test_a_primitive_differing_by_one_vertex_is_charted_on_its_own(tmp_path, cli, monkeypatch):
    """Sphere 1 has one vertex moved: it is charted itself (two jobs: spheres 0 and 1), its UVs equal its
    own unwrap alone, and sphere 2 (a copy of 0) is the only one charted like another."""
    src = tmp_path / "spheres.glb"
    _spheres(src, moved=1)
    jobs = []

    def one_after_the_other(function, job_list, **kwargs):
        jobs.append(len(job_list))
        return [function(*job) for job in job_list]

    monkeypatch.setattr(unwrap_op, "run_forked", one_after_the_other)
    r = cli("unwrap", str(src), "-o", str(tmp_path / "out.glb"), "--json")
    assert r.code == 0, r.err
    assert jobs == [2]
    assert [p.get("charted_like") for p in _json_primitives(r.out)] == [None, None, {"mesh": 0, "primitive": 0}]
    got = _texcoords(tmp_path / "out.glb")
    assert np.array_equal(got[0][0], got[2][0]) and not (got[0][0].shape == got[1][0].shape
                                                         and np.array_equal(got[0][0], got[1][0]))
    _spheres(tmp_path / "moved.glb", moved=1, only=1)
    assert cli("unwrap", str(tmp_path / "moved.glb"), "-o", str(tmp_path / "moved_out.glb")).code == 0
    (uv_alone, tri_alone), = _texcoords(tmp_path / "moved_out.glb")
    assert np.array_equal(got[1][0], uv_alone) and np.array_equal(got[1][1], tri_alone)


def test_primitives_sharing_accessors_are_charted_once(tmp_path, cli):
    """Mesh 1's primitive uses mesh 0's POSITION and indices accessors: it takes mesh 0's UVs,
    and both primitives get their own valid accessors (copy on write)."""
    from oracles import assert_valid_gltf

    from bumptool.gltf.reader import read_document
    from bumptool.gltf.writer import write_document

    _spheres(tmp_path / "two.glb", moved=1, count=2)
    doc = read_document(tmp_path / "two.glb")
    first, second = (m["primitives"][0] for m in doc.json["meshes"])
    assert first["indices"] == second["indices"]  # trimesh writes equal index arrays once
    assert second["attributes"]["POSITION"] == len(doc.json["accessors"]) - 1
    doc.json["accessors"].pop()  # no accessor is left unused (its view is dropped by the writer)
    second["attributes"] = dict(first["attributes"])
    write_document(doc, tmp_path / "shared.glb")
    r = cli("unwrap", str(tmp_path / "shared.glb"), "-o", str(tmp_path / "out.glb"), "--json")
    assert r.code == 0, r.err
    assert [p.get("charted_like") for p in _json_primitives(r.out)] == [None, {"mesh": 0, "primitive": 0}]
    (uv0, tri0), (uv1, tri1) = _texcoords(tmp_path / "out.glb")
    assert np.array_equal(uv0, uv1) and np.array_equal(tri0, tri1)
    assert_valid_gltf(tmp_path / "out.glb", uvs_without_texture=True)


def test_repeat_of_compares_shape_up_to_a_translation():
    """repeat_of: a translated copy repeats; a copy with one vertex moved by 1e-3 of the size, other
    faces, other normals or no normals does not; a later copy points at the first charted one."""
    from bumptool.triangle_mesh import Mesh

    sphere = trimesh.creation.uv_sphere(radius=0.002, count=[8, 8])
    p, f = np.asarray(sphere.vertices), np.asarray(sphere.faces, np.int64)
    n = np.asarray(sphere.vertex_normals)
    moved = p.copy()
    moved[5] += 0.004 * 1e-3
    bent = n.copy()
    bent[3] = -bent[3]
    meshes = [Mesh(p, f, n), Mesh(p + (0.01, 0.0, 0.0), f, n), Mesh(moved, f, n), Mesh(p, f[:, [0, 2, 1]], n),
              Mesh(p, f, bent), Mesh(p, f, None), Mesh(p - (0.0, 3.0, 0.0), f, n), Mesh(moved + 1.0, f, n)]
    assert unwrap_op.repeat_of(meshes) == [None, 0, None, None, None, None, 0, 2]
