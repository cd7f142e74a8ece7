"""The default scene contract: camera, the square's UVs and tangent frame, the model matrix and the light."""

from __future__ import annotations

import numpy as np

from bumptool.preview.scene import camera_rays, model_matrix, square_gbuffer


def test_head_on_square_centre_and_orientation():
    """At tilt 0 the image centre sees uv (0.5, 0.5) straight on; u grows right, v grows up; corners are empty."""
    g = square_gbuffer(64, 64, tilt=0.0)
    c = g.uv[31:33, 31:33].reshape(-1, 2).mean(axis=0)
    assert np.allclose(c, (0.5, 0.5), atol=1e-9)
    assert np.allclose(g.view[31:33, 31:33, 2], 1.0, atol=1e-3)
    row = 32
    cols = np.nonzero(g.mask[row])[0]
    assert g.uv[row, cols[-1], 0] > g.uv[row, cols[0], 0]  # u grows to the right
    col = 32
    rows = np.nonzero(g.mask[:, col])[0]
    assert g.uv[rows[0], col, 1] > g.uv[rows[-1], col, 1]  # the top row has the larger v
    assert not g.mask[0, 0] and not g.mask[-1, -1]


def test_tilted_square_recedes_like_a_floor():
    """Tilting turns the top edge away: it looks narrower than the bottom, and the eye lies toward -v."""
    g = square_gbuffer(96, 96, tilt=50.0)
    rows = np.nonzero(g.mask.any(axis=1))[0]
    top, bottom = g.mask[rows[0] + 1].sum(), g.mask[rows[-1] - 1].sum()
    assert top < bottom
    centre = g.view[47:49, 47:49].reshape(-1, 3).mean(axis=0)
    s, c = np.sin(np.radians(50)), np.cos(np.radians(50))
    assert np.allclose(centre, (0.0, -s, c), atol=0.02)


def test_light_vector_matches_hand_computation():
    """The tangent-space light vector at a pixel equals normalize(L - P) expressed in (T, B, N)."""
    tilt, light = 30.0, np.array([0.5, 2.0, -1.0])
    g = square_gbuffer(40, 40, tilt=tilt, light=light)
    i, j = 20, 17
    m = model_matrix(tilt=tilt)
    u, v = g.uv[i, j]
    p = m[:3, :3] @ np.array([2 * u - 1, 2 * v - 1, 0.0]) + m[:3, 3]
    d = camera_rays(40, 40)[i, j]
    assert np.allclose(np.cross(p / np.linalg.norm(p), d), 0.0, atol=1e-9)  # P lies on the pixel's ray
    l_world = (light - p) / np.linalg.norm(light - p)
    assert np.allclose(g.light[i, j], m[:3, :3].T @ l_world, atol=1e-9)


def test_compiled_square_matches_numpy_reference():
    """The compiled square G-buffer equals the whole-array numpy version at several tilts and aspect ratios."""
    from bumptool.preview.scene import square_gbuffer_numpy

    for tilt, (w, h) in ((0.0, (40, 40)), (50.0, (64, 48)), (85.0, (30, 70)), (-30.0, (50, 50))):
        g = square_gbuffer(w, h, tilt=tilt)
        n = square_gbuffer_numpy(w, h, tilt=tilt)
        assert np.array_equal(g.mask, n.mask)
        for a, b in ((g.uv, n.uv), (g.view, n.view), (g.light, n.light)):
            assert np.abs(a[g.mask] - b[g.mask]).max() < 1e-12


def test_non_square_texture_gets_a_rectangle_whose_parallax_is_straight():
    """For a W x H texture the surface is W:H (longer side 2): texels stay square, and the exact hit of a
    full-depth ray lies on the camera ray in 3-D, so a non-square texture is neither stretched nor shifted."""
    from bumptool.preview.render import Textures, render_technique
    from bumptool.preview.scene import square_gbuffer_numpy

    for tw, th in ((64, 32), (32, 96)):
        aspect = tw / th
        a, b = (1.0, th / tw) if tw >= th else (tw / th, 1.0)  # half extents in model units
        g = square_gbuffer(80, 80, tilt=0.0, aspect=aspect)
        rows, cols = np.nonzero(g.mask.any(axis=1))[0], np.nonzero(g.mask.any(axis=0))[0]
        assert abs((cols[-1] - cols[0] + 1) / (rows[-1] - rows[0] + 1) - aspect) < 0.1  # facing: W:H on screen
        tilt, scale = 40.0, 0.05
        g = square_gbuffer(48, 48, tilt=tilt, aspect=aspect)
        n = square_gbuffer_numpy(48, 48, tilt=tilt, aspect=aspect)
        assert np.array_equal(g.mask, n.mask) and np.abs(g.uv[g.mask] - n.uv[n.mask]).max() < 1e-12
        depth = np.ones((th, tw), np.float32)  # every ray hits at depth k = 1
        tex = Textures(depth, np.dstack([np.zeros_like(depth)] * 2 + [np.ones_like(depth)]),
                       np.full((th, tw, 3), 0.5, np.float32), scale)
        hit = render_technique("reference", g, tex).uv
        m = model_matrix(tilt=tilt)
        rays = camera_rays(48, 48)
        for i, j in zip(*np.nonzero(g.mask), strict=True):
            u, v = hit[i, j]
            p = m[:3, :3] @ np.array([a * (2 * u - 1), b * (2 * v - 1), -scale * 2 * a]) + m[:3, 3]
            assert np.allclose(np.cross(p / np.linalg.norm(p), rays[i, j]), 0.0, atol=1e-9), (tw, th, i, j)
