"""The chart packer: masks against sampling and exact rectangles, islands against scipy, layouts against
an independent padding check (tests/uv_layout_check.py), shapes kept (rotation + uniform scale, no mirror)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from uv_layout_check import assert_padding, uv_islands

from bumptool.chart_packing import chart_ids, outline_edges, outline_mask, pack_square, texel_mask
from bumptool.errors import BumptoolError


def grid_chart(nx: int, ny: int, rng, *, bend: float = 0.0):
    """A (nx x ny)-quad grid chart: positions (bent along z when asked), faces (CCW in uv), uv."""
    i, j = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), indexing="xy")
    uv = np.stack([i.ravel(), j.ravel()], axis=1).astype(np.float64) + rng.normal(0, 0.05, ((nx + 1) * (ny + 1), 2))
    pos = np.concatenate([uv, bend * np.sin(uv[:, :1])], axis=1)
    v = lambda a, b: b * (nx + 1) + a  # noqa: E731
    faces = []
    for b in range(ny):
        for a in range(nx):
            faces += [[v(a, b), v(a + 1, b), v(a + 1, b + 1)], [v(a, b), v(a + 1, b + 1), v(a, b + 1)]]
    return pos, np.array(faces, dtype=np.int64), uv


def charts_mesh(specs, seed: int):
    """Several grid charts side by side as one mesh (own vertices each), each chart's uv in its own scale."""
    rng = np.random.default_rng(seed)
    P, F, U = [], [], []
    n = 0
    for nx, ny, uv_scale in specs:
        p, f, uv = grid_chart(nx, ny, rng, bend=0.3)
        P.append(p + [3.0 * len(P), 0.0, 0.0])
        F.append(f + n)
        U.append(uv * uv_scale)
        n += len(p)
    return np.concatenate(P), np.concatenate(F), np.concatenate(U)


def signed_area(uv, faces):
    t = uv[faces]
    return (t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1]) - (t[:, 1, 1] - t[:, 0, 1]) * (t[:, 2, 0] - t[:, 0, 0])


def test_texel_mask_exact_on_a_rectangle():
    """A rectangle's two triangles mark exactly the texels the rectangle overlaps, no more."""
    x0, y0, x1, y1 = 0.3, 0.2, 5.7, 3.4
    tri = np.array([[[x0, y0], [x1, y0], [x1, y1]], [[x0, y0], [x1, y1], [x0, y1]]])
    mask = texel_mask(tri)
    assert mask.shape == (4, 6) and mask.all()
    sliver = np.array([[[0.5, 0.5], [7.5, 0.6], [7.5, 0.55]]])  # thin: no texel centre inside, 8 texels touched
    assert texel_mask(sliver).sum() == 8


@settings(deadline=None, max_examples=60)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6), st.integers(1, 6), st.floats(0.3, 40.0),
       st.floats(0.0, 6.2831))
def test_outline_mask_equals_triangle_mask(seed, nx, ny, density, angle):
    """Property: the outline's mask (boundary + winding) is the per-triangle mask, which holds every sample."""
    rng = np.random.default_rng(seed)
    _, faces, uv = grid_chart(nx, ny, rng)
    c, s = np.cos(angle), np.sin(angle)
    pts = uv @ np.array([[c, -s], [s, c]]).T * density
    pts -= pts.min(axis=0)
    edges = outline_edges(faces, pts)
    assert edges is not None
    tri_mask = texel_mask(pts[faces])
    assert np.array_equal(outline_mask(pts, edges), tri_mask)
    g = rng.random((len(faces), 8, 2))
    g = np.where(g.sum(axis=2, keepdims=True) < 1, g, 1 - g)  # uniform inside each triangle
    t = pts[faces]
    inside = t[:, :1] + g[..., :1] * (t[:, 1:2] - t[:, :1]) + g[..., 1:] * (t[:, 2:3] - t[:, :1])
    inside = inside.reshape(-1, 2)
    assert tri_mask[np.floor(inside[:, 1]).astype(int), np.floor(inside[:, 0]).astype(int)].all()


