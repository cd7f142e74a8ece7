"""Stress: tangents on pathological meshes, at extreme scales, and under rigid transforms.

Checks the documented guarantees of ``bumptool.tangents.compute_tangents``:
no NaN, |T| = 1 +- 1e-6, |T . N| < 1e-5, signs in {-1, +1}, a consistent
vertex remap; and that the result does not depend on where the mesh is or
how it is turned: T(R p + t) = R T(p), for t up to 1e6 and scales 1e-6..1e6.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bumptool.tangents import compute_tangents

pytestmark = pytest.mark.stress

UNIT_TOL = 1e-6
ORTHO_TOL = 1e-5


def patch(nx: int, ny: int, *, amp: float, freq: float, curve: float, seed: int):
    """A height-field patch z = amp sin(freq x) + curve y^2 over a jittered grid; UV = (x, y); analytic normals."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(0.0, 1.0, nx), np.linspace(0.0, 1.0, ny))
    x = x + rng.uniform(-0.2, 0.2, x.shape) / nx
    y = y + rng.uniform(-0.2, 0.2, y.shape) / ny
    z = amp * np.sin(freq * x) + curve * y * y
    p = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    n = np.stack([-amp * freq * np.cos(freq * x), -2 * curve * y, np.ones_like(x)], axis=-1).reshape(-1, 3)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    uv = np.stack([x, y], axis=-1).reshape(-1, 2)
    faces = []
    for j in range(ny - 1):
        for i in range(nx - 1):
            a, b, c, d = j * nx + i, j * nx + i + 1, (j + 1) * nx + i, (j + 1) * nx + i + 1
            faces += [(a, b, d), (a, d, c)]  # counter-clockwise seen from +z
    return p, n, uv, np.array(faces, dtype=np.int64)


def with_mirror(p, n, uv, f):
    """Append a mirrored UV island: the same surface shifted by +2 in x with u -> 1 - u."""
    k = len(p)
    p2 = p + (2.0, 0.0, 0.0)
    uv2 = uv * (-1.0, 1.0) + (1.0, 0.0)
    return np.vstack([p, p2]), np.vstack([n, n]), np.vstack([uv, uv2]), np.vstack([f, f + k])


def check_guarantees(res, normals, positions, faces) -> None:
    t, s = res.tangents, res.signs
    n = normals[res.source]
    n = n / np.where(np.linalg.norm(n, axis=1, keepdims=True) > 0, np.linalg.norm(n, axis=1, keepdims=True), 1.0)
    assert t.shape == (len(res.source), 3) and s.shape == (len(res.source),)
    assert np.isfinite(t).all() and np.isfinite(s).all()
    assert np.abs(np.linalg.norm(t, axis=1) - 1.0).max() <= UNIT_TOL
    nonzero = np.linalg.norm(normals[res.source], axis=1) > 0
    assert np.abs(np.einsum("ij,ij->i", t, n))[nonzero].max(initial=0.0) <= ORTHO_TOL
    assert set(np.unique(s)) <= {-1.0, 1.0}
    assert res.source.min() >= 0 and res.source.max() < len(positions)
    assert res.faces.shape == faces.shape
    np.testing.assert_array_equal(res.source[res.faces], faces)  # the remap keeps every corner's vertex
    assert set(range(len(positions))) <= set(res.source.tolist())  # no vertex lost, isolated ones included


@st.composite
def nasty_meshes(draw, *, with_scale=False):
    """A patch plus any of: zero-area triangles, collinear or identical UVs, a mirror island,
    a non-manifold fin, isolated vertices, zero normals; at a scale of 1e-6..1e6 and an offset up to 1e6."""
    nx, ny = draw(st.integers(2, 6)), draw(st.integers(2, 6))
    p, n, uv, f = patch(nx, ny, amp=draw(st.sampled_from([0.0, 0.1, 0.5])), freq=draw(st.sampled_from([1.0, 4.0])),
                        curve=draw(st.sampled_from([0.0, 0.3])), seed=draw(st.integers(0, 1000)))
    if draw(st.booleans()):
        p, n, uv, f = with_mirror(p, n, uv, f)
    extra_faces = []
    if draw(st.booleans()):  # zero-area: a triangle with a repeated vertex and one with coincident positions
        k = len(p)
        p = np.vstack([p, p[f[0, 0]], p[f[0, 0]]])
        n = np.vstack([n, n[f[0, 0]], n[f[0, 0]]])
        uv = np.vstack([uv, [[0.3, 0.3], [0.6, 0.2]]])
        extra_faces += [(f[0, 0], f[0, 0], f[0, 1]), (f[0, 0], k, k + 1)]
    if draw(st.booleans()):  # collinear UVs on one face
        a, b, c = f[-1]
        uv = uv.copy()
        uv[c] = uv[a] + 0.5 * (uv[b] - uv[a])
    if draw(st.booleans()):  # a non-manifold fin: a third triangle on an interior edge
        a, b = f[0, 1], f[0, 2]
        k = len(p)
        p = np.vstack([p, (p[a] + p[b]) / 2 + (0.0, 0.0, 0.4)])
        n = np.vstack([n, [[1.0, 0.0, 0.0]]])
        uv = np.vstack([uv, [[0.9, 0.9]]])
        extra_faces += [(a, b, k)]
    n_iso = draw(st.integers(0, 3))  # isolated vertices: in no face
    if n_iso:
        p = np.vstack([p, np.full((n_iso, 3), 0.25)])
        n = np.vstack([n, np.tile([[0.0, 0.6, 0.8]], (n_iso, 1))])
        uv = np.vstack([uv, np.full((n_iso, 2), 0.5)])
    if draw(st.booleans()):  # a zero normal: documented to fall back to the face normals
        n = n.copy()
        n[f[0, 0]] = 0.0
    if extra_faces:
        f = np.vstack([f, np.array(extra_faces, dtype=np.int64)])
    if draw(st.booleans()):  # all UVs identical: no triangle has a tangent
        uv = np.full_like(uv, 0.5)
    scale = draw(st.sampled_from([1e-6, 1.0, 1e6]))
    offset = draw(st.sampled_from([0.0, 1e3, 1e6]))
    if with_scale:
        return p * scale + offset, n, uv, f, scale, offset
    return p * scale + offset, n, uv, f


