"""Operations on a glTF document (tangents, unwrap, texture options): nothing lost, nothing else changed.

Truths: the canonical form of the input (tests/gltf_canonical.py: every accessor decoded, every primitive
expanded per triangle corner), MikkTSpace (tests/oracles.mikktspace_tangents), the Khronos glTF validator
(tests/oracles.validate_gltf), glTF's own quantisation formulas, and pypng for the images.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bumptool.gltf.edit import encode_like
from bumptool.gltf.reindex import (
    compact_vertices,
    index_component_type,
    primitive_tangents,
    reindex_vertices,
    source_from_corners,
    stored_tangents_verdict,
)

# ---------------------------------------------------------------- pure array functions

def mirrored_strip(n=4, *, wobble=0.0):
    """A NormalTangentMirrorTest-like strip: u = |x| mirrored at x = 0, v = y; glTF UVs (v down), normal +Z."""
    xs = np.linspace(-1, 1, 2 * n + 1)
    ys = np.linspace(0, 1, n + 1)
    X, Y = np.meshgrid(xs, ys, indexing="xy")
    pos = np.column_stack([X.ravel(), Y.ravel(), wobble * np.sin(3 * X.ravel()) * np.cos(2 * Y.ravel())])
    idx = np.arange(X.size).reshape(Y.shape[0], -1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    tri = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    uv_gltf = np.column_stack([np.abs(pos[:, 0]), 1.0 - pos[:, 1]])
    from bumptool.vertex_normals import vertex_normals

    nrm = vertex_normals(pos, tri) if wobble else np.tile([0, 0, 1.0], (len(pos), 1))
    return pos, nrm, uv_gltf, tri


def _other_attributes(n, rng):
    """Every kind of per-vertex data a primitive can carry, distinct per vertex."""
    return {"COLOR_0": rng.random((n, 4)).astype(np.float32),
            "JOINTS_0": rng.integers(0, 60000, (n, 4)).astype(np.uint16),
            "WEIGHTS_0": rng.random((n, 4)).astype(np.float32),
            "TEXCOORD_1": rng.random((n, 2)).astype(np.float32),
            "_CUSTOM": rng.integers(-100, 100, n).astype(np.int16),
            (0, "POSITION"): rng.standard_normal((n, 3)).astype(np.float32),
            (1, "NORMAL"): rng.standard_normal((n, 3)).astype(np.float32)}


def test_mirror_split_keeps_every_corner_value():
    """A mirror seam splits vertices; re-indexing every attribute and morph delta by ``source`` leaves every
    triangle corner with exactly its old values, and only seam vertices are split."""
    pos, nrm, uv, tri = mirrored_strip(4)
    frames = primitive_tangents(pos, nrm, uv, tri)
    assert frames.stats["split_vertices"] == 5  # the 5 vertices on x = 0
    seam = np.flatnonzero(np.abs(pos[:, 0]) < 1e-12)
    dup = np.flatnonzero(np.bincount(frames.source, minlength=len(pos)) > 1)
    assert np.array_equal(dup, seam)
    arrays = {"POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv} | _other_attributes(len(pos), np.random.default_rng(1))
    out = reindex_vertices(arrays, frames.source)
    for key, old in arrays.items():
        assert out[key].dtype == np.asarray(old).dtype
        assert np.array_equal(out[key][frames.triangles], np.asarray(old)[tri]), key


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 6), st.integers(1, 5), st.integers(0, 2**31 - 1))
def test_split_corners_property(nx, ny, seed):
    """Random grids with random per-face mirroring of the UVs: every corner keeps its values after the split,
    w agrees with the corner's UV winding (eq. 16's sign), tangents are unit and perpendicular to N."""
    rng = np.random.default_rng(seed)
    xs, ys = np.meshgrid(np.linspace(0, 1, nx + 1), np.linspace(0, 1, ny + 1), indexing="xy")
    pos = np.column_stack([xs.ravel(), ys.ravel(), 0.1 * rng.standard_normal(xs.size)])
    idx = np.arange(xs.size).reshape(ny + 1, nx + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    tri = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    flip = rng.random(xs.size) < 0.5  # mirror u on some vertices: charts of both windings meet
    uv = np.column_stack([np.where(flip, -pos[:, 0], pos[:, 0]) + 0.01 * rng.standard_normal(xs.size),
                          1.0 - pos[:, 1]])
    from bumptool.vertex_normals import vertex_normals

    nrm = vertex_normals(pos, tri)
    frames = primitive_tangents(pos, nrm, uv, tri)
    arrays = {"POSITION": pos, "NORMAL": nrm, "TEXCOORD_0": uv} | _other_attributes(len(pos), rng)
    out = reindex_vertices(arrays, frames.source)
    for key, old in arrays.items():
        assert np.array_equal(out[key][frames.triangles], np.asarray(old)[tri]), key
    t = frames.tangents.astype(np.float64)
    assert np.allclose(np.linalg.norm(t[:, :3], axis=1), 1, atol=1e-6) and set(np.unique(t[:, 3])) <= {-1.0, 1.0}
    n_new = out["NORMAL"] / np.linalg.norm(out["NORMAL"], axis=1, keepdims=True)
    assert np.abs(np.einsum("ij,ij->i", t[:, :3], n_new)).max() < 1e-5
    # each valid triangle's UV winding (v up) equals the w of its three corners
    uv_up = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]])
    e1, e2 = uv_up[tri[:, 1]] - uv_up[tri[:, 0]], uv_up[tri[:, 2]] - uv_up[tri[:, 0]]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    ok = np.abs(det) > 1e-6
    w = t[frames.triangles, 3]
    assert (w[ok] == np.sign(det[ok])[:, None]).all()


def test_mirror_tangents_agree_with_mikktspace():
    """tests/test_tangents.py's mirrored strip, handed over in glTF convention (v down): every corner's tangent
    within 0.01 degree of MikkTSpace's (fed v-up UVs, as Blender does) and the same w, as for the v-up maths."""
    from oracles import mikktspace_tangents
    from test_tangents import mirrored_strip as strip_v_up

    from bumptool.vertex_normals import vertex_normals

    rng = np.random.default_rng(3)
    pos, nrm, uv, tri = strip_v_up(8)
    pos = pos + np.column_stack([0 * pos[:, :2], 0.05 * np.sin(3 * pos[:, 0]) * np.cos(2 * pos[:, 1])])
    nrm = vertex_normals(pos, tri)
    uv = uv + 0.002 * rng.standard_normal(uv.shape) * (np.abs(pos[:, :1]) > 1e-9)
    frames = primitive_tangents(pos, nrm, np.column_stack([uv[:, 0], 1.0 - uv[:, 1]]), tri)
    assert frames.stats["split_vertices"] > 0
    mk = mikktspace_tangents(pos, nrm, uv, tri)
    ours = frames.tangents[frames.triangles.reshape(-1)].astype(np.float64)
    mt = mk[:, :3] / np.linalg.norm(mk[:, :3], axis=1, keepdims=True)
    # atan2(|a x b|, a . b): arccos near 1 would turn float32 rounding (1e-7) into 0.02 degree
    ang = np.degrees(np.arctan2(np.linalg.norm(np.cross(ours[:, :3], mt), axis=1), np.einsum("ij,ij->i", ours[:, :3], mt)))
    assert (ours[:, 3] == mk[:, 3]).all()
    assert ang.max() < 0.01