def test_folded_chart_has_no_outline():
    """A chart whose triangles turn both ways (a fold) is rasterised per triangle, never by winding."""
    uv = np.array([[0, 0], [2, 0], [1, 1], [1, -1.0]])
    assert outline_edges(np.array([[0, 1, 2], [0, 3, 1]]), uv) is not None  # both CCW: fine
    assert outline_edges(np.array([[0, 1, 2], [0, 1, 3]]), uv) is None


@settings(deadline=None, max_examples=40)
@given(st.integers(0, 2**32 - 1), st.integers(1, 300), st.integers(3, 200))
def test_chart_ids_match_scipy(seed, n_faces, n_vertices):
    """Property: chart_ids groups faces exactly as scipy's connected components, numbered by first face."""
    rng = np.random.default_rng(seed)
    faces = rng.integers(0, n_vertices, (n_faces, 3))
    ids = chart_ids(faces, n_vertices)
    ref = uv_islands(faces, n_vertices)
    pairs = set(zip(ids.tolist(), ref.tolist(), strict=True))
    assert len(pairs) == len(set(ids.tolist())) == len(set(ref.tolist()))
    first = [int(np.flatnonzero(ids == k)[0]) for k in range(ids.max() + 1)]
    assert first == sorted(first)


def _check_layout(pos, faces, uv_in, uv, resolution, padding):
    assert uv.shape == uv_in.shape and np.isfinite(uv).all()
    assert_padding(uv, faces, resolution, padding)
    before, after = signed_area(uv_in, faces), signed_area(uv, faces)
    assert (np.sign(before) == np.sign(after))[np.abs(before) > 1e-12 * np.abs(before).max()].all(), "mirrored"
    islands = uv_islands(faces, len(uv_in))
    a3 = np.linalg.norm(np.cross(pos[faces[:, 1]] - pos[faces[:, 0]], pos[faces[:, 2]] - pos[faces[:, 0]]), axis=1)
    density = []
    for k in range(islands.max() + 1):  # each chart: a similarity of its input, all at one texel density
        f = faces[islands == k]
        e_in = np.linalg.norm(uv_in[f[:, 1]] - uv_in[f[:, 0]], axis=1)
        e_out = np.linalg.norm(uv[f[:, 1]] - uv[f[:, 0]], axis=1)
        ratio = e_out / e_in
        assert np.allclose(ratio, ratio[0], rtol=1e-9)
        density.append(np.abs(signed_area(uv, f)).sum() / a3[islands == k].sum())
    assert np.allclose(density, density[0], rtol=1e-9)


@settings(deadline=None, max_examples=25)
@given(st.integers(0, 2**32 - 1), st.lists(st.tuples(st.integers(1, 8), st.integers(1, 8),
                                                     st.sampled_from([1e-6, 0.01, 1.0, 300.0, 1e6])),
                                           min_size=1, max_size=12),
       st.sampled_from([16, 64, 256, 1000]), st.integers(0, 4), st.sampled_from(["fast", "balanced", "max"]))
