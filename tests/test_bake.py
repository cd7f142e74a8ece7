"""``bumptool bake``: HIGH detail baked into LOW's UV layout, checked against independent truths.

* consistency: a grid displaced by a known 16-bit height (HIGH) onto a flat quad (LOW) gives the
  height back to within one code, and the normal map of ``bumptool normal`` of that height;
* analytic: a bumpy sphere (exact normals) onto a coarse sphere with a mirrored UV island; the
  normal map, decoded by pypng and reconstructed with the TANGENT that ``low.glb`` carries (read
  with pygltflib, per pixel as docs/conventions.md says), is the analytic normal;
* determinism across runs and -j; one-line errors for bad inputs.
"""

from __future__ import annotations

import json
import struct

import numpy as np
import png  # pypng: a PNG decoder independent of OpenImageIO, which wrote the maps
import pytest

from bumptool.bake.shapes import (
    bumpy_normal,
    bumpy_radius,
    bumpy_sphere,
    height_grid,
    mirrored_sphere,
    unit_quad,
)
from bumptool.meshio import write_obj, write_ply

S = 0.05


def read_png(path) -> np.ndarray:
    """(H, W, C) integer codes, via pypng."""
    w, h, rows, info = png.Reader(filename=str(path)).read()
    planes = info["planes"]
    return np.array([np.asarray(r) for r in rows]).reshape(h, w, planes)


def decode_normal(codes: np.ndarray, bits: int = 16) -> np.ndarray:
    n = codes[..., :3].astype(np.float64) / ((1 << bits) - 1) * 2.0 - 1.0
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def angle_deg(a, b) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.einsum("...i,...i->...", a, b), -1.0, 1.0)))


