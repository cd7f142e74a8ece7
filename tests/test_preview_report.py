"""Error statistics, heat maps and the labelled contact sheet."""

from __future__ import annotations

import numpy as np

from bumptool.preview.font import text_mask
from bumptool.preview.report import contact_sheet, error_stats, error_texels, heat_map


def test_error_texels_and_stats_on_known_shifts():
    """A UV shift of (3/W, 4/H) is 5 texels; stats count NaN separately and the share over 1 texel."""
    w, h = 32, 16
    uv = np.zeros((2, 3, 2))
    ref = np.zeros((2, 3, 2))
    uv[0, 0] = (3 / w, 4 / h)
    uv[0, 1] = (0.5 / w, 0.0)
    uv[1, 2] = np.nan
    mask = np.ones((2, 3), bool)
    mask[1, 0] = False
    err = error_texels(uv, ref, mask, w, h)
    assert err[0, 0] == 5.0 and np.isnan(err[1, 0])
    s = error_stats(err, mask)
    assert s["nan"] == 1 and s["pixels"] == 5 and s["max"] == 5.0
    assert s["over_1_texel"] == 0.25
    assert s["mean"] == (5.0 + 0.5) / 4


def test_heat_map_is_transparent_outside_and_ordered():
    """The heat map is transparent off the surface, and brighter for larger errors."""
    err = np.array([[0.0, 1.0, 4.0, 16.0]])
    mask = np.array([[True, True, True, False]])
    hm = heat_map(err, mask)
    assert hm[0, 3, 3] == 0.0 and hm[0, 0, 3] == 1.0
    brightness = hm[0, :3, :3].sum(axis=-1)
    assert brightness[0] < brightness[1] < brightness[2]


def test_font_glyphs_differ_and_sheet_has_labels():
    """Different letters draw different bitmaps, and the sheet draws label pixels above each tile."""
    assert not np.array_equal(text_mask("pom"), text_mask("bump")[:, : text_mask("pom").shape[1]])
    tile = np.zeros((20, 30, 4), np.float32)
    sheet = contact_sheet([("steep", "err 1.00 tx", tile), ("relief", "", tile)], columns=2)
    assert sheet.shape[2] == 4 and np.all(sheet[..., 3] == 1.0)
    label = sheet[:16, :100, 0]
    assert (label > 0.9).any()  # white text drawn on the dark background


def test_sheet_labels_fit_their_cell():
    """Tiles narrower than their label (a tall texture, a small --size) get cells wide enough that labels never
    overlap."""
    from bumptool.preview.font import text_mask
    from bumptool.preview.report import contact_sheet

    img = np.ones((40, 10, 4), np.float32)
    tiles = [("offset-limited", "err 12.34 tx", img), ("reference", "exact", img)]
    sheet = contact_sheet(tiles, columns=4)
    label_w = max(text_mask(t, scale=2).shape[1] for t in ("offset-limited", "err 12.34 tx"))
    assert sheet.shape[1] >= 2 * (label_w + 4)