@settings(max_examples=150, deadline=None)
@given(mesh=nasty_meshes(), weighting=st.sampled_from(["angle", "area"]))
def test_guarantees_hold_on_pathological_meshes(mesh, weighting):
    """Zero-area faces, collinear/identical UVs, mirrors, fins, isolated vertices, 1e-6..1e6:
    unit T, T.N ~ 0, w = +-1, no NaN."""
    p, n, uv, f = mesh
    res = compute_tangents(p, n, uv, f, weighting=weighting)
    check_guarantees(res, n, p, f)  # (T . N is not checked where N was zero: it falls back to the mesh's)


@settings(max_examples=80, deadline=None)
@given(mesh=nasty_meshes(with_scale=True), seed=st.integers(0, 10_000))
def test_pathological_meshes_rotate_with_the_mesh(mesh, seed):
    """On the pathological meshes too, a rigid transform rotates every non-fallback tangent and keeps signs and
    splits."""
    p, n, uv, f, scale, offset = mesh
    rng = np.random.default_rng(seed)
    rot = random_rotation(rng)
    base = compute_tangents(p, n, uv, f)
    moved = compute_tangents(p @ rot.T + rng.normal(size=3) * scale, n @ rot.T, uv, f)
    check_guarantees(moved, n @ rot.T, p, f)
    np.testing.assert_array_equal(moved.signs, base.signs)
    np.testing.assert_array_equal(moved.source, base.source)
    keep = ~(base.fallback | moved.fallback)  # the fallback frame is tied to the axes by design
    tol = 1e-7 + 1e-13 * (offset + np.abs(p).max()) / scale
    assert np.abs(moved.tangents[keep] - base.tangents[keep] @ rot.T).max(initial=0.0) <= tol


def random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


@settings(max_examples=60, deadline=None)
@given(nx=st.integers(2, 6), ny=st.integers(2, 6), seed=st.integers(0, 10_000), mirror=st.booleans(),
       offset=st.sampled_from([0.0, 1.0, 1e3, 1e6]), scale=st.sampled_from([1e-6, 1e-3, 1.0, 1e3, 1e6]),
       weighting=st.sampled_from(["angle", "area"]))
def test_rigid_transform_and_scale_invariance(nx, ny, seed, mirror, offset, scale, weighting):
    """Rotating, translating (up to 1e6) and scaling (1e-6..1e6) a mesh rotates its tangents and keeps its signs."""
    p, n, uv, f = patch(nx, ny, amp=0.3, freq=3.0, curve=0.2, seed=seed)
    if mirror:
        p, n, uv, f = with_mirror(p, n, uv, f)
    base = compute_tangents(p, n, uv, f, weighting=weighting)
    assert base.stats["fallback_vertices"] == 0  # a well-formed mesh: every vertex has a real tangent
    rng = np.random.default_rng(seed)
    rot = random_rotation(rng)
    shift = rng.normal(size=3) * offset
    moved = compute_tangents((p * scale) @ rot.T + shift, n @ rot.T, uv, f, weighting=weighting)
    check_guarantees(moved, n @ rot.T, p, f)
    np.testing.assert_array_equal(moved.signs, base.signs)
    np.testing.assert_array_equal(moved.source, base.source)
    np.testing.assert_array_equal(moved.faces, base.faces)
    # float64 positions at |offset| hold about 1e-16 * offset absolute: relative to the mesh size `scale`
    tol = 1e-9 + 1e-14 * offset / scale
    np.testing.assert_allclose(moved.tangents, base.tangents @ rot.T, atol=tol)


def test_mirrored_island_flips_tangent_and_sign():
    """A mirrored copy (u -> 1 - u) gets T = -T and w = -1, so B = cross(N, T) w still points along +v."""
    p, n, uv, f = with_mirror(*patch(5, 4, amp=0.3, freq=3.0, curve=0.2, seed=1))
    res = compute_tangents(p, n, uv, f)
    k = len(p) // 2
    assert res.stats["split_vertices"] == 0
    assert (res.signs[:k] == 1).all() and (res.signs[k:] == -1).all()
    np.testing.assert_allclose(res.tangents[k:], -res.tangents[:k], atol=1e-12)
    b = np.cross(n, res.tangents) * res.signs[:, None]
    np.testing.assert_allclose(b[k:], b[:k], atol=1e-12)
    assert (b[:, 1] > 0).all()  # +v is +y on this patch


def test_far_from_origin_small_mesh():
    """A 1 mm mesh 1e6 units from the origin gets the same tangents as at the origin (to 1e-6)."""
    p, n, uv, f = patch(6, 6, amp=0.3, freq=3.0, curve=0.2, seed=5)
    near = compute_tangents(p * 1e-3, n, uv, f)
    far = compute_tangents(p * 1e-3 + (1e6, -1e6, 1e6), n, uv, f)
    check_guarantees(far, n, p, f)
    np.testing.assert_allclose(far.tangents, near.tangents, atol=1e-6)
    np.testing.assert_array_equal(far.signs, near.signs)