def test_stored_verdict_keeps_mikktspace_and_rejects_wrong_w():
    """MikkTSpace's own tangents (independent code) pass the verdict; the same with w forced to +1 fail it,
    naming the UV winding."""
    from oracles import mikktspace_tangents

    pos, nrm, uv, tri = mirrored_strip(8, wobble=0.05)
    frames = primitive_tangents(pos, nrm, uv, tri)
    p, n, u = pos[frames.source], nrm[frames.source], uv[frames.source]
    mk = mikktspace_tangents(p, n, np.column_stack([u[:, 0], 1.0 - u[:, 1]]), frames.triangles)
    t = np.zeros((len(p), 4))
    t[frames.triangles.reshape(-1)] = mk
    t[:, :3] /= np.linalg.norm(t[:, :3], axis=1, keepdims=True)
    ok, why = stored_tangents_verdict(p, n, u, frames.triangles, t)
    assert ok, why
    t[:, 3] = 1.0
    ok, why = stored_tangents_verdict(p, n, u, frames.triangles, t)
    assert not ok and "UV winding" in why


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 40), st.integers(0, 2**31 - 1))
def test_source_from_corners_inverts_a_split(n, seed):
    """Split random vertices of a random triangle list: source_from_corners recovers the split map; an
    unused output vertex is -1 and compact_vertices drops it, renumbering the triangles."""
    rng = np.random.default_rng(seed)
    old = rng.integers(0, n, (max(1, n // 2), 3))
    corners = old.reshape(-1)
    new = np.arange(len(corners)) + 1  # every corner its own vertex, vertex 0 unused
    src = source_from_corners(old, new.reshape(-1, 3), len(corners) + 1)
    assert src[0] == -1 and np.array_equal(src[new], corners)
    keep, src2, tri2 = compact_vertices(src, new.reshape(-1, 3))
    assert not keep[0] and np.array_equal(src2[tri2].reshape(-1), corners)
    with pytest.raises(ValueError):
        source_from_corners(np.array([[0, 1, 2], [3, 4, 5]]), np.array([[0, 1, 2], [0, 4, 5]]), 6)


@pytest.mark.parametrize("comp,dtype", [(5120, np.int8), (5121, np.uint8), (5122, np.int16), (5123, np.uint16)])
def test_normalized_reencode_gives_back_the_codes(comp, dtype):
    """glTF's decoding formulas (spec 3.11: c / max, and max(c / max, -1) for signed) then encode_like give
    back every code (-min of a signed type decodes like -max, so it may come back as -max)."""
    info = np.iinfo(dtype)
    codes = np.arange(info.min, info.max + 1, dtype=np.int64)
    decoded = (np.maximum(codes / info.max, -1.0) if info.min < 0 else codes / info.max).astype(np.float32)
    back = encode_like(decoded, comp, True).astype(np.int64)
    want = np.maximum(codes, -info.max) if info.min < 0 else codes
    assert np.array_equal(back, want)
    assert encode_like(decoded, comp, True).dtype == np.dtype(dtype)


def test_index_component_type():
    """Indices keep their type while it fits, else the smallest that does (the top value is restart)."""
    assert index_component_type(200, 5121) == 5121
    assert index_component_type(300, 5121) == 5123
    assert index_component_type(65535, 5123) == 5123
    assert index_component_type(65536, 5123) == 5125
    assert index_component_type(10, None) == 5123