def smooth_height(n: int) -> np.ndarray:
    """A smooth height in [0, 1] quantised to 16-bit codes, spanning all of them."""
    x = (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid(x, 1.0 - x)
    h = np.sin(2 * np.pi * 2 * X + 0.3) * np.cos(2 * np.pi * 1.5 * Y) + 0.4 * np.sin(2 * np.pi * (X + 2 * Y))
    h = (h - h.min()) / (h.max() - h.min())
    return np.rint(h * 65535).astype(np.uint16)


def read_glb(path):
    """POSITION, NORMAL, TANGENT, TEXCOORD_0 (converted to v up) and faces of a one-primitive GLB, via pygltflib."""
    import pygltflib

    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()
    prim = g.meshes[0].primitives[0]

    def accessor(i):
        a = g.accessors[i]
        view = g.bufferViews[a.bufferView]
        comps = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[a.type]
        fmt = {5126: "f", 5125: "I", 5123: "H"}[a.componentType]
        start = (view.byteOffset or 0) + (a.byteOffset or 0)
        n = a.count * comps
        data = struct.unpack_from(f"<{n}{fmt}", blob, start)
        return np.array(data, dtype=np.float64).reshape(a.count, comps)

    at = prim.attributes
    uv = accessor(at.TEXCOORD_0)
    uv[:, 1] = 1.0 - uv[:, 1]
    return (accessor(at.POSITION), accessor(at.NORMAL), accessor(at.TANGENT), uv,
            accessor(prim.indices).astype(np.int64).reshape(-1, 3))


def locate(uv, faces, points):
    """Independent UV point location: (face, l0, l1, l2) of each point in the first face containing it."""
    tri = uv[faces]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    face = np.full(len(points), -1)
    lam = np.zeros((len(points), 3))
    for f in np.flatnonzero(np.abs(area) > 1e-14):
        px = points[:, 0] - a[f, 0]
        py = points[:, 1] - a[f, 1]
        l1 = (px * (c[f, 1] - a[f, 1]) - py * (c[f, 0] - a[f, 0])) / area[f]
        l2 = ((b[f, 0] - a[f, 0]) * py - (b[f, 1] - a[f, 1]) * px) / area[f]
        inside = (l1 >= 0) & (l2 >= 0) & (l1 + l2 <= 1) & (face < 0)
        face[inside] = f
        lam[inside] = np.stack([1 - l1 - l2, l1, l2], 1)[inside]
    return face, lam


def viewer_normal(glb, face, lam, tangent_space):
    """The glTF viewer's per-pixel normal (docs/conventions.md), written here from the formula."""
    pos, nrm, tan, _uv, faces = glb
    f = faces[face]

    def interp(v):
        return np.einsum("si,sij->sj", lam, v[f])

    n = interp(nrm)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = interp(tan[:, :3])
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    w = np.sign(tan[f[:, 0], 3])
    b = np.cross(n, t) * w[:, None]
    out = tangent_space[:, 0:1] * t + tangent_space[:, 1:2] * b + tangent_space[:, 2:3] * n
    return out / np.linalg.norm(out, axis=1, keepdims=True), interp(pos), n


# --- (a) consistency: a displaced grid onto a flat quad ----------------------------------------------

@pytest.fixture(scope="module")
def flat_bake(tmp_path_factory):
    from bumptool.cli.main import main

    d = tmp_path_factory.mktemp("flat")
    n = 96
    codes = smooth_height(n)
    write_ply(height_grid(codes / 65535.0, S), d / "high.ply")
    write_obj(unit_quad(), d / "low.obj")
    assert main(["bake", str(d / "high.ply"), str(d / "low.obj"), "-o", str(d / "out"), "--size", str(n),
                 "--max-distance", "0.2", "--maps", "normal,height,mask"]) == 0
    return d, codes


def test_flat_height_is_recovered_within_one_code(flat_bake):
    from bumptool.images import read_image

    d, codes = flat_bake
    baked = read_png(d / "out" / "height.png")[..., 0].astype(np.float64)
    meta = read_image(d / "out" / "height.png").metadata
    depth, zero = float(meta["depth"]), float(meta["height_zero"])
    # back to model units with the recorded scale (the quad is 1 unit per UV unit): z = (h - h0) S'
    z = (baked / 65535.0 - zero) * depth
    truth = S * codes / 65535.0
    assert np.abs(z - truth).max() <= S / 65535.0
    # the recorded depth is the relief's true extent in UV units, and the codes come back as they were
    assert depth == pytest.approx(S * (codes.max() - codes.min()) / 65535.0, rel=1e-6)  # PLY stores float32
    assert np.array_equal(baked.astype(np.uint16), codes)
    assert (read_png(d / "out" / "mask.png") == 255).all()


def test_flat_normal_matches_bumptool_normal_of_the_height(flat_bake, cli):
    from bumptool.images import read_image

    d, _codes = flat_bake
    depth = float(read_image(d / "out" / "height.png").metadata["depth"])
    assert float(read_image(d / "out" / "normal.png").metadata["depth"]) == depth
    # `bumptool normal` of the baked height takes the depth it records (no --depth given)
    r = cli("normal", d / "out" / "height.png", "-o", d / "ref.png", "--edges", "clamp", "--json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["results"]["depth"] == depth
    baked = decode_normal(read_png(d / "out" / "normal.png"))
    ref = decode_normal(read_png(d / "ref.png"))
    err = angle_deg(baked, ref)[4:-4, 4:-4]
    assert err.mean() < 0.5 and np.percentile(err, 99) < 2.0, (err.mean(), np.percentile(err, 99))
    # and the normals are tilted (the test is not flat against flat): the relief slopes by several degrees
    assert angle_deg(ref, np.array([0.0, 0.0, 1.0]))[4:-4, 4:-4].mean() > 3.0


def test_pack_takes_the_baked_depth_as_it_is(flat_bake, cli):
    from bumptool.images import read_image

    d, _ = flat_bake
    depth = float(read_image(d / "out" / "height.png").metadata["depth"])
    r = cli("pack", d / "out" / "height.png", "--normal", d / "out" / "normal.png", "-o", d / "packed.png", "--json")
    assert r.code == 0, r.err
    rep = json.loads(r.out)
    assert rep["results"]["depth"] == depth and rep["warnings"] == []
    assert float(read_image(d / "packed.png").metadata["depth"]) == depth


def test_directx_flips_green_only(flat_bake, cli, tmp_path):
    d, _ = flat_bake
    r = cli("bake", d / "high.ply", d / "low.obj", "-o", tmp_path / "dx", "--size", "96", "--max-distance", "0.2",
            "--maps", "normal", "--convention", "directx")
    assert r.code == 0, r.err
    gl = read_png(d / "out" / "normal.png").astype(np.int64)
    dx = read_png(tmp_path / "dx" / "normal.png").astype(np.int64)
    assert np.array_equal(gl[..., [0, 2]], dx[..., [0, 2]])
    assert np.abs(gl[..., 1] + dx[..., 1] - 65535).max() <= 1


# --- (b) analytic: a bumpy sphere onto a coarse sphere with a mirrored island -------------------------

@pytest.fixture(scope="module")
def sphere_bake(tmp_path_factory):
    from bumptool.cli.main import main

    d = tmp_path_factory.mktemp("sphere")
    write_ply(bumpy_sphere(150, 300), d / "high.ply")
    write_obj(mirrored_sphere(12, 24), d / "low.obj")
    size = 256
    assert main(["bake", str(d / "high.ply"), str(d / "low.obj"), "-o", str(d / "out"), "--size", str(size),
                 "--max-distance", "0.1", "--maps", "normal,mask"]) == 0
    glb = read_glb(d / "out" / "low.glb")
    normal = decode_normal(read_png(d / "out" / "normal.png"))
    return d, size, glb, normal


def analytic_hit_normal(p, n):
    """Exact normal where the ray p + s n meets the bumpy sphere (fixed-point iteration on s)."""
    s = np.zeros(len(p))
    for _ in range(60):
        q = p + s[:, None] * n
        rq = np.linalg.norm(q, axis=1)
        s -= 0.9 * (rq - bumpy_radius(q / rq[:, None]))
    q = p + s[:, None] * n
    return bumpy_normal(q / np.linalg.norm(q, axis=1, keepdims=True))


def test_analytic_normal_through_the_gltf_tangent_frame(sphere_bake):
    _d, size, glb, normal = sphere_bake
    uv, faces = glb[3], glb[4]
    assert (glb[2][:, 3] < 0).any() and (glb[2][:, 3] > 0).any()  # a mirrored island, w = -1 there
    j, i = np.meshgrid(np.arange(size), np.arange(size))
    centres = np.stack([(j.ravel() + 0.5) / size, 1.0 - (i.ravel() + 0.5) / size], 1)
    face, lam = locate(uv, faces, centres)
    inside = face >= 0
    world, p, n = viewer_normal(glb, face[inside], lam[inside], normal.reshape(-1, 3)[inside])
    err = angle_deg(world, analytic_hit_normal(p, n))
    mirrored = glb[2][faces[face[inside], 0], 3] < 0
    assert err.mean() < 1.0 and err[mirrored].mean() < 1.0 and err[~mirrored].mean() < 1.0, err.mean()
    # the relief is real: the analytic normal is far from the LOW's
    assert angle_deg(analytic_hit_normal(p, n), n).mean() > 3.0


def bilinear(img, uv):
    h, w = img.shape[:2]
    x = uv[:, 0] * w - 0.5
    y = (1.0 - uv[:, 1]) * h - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]

    def at(r, c):
        return img[np.clip(r, 0, h - 1), np.clip(c, 0, w - 1)]

    v = (at(y0, x0) * (1 - fx) * (1 - fy) + at(y0, x0 + 1) * fx * (1 - fy) + at(y0 + 1, x0) * (1 - fx) * fy
         + at(y0 + 1, x0 + 1) * fx * fy)
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_no_seam_at_the_mirror_lines(sphere_bake):
    """Both sides of every UV seam (the mirror lines) shade the same: jump <= the interior's p99 error."""
    _d, size, glb, normal = sphere_bake
    pos, _nrm, _tan, uv, faces = glb
    key = np.round(pos, 5)
    edges = {}
    for f, tri in enumerate(faces):
        for k in range(3):
            a, b = tri[k], tri[(k + 1) % 3]
            e = tuple(sorted((tuple(key[a]), tuple(key[b]))))
            edges.setdefault(e, []).append((f, a, b))
    jumps = []
    for sides in edges.values():
        if len(sides) != 2:
            continue
        (f1, a1, b1), (f2, a2, b2) = sides
        if np.allclose(uv[a1], uv[b2]) and np.allclose(uv[b1], uv[a2]):
            continue  # same island
        if abs(pos[a1, 1]) > 0.9 or abs(pos[b1, 1]) > 0.9:
            continue  # the poles: the latitude-longitude tangents are singular there
        # the two faces run along the edge in opposite directions: a1 is at b2's position
        for frac in np.linspace(0.1, 0.9, 9):
            normals = []
            for f, start, end in ((f1, a1, b1), (f2, b2, a2)):
                lam = np.zeros((1, 3))
                lam[0, list(faces[f]).index(start)] = 1 - frac
                lam[0, list(faces[f]).index(end)] = frac
                point_uv = (1 - frac) * uv[start] + frac * uv[end]
                ts = bilinear(normal, point_uv[None])
                normals.append(viewer_normal(glb, np.array([f]), lam, ts)[0][0])
            jumps.append(angle_deg(normals[0], normals[1]))
    assert jumps
    j = np.array(jumps)
    j_u, j_v = np.meshgrid(np.arange(size), np.arange(size))
    centres = np.stack([(j_u.ravel() + 0.5) / size, 1.0 - (j_v.ravel() + 0.5) / size], 1)
    face, lam = locate(uv, faces, centres)
    inside = face >= 0
    world, p, n = viewer_normal(glb, face[inside], lam[inside], normal.reshape(-1, 3)[inside])
    p99 = np.percentile(angle_deg(world, analytic_hit_normal(p, n)), 99)
    assert j.max() <= p99, (j.max(), p99)


# --- (c) determinism ------------------------------------------------------------------------------

def test_byte_identical_across_runs_and_jobs(tmp_path, cli):
    write_ply(bumpy_sphere(60, 120), tmp_path / "high.ply")
    write_obj(mirrored_sphere(8, 16), tmp_path / "low.obj")
    outs = []
    for run, jobs in enumerate(("1", "2", "2")):
        out = tmp_path / f"out{run}"
        r = cli("bake", tmp_path / "high.ply", tmp_path / "low.obj", "-o", out, "--size", "64", "--samples", "3",
                "--maps", "normal,height,object-normal,ao,mask", "--ao-rays", "4", "-j", jobs, "--max-distance", "0.1")
        assert r.code == 0, r.err
        outs.append({p.name: p.read_bytes() for p in sorted(out.iterdir())})
    assert sorted(outs[0]) == ["ao.png", "height.png", "low.glb", "mask.png", "normal.png", "object_normal.png"]
    assert outs[0] == outs[1] == outs[2]


# --- faults: no UVs, misses, overlapping UVs ---------------------------------------------------------

def test_low_without_uvs_is_unwrapped_or_refused(tmp_path, cli):
    from bumptool.triangle_mesh import Mesh

    write_ply(bumpy_sphere(60, 120), tmp_path / "high.ply")
    low = mirrored_sphere(8, 16)
    write_obj(Mesh(low.positions, low.faces, low.normals), tmp_path / "low.obj")
    r = cli("bake", tmp_path / "high.ply", tmp_path / "low.obj", "-o", tmp_path / "never", "--unwrap", "never",
            "--size", "32")
    assert r.code == 1 and r.err.count("\n") == 1
    assert r.err.startswith(f"bumptool: error: {tmp_path / 'low.obj'}: LOW has no UVs")
    assert not (tmp_path / "never").exists()
    r = cli("bake", tmp_path / "high.ply", tmp_path / "low.obj", "-o", tmp_path / "auto", "--size", "64",
            "--max-distance", "0.1", "--json")
    assert r.code == 0, r.err
    rep = json.loads(r.out)
    assert rep["results"]["low"]["unwrapped"] is True and rep["results"]["bake"]["texels_missed"] == 0
    assert read_glb(tmp_path / "auto" / "low.glb")[3].shape[1] == 2  # the unwrapped LOW, with its UVs


def test_high_that_does_not_enclose_low_warns_with_the_miss_share(tmp_path, cli):
    write_ply(bumpy_sphere(60, 120), tmp_path / "high.ply")
    low = mirrored_sphere(8, 16)
    low.positions = low.positions * np.array([1.0, 1.3, 1.0])  # poles poke out of HIGH by 0.3
    low.normals = None
    write_obj(low, tmp_path / "low.obj")
    r = cli("bake", tmp_path / "high.ply", tmp_path / "low.obj", "-o", tmp_path / "out", "--size", "64",
            "--max-distance", "0.05", "--json")
    assert r.code == 0, r.err
    b = json.loads(r.out)["results"]["bake"]
    assert 0 < b["miss_share"] < 1 and b["texels_missed"] > 0
    assert f"{b['miss_share']:.2%} of the baked texels" in r.err and "does not enclose" in r.err
    mask = read_png(tmp_path / "out" / "mask.png")[..., 0]
    assert (mask == 0).sum() >= b["texels_missed"]


def test_overlapping_mirrored_uvs_bake_both_halves(tmp_path, cli):
    """Two quads mirrored about x = 0 share one UV square (the second mirrored, w = -1); the HIGH is
    symmetric, so the one normal map must shade both halves with the HIGH's normal."""
    from bumptool.triangle_mesh import Mesh

    n = 64
    x = (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid(x, 1.0 - x)
    h = 0.5 + 0.5 * np.sin(2 * np.pi * X) * np.cos(2 * np.pi * Y)
    right = height_grid(h, S)
    left_pos = right.positions * np.array([-1.0, 1.0, 1.0])
    high = Mesh(np.concatenate([right.positions, left_pos]),
                np.concatenate([right.faces, right.faces[:, [0, 2, 1]] + len(right.positions)]))
    write_ply(high, tmp_path / "high.ply")
    q = unit_quad()
    low = Mesh(np.concatenate([q.positions, q.positions * np.array([-1.0, 1.0, 1.0])]),
               np.concatenate([q.faces, q.faces[:, [0, 2, 1]] + 4]), np.tile([0.0, 0.0, 1.0], (8, 1)),
               np.concatenate([q.uvs, q.uvs]))
    write_obj(low, tmp_path / "low.obj")
    r = cli("bake", tmp_path / "high.ply", tmp_path / "low.obj", "-o", tmp_path / "out", "--size", str(n),
            "--max-distance", "0.2", "--maps", "normal")
    assert r.code == 0, r.err
    glb = read_glb(tmp_path / "out" / "low.glb")
    normal = decode_normal(read_png(tmp_path / "out" / "normal.png"))
    assert set(np.sign(glb[2][:, 3])) == {-1.0, 1.0}
    # exact HIGH normals at texel centres from the height: n = normalize(-S dh/dx, -S dh/dy, 1), mirrored in x
    dhx = np.cos(2 * np.pi * X) * np.cos(2 * np.pi * Y) * np.pi
    dhy = -np.sin(2 * np.pi * X) * np.sin(2 * np.pi * Y) * np.pi
    truth = np.stack([-S * dhx, -S * dhy, np.ones_like(X)], -1)
    truth /= np.linalg.norm(truth, axis=-1, keepdims=True)
    pos, _, _, uv, faces = glb
    centres = np.stack([X.ravel(), Y.ravel()], 1)
    centre_x = pos[faces].mean(axis=1)[:, 0]
    for side, mirror in ((centre_x > 0, 1.0), (centre_x < 0, -1.0)):
        sub = faces[side]
        face, lam = locate(uv, sub, centres)
        ok = face >= 0
        glb_side = (pos, glb[1], glb[2], uv, sub)
        world = viewer_normal(glb_side, face[ok], lam[ok], normal.reshape(-1, 3)[ok])[0]
        expect = truth.reshape(-1, 3)[ok] * np.array([mirror, 1.0, 1.0])
        err = angle_deg(world, expect).reshape(-1)
        inner = np.ones((n, n), bool)
        inner[[0, -1], :] = inner[:, [0, -1]] = False
        e = err[inner.reshape(-1)[ok]]
        assert e.mean() < 0.5 and np.percentile(e, 99) < 2.0, (mirror, e.mean(), np.percentile(e, 99))


# --- (d) bad input: one line, non-zero exit -------------------------------------------------------------

@pytest.fixture
def pair(tmp_path):
    write_ply(bumpy_sphere(20, 40), tmp_path / "high.ply")
    write_obj(mirrored_sphere(6, 12), tmp_path / "low.obj")
    return tmp_path


@pytest.mark.parametrize("case, args, code, message", [
    ("missing HIGH", ["nope.ply", "low.obj"], 1, "nope.ply: no such file"),
    ("garbage LOW", ["high.ply", "garbage.obj"], 1, "garbage.obj:"),
    ("NaN LOW", ["high.ply", "nan.obj"], 1, "nan.obj: "),
    ("unknown format", ["high.ply", "low.xyz"], 1, "low.xyz: unsupported mesh format"),
    ("cage of other faces", ["high.ply", "low.obj", "--cage", "high.ply"], 1, "high.ply: the cage has"),
    ("negative distance", ["high.ply", "low.obj", "--max-distance", "-1"], 2, "--max-distance must be > 0"),
    ("unknown map", ["high.ply", "low.obj", "--maps", "normal,bent"], 2, "unknown map 'bent'"),
    ("negative padding", ["high.ply", "low.obj", "--padding", "-3"], 2, "--padding must be >= 0"),
])
def test_bad_input_is_one_line(pair, cli, case, args, code, message):
    (pair / "garbage.obj").write_text("v 1 2\nf 1 2 9 x\n")
    (pair / "nan.obj").write_text("v 0 0 0\nv 1 0 nan\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    (pair / "low.xyz").write_text("x")
    argv = [str(pair / a) if a.endswith((".ply", ".obj", ".xyz")) else a for a in args]
    r = cli("bake", *argv, "-o", pair / "out", "--size", "16")
    assert r.code == code, (case, r.err)
    assert r.err.count("\n") == 1 and r.err.startswith("bumptool: error: ") and message in r.err, (case, r.err)
    assert "Traceback" not in r.err and not (pair / "out").exists()


def test_cage_bake_agrees_with_the_normal_rays(tmp_path, cli):
    """A cage (LOW scaled out by 8 %, same faces): rays from the cage toward LOW find the same relief."""
    from bumptool.triangle_mesh import Mesh

    write_ply(bumpy_sphere(100, 200), tmp_path / "high.ply")
    low = mirrored_sphere(12, 24)
    write_obj(low, tmp_path / "low.obj")
    write_obj(Mesh(low.positions * 1.08, low.faces, low.normals, low.uvs), tmp_path / "cage.obj")
    for name, extra in (("rays", ["--max-distance", "0.1"]), ("cage", ["--cage", str(tmp_path / "cage.obj")])):
        r = cli("bake", tmp_path / "high.ply", tmp_path / "low.obj", "-o", tmp_path / name, "--size", "128",
                "--maps", "normal,height,mask", *extra, "--json")
        assert r.code == 0, r.err
        assert json.loads(r.out)["results"]["bake"]["texels_missed"] == 0
    mask = read_png(tmp_path / "rays" / "mask.png")[..., 0] == 255
    a = decode_normal(read_png(tmp_path / "rays" / "normal.png"))[mask]
    b = decode_normal(read_png(tmp_path / "cage" / "normal.png"))[mask]
    diff = angle_deg(a, b)
    assert diff.mean() < 0.2 and np.percentile(diff, 99) < 1.0, (diff.mean(), np.percentile(diff, 99))
    assert angle_deg(a, np.array([0.0, 0.0, 1.0])).mean() > 3.0  # relief to agree on


@pytest.mark.parametrize("case, scale, flip, shift, expect", [
    ("pushed out", 1.08, False, 0.0, None),
    ("shrunk inside", 0.92, False, 0.0, "cage corners (100.0%) are on or inside the LOW"),
    ("coincident", 1.0, False, 0.0, "no ray from the LOW reached HIGH within the cage"),
    ("winding reversed", 1.08, True, 0.0, "cage faces face against the LOW's"),
    ("moved away", 1.08, False, 3.0, "it does not follow the LOW"),
])
def test_bake_checks_the_cage_it_is_given(tmp_path, cli, case, scale, flip, shift, expect):
    """``bake --cage`` runs the cage checks (where its corners lie against the LOW's faces) and warns in one
    line each; a good cage (the LOW pushed out along its normals) gets none."""
    from bumptool.triangle_mesh import Mesh

    write_ply(bumpy_sphere(40, 80), tmp_path / "high.ply")
    low = mirrored_sphere(8, 16)
    write_obj(low, tmp_path / "low.obj")
    faces = low.faces[:, ::-1] if flip else low.faces
    write_obj(Mesh(low.positions * scale + [shift, 0.0, 0.0], np.ascontiguousarray(faces), None, low.uvs),
              tmp_path / "cage.obj")
    r = cli("bake", tmp_path / "high.ply", tmp_path / "low.obj", "-o", tmp_path / "out", "--size", "32",
            "--maps", "normal,mask", "--cage", tmp_path / "cage.obj")
    cage_lines = [line for line in r.err.splitlines() if line.startswith(f"bumptool: warning: {tmp_path / 'cage.obj'}")]
    if expect is None:
        assert r.code == 0, r.err
        assert cage_lines == [], r.err
    elif case == "coincident":  # every ray has length 0: nothing is baked, so no map exists
        assert r.code == 1 and r.err.count("\n") == 1 and expect in r.err, r.err
        assert not (tmp_path / "out").exists()
    else:
        assert len([line for line in cage_lines if expect in line]) == 1, (case, r.err)
        assert "Traceback" not in r.err


def test_cage_warnings_against_an_analytic_face():
    """One unit right triangle in z = 0 (normal +Z): corners pushed +Z are outside, -Z inside; a face
    paired in the other winding faces against it; a cage 10 diagonals away does not follow it."""
    from bumptool.bake.files import cage_warnings

    low = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    assert cage_warnings(low + [0, 0, 0.1], low, "c") == []
    inside = cage_warnings(low + [[0, 0, 0.1], [0, 0, -0.1], [0, 0, 0.1]], low, "c")
    assert inside == ["c: 1 of 3 cage corners (33.3%) are on or inside the LOW (along its face normals): rays "
                      "there start on or under its surface; push the cage out"]
    turned = cage_warnings(low[:, ::-1] + [0, 0, 0.1], low, "c")  # corners paired 0-2, 1-1, 2-0
    assert turned[0].startswith("c: 1 of 1 cage faces face against the LOW's")
    far = cage_warnings(low + [0, 0, 14.2], low, "c")
    assert len(far) == 1 and "does not follow the LOW" in far[0]
    degenerate = np.zeros((1, 3, 3))
    assert cage_warnings(degenerate + 1.0, degenerate, "c") == []


def test_a_bake_whose_rays_all_miss_is_an_error(tmp_path, cli):
    """HIGH far from LOW: every texel is covered but no ray reaches HIGH, so no map exists: exit 1, one line,
    nothing written."""
    from bumptool.triangle_mesh import Mesh

    high = bumpy_sphere(20, 40)
    write_ply(Mesh(high.positions + [10.0, 0.0, 0.0], high.faces, high.normals), tmp_path / "high.ply")
    write_obj(mirrored_sphere(6, 12), tmp_path / "low.obj")
    r = cli("bake", tmp_path / "high.ply", tmp_path / "low.obj", "-o", tmp_path / "out", "--size", "16",
            "--max-distance", "0.05")
    assert r.code == 1 and r.err.count("\n") == 1, r.err
    assert r.err.startswith(f"bumptool: error: {tmp_path / 'high.ply'}: no ray from the LOW reached HIGH")
    assert not (tmp_path / "out").exists()
