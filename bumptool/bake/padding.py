"""Edge padding: copy each baked texel's value into the empty texels around its island.

Every texel within ``padding`` texels (Euclidean) of a baked texel takes the value
of the nearest baked texel (``scipy.ndimage.distance_transform_edt``, which breaks
ties the same way on every run). Mipmaps and bilinear filtering then read
island values, not the background, up to that distance.
"""

from __future__ import annotations

import numpy as np


def default_padding(width: int, height: int) -> int:
    """Padding enough for the whole mip chain of a W x H map: the longer side (every texel is filled).

    At mip level k a texel spans 2^k base texels, so the last levels of the chain
    average texels far from every island; filling the whole map keeps the
    background out of all of them.
    """
    return int(max(width, height))


def nearest_source(valid: np.ndarray, padding: int) -> tuple[np.ndarray, np.ndarray]:
    """For a (H, W) bool mask of baked texels: ``(fill, index)``.

    fill : (H, W) bool, the empty texels within ``padding`` texels of a baked one;
    index : (2, H, W) int, the row and column of the nearest baked texel of each texel.
    """
    from scipy.ndimage import distance_transform_edt

    if not valid.any():
        return np.zeros_like(valid), np.indices(valid.shape)
    dist, index = distance_transform_edt(~valid, return_indices=True)
    fill = ~valid & (dist <= padding)
    return fill, index


def dilate(image: np.ndarray, fill: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Copy of ``image`` (H, W) or (H, W, C) with each ``fill`` texel set to its nearest baked texel's value."""
    out = np.array(image, copy=True)
    rows, cols = index[0][fill], index[1][fill]
    out[fill] = image[rows, cols]
    return out