def test_pack_square_properties(seed, specs, resolution, padding, effort):
    """Property: inside the texture, padding kept (independent check), no chart mirrored, every chart a
    rotated and uniformly scaled copy at one density, and the same bytes on a second call."""
    pos, faces, uv_in = charts_mesh(specs, seed)
    try:
        uv, report = pack_square(pos, faces, uv_in, resolution=resolution, padding=padding, effort=effort)
    except BumptoolError as e:  # only when the charts cannot fit at one texel each
        assert "cannot pack" in str(e)
        assert len(specs) * (padding + 1) ** 2 > (resolution // 4) ** 2 or resolution <= 2 * padding + 8
        return
    _check_layout(pos, faces, uv_in, uv, resolution, padding)
    assert report["charts"] == len(specs)
    again, _ = pack_square(pos, faces, uv_in, resolution=resolution, padding=padding, effort=effort)
    assert again.tobytes() == uv.tobytes()


def test_degenerate_and_tiny_charts():
    """A zero-area chart and a single sliver pack beside normal charts; padding holds around all of them."""
    pos, faces, uv = charts_mesh([(3, 2, 1.0), (1, 1, 1.0), (2, 2, 1.0)], 5)
    second = np.unique(faces[12:14])
    uv[second] = uv[second[0]] + [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [1.0, 0.0]][:len(second)]  # area 0
    out, _ = pack_square(pos, faces, uv, resolution=128, padding=2)
    assert np.isfinite(out).all()
    assert_padding(out, faces, 128, 2)


def test_more_effort_never_covers_less():
    """fast <= balanced <= max in texel density (so in coverage), on the same charts."""
    pos, faces, uv = charts_mesh([(5, 2, 1.0), (3, 3, 2.0), (7, 1, 0.5), (2, 2, 1.0), (4, 4, 1.0), (1, 6, 1.0)], 3)
    d = [pack_square(pos, faces, uv, resolution=512, padding=2, effort=e)[1]["density"]
         for e in ("fast", "balanced", "max")]
    assert d[0] <= d[1] <= d[2]


def test_cannot_fit_is_one_error():
    pos, faces, uv = charts_mesh([(1, 1, 1.0)] * 40, 1)
    with pytest.raises(BumptoolError, match="cannot pack 40 charts into 8x8 texels with padding 2"):
        pack_square(pos, faces, uv, resolution=8, padding=2, source="m.obj")


@settings(deadline=None, max_examples=60)
@given(st.integers(0, 2**32 - 1), st.integers(1, 12), st.integers(1, 12), st.integers(0, 3), st.floats(0.05, 0.9))
def test_profiles_are_those_of_the_turned_masks(seed, rows, cols, padding, fill):
    """Property: each quarter turn's profiles equal those read off np.rot90 of the mask, dilated by hand."""
    from bumptool.chart_packing import _NO_TEXEL, _profiles

    mask = np.random.default_rng(seed).random((rows, cols)) < fill
    mask[0, 0] = True
    for r, (bottom, top, r_rows, r_cols) in enumerate(_profiles(mask, padding)):
        m = np.rot90(mask, r)
        assert (r_rows, r_cols) == m.shape
        for j in range(-padding, m.shape[1] + padding):
            near = [c for c in range(j - padding, j + padding + 1) if 0 <= c < m.shape[1] and m[:, c].any()]
            want = min(int(np.argmax(m[:, c])) for c in near) - padding if near else _NO_TEXEL
            assert bottom[j + padding] == want
        for j in range(m.shape[1]):
            col = np.flatnonzero(m[:, j])
            assert top[j] == (col.max() + 1 if len(col) else -_NO_TEXEL)


@pytest.mark.parametrize("resolution,padding", [(300, 4), (257, 1), (390, 0)])
def test_large_texture_packs_in_blocks(monkeypatch, resolution, padding):
    """Past FINAL_GRID texels the layout is made of whole-texel blocks; the padding in texels still holds."""
    import bumptool.chart_packing as packing

    monkeypatch.setattr(packing, "FINAL_GRID", 128)
    pos, faces, uv_in = charts_mesh([(4, 2, 1.0), (2, 3, 1.0), (1, 1, 1.0), (5, 1, 1.0)], 9)
    uv, report = pack_square(pos, faces, uv_in, resolution=resolution, padding=padding)
    assert report["block"] == -(-resolution // 128) > 1
    _check_layout(pos, faces, uv_in, uv, resolution, padding)


def test_non_finite_charts_are_one_error():
    pos, faces, uv = charts_mesh([(2, 2, 1.0)], 2)
    uv[3] = np.nan
    with pytest.raises(BumptoolError, match="non-finite UVs") as e:
        pack_square(pos, faces, uv, resolution=64, padding=1, source="m.obj")
    assert str(e.value).startswith("m.obj:")
