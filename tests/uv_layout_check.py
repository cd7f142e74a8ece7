"""An independent check of a packed UV layout: islands by scipy, texels by sampling inside triangles.

Shared by the unwrap and chart-packing tests; it uses none of bumptool's packing code.
"""

from __future__ import annotations

import numpy as np


def uv_islands(faces: np.ndarray, vertex_count: int) -> np.ndarray:
    """(F,) island of each face: faces that share a vertex (scipy's connected components)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    f = np.asarray(faces, dtype=np.int64)
    rows = np.repeat(np.arange(len(f)), 3)
    graph = coo_matrix((np.ones(len(rows)), (rows, f.reshape(-1))), shape=(len(f), vertex_count)).tocsr()
    _, labels = connected_components(graph @ graph.T, directed=False)
    return labels


def assert_padding(uvs: np.ndarray, faces: np.ndarray, resolution: int, padding: int, samples: int = 7):
    """Every island inside the texture, and any two islands' texels at least ``padding`` free texels apart.

    Texels are found by sampling points strictly inside each triangle (barycentric grid), so they are a
    subset of the texels each island touches: a layout that breaks the padding is caught wherever the
    breach holds a sample. The texture's edges count as repeating: the margin is checked across them.
    """
    uv = np.asarray(uvs, dtype=np.float64) * resolution
    f = np.asarray(faces, dtype=np.int64)
    island = uv_islands(f, len(uv))
    g = np.arange(1, samples) / samples
    a, b = (x.ravel() for x in np.meshgrid(g, g))
    inner = a + b < 1
    a, b = a[inner], b[inner]
    tri = uv[f]
    points = (tri[:, None, 0] * (1 - a - b)[None, :, None] + tri[:, None, 1] * a[None, :, None]
              + tri[:, None, 2] * b[None, :, None]).reshape(-1, 2)
    col = np.floor(points[:, 0]).astype(np.int64)
    row = np.floor(points[:, 1]).astype(np.int64)
    assert col.min() >= 0 and row.min() >= 0 and col.max() < resolution and row.max() < resolution, \
        "a chart reaches outside the texture"
    label = np.repeat(island, len(a))
    image = np.full((resolution, resolution), -1, dtype=np.int64)
    image[row, col] = label
    assert (image[row, col] == label).all(), "two islands share a texel"
    for dy in range(-padding, padding + 1):
        for dx in range(-padding, padding + 1):
            other = np.roll(image, (dy, dx), axis=(0, 1))  # roll: the texture repeats
            clash = (image >= 0) & (other >= 0) & (other != image)
            assert not clash.any(), f"two islands closer than {padding} free texels (offset {dy}, {dx})"
