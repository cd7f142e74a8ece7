"""The preview's cone techniques against the exact reference: on one-texel walls (where every march
misses some grazing hits) cone and relaxed-cone stay as close to the exact hit as relief's `auto` layers,
and fewer fetches at grazing angles."""

from __future__ import annotations

import numpy as np
import pytest

from bumptool.preview.cones import bake_preview_cone, ensure_cones
from bumptool.preview.render import trace_rays


def _rays(n: int, tilt_deg: float, rng):
    phi = rng.uniform(0, 2 * np.pi, n)
    th = np.radians(tilt_deg)
    view = np.stack([np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi), np.full(n, np.cos(th))], axis=1)
    return rng.random((n, 2)), view


def _walls(n: int = 96) -> np.ndarray:
    d = np.full((n, n), 0.9)  # depth: a deep floor with one-texel walls and a few pillars at the top
    d[:, ::12] = 0.0
    d[::17, :] = 0.2
    d[40:43, 50:52] = 0.0
    return d.astype(np.float32)


@pytest.mark.parametrize("technique", ["cone", "relaxed-cone"])
@pytest.mark.parametrize("tilt", [50.0, 80.0])
def test_cone_techniques_find_the_first_hit(technique, tilt, rng):
    """2000 random rays: cone's p99 error within 0.05 texel of relief's (auto) and its share over 1 texel at most
    relief's; relaxed-cone's share at most twice it (a relaxed step may cross a bilinear one-texel wall twice
    between texel centres: a known limit, docs/cone.md); at 80°, fewer
    fetches."""
    depth = _walls()
    uv, view = _rays(2000, tilt, rng)
    mode = "relaxed" if technique == "relaxed-cone" else "conservative"
    cones = {technique: bake_preview_cone(depth, 0.05, mode)}
    ref = trace_rays("reference", depth, uv, view, scale=0.05)
    got = trace_rays(technique, depth, uv, view, scale=0.05, cones=cones)
    err = np.hypot(*((got.uv[0] - ref.uv[0]) * depth.shape[1]).T)
    assert np.isfinite(err).all()
    relief = trace_rays("relief", depth, uv, view, scale=0.05, layers="auto")
    rerr = np.hypot(*((relief.uv[0] - ref.uv[0]) * depth.shape[1]).T)
    if technique == "cone":
        assert np.percentile(err, 99) <= max(np.percentile(rerr, 99), 0.5) + 0.05
    share = 2.0 if technique == "relaxed-cone" else 1.0
    assert np.mean(err > 1.0) <= share * np.mean(rerr > 1.0) + 1e-9, (np.mean(err > 1), np.mean(rerr > 1))
    if tilt > 60:  # short rays (under 30 texels) here: the fetch ratios of docs/cone.md need longer ones
        assert got.fetches.mean() < relief.fetches.mean()


@pytest.mark.parametrize("technique", ["cone", "relaxed-cone"])
def test_search_stops_within_its_bracket_of_the_full_search(technique, rng):
    """The binary search stops once its bracket is under CONE_SEARCH_TEXELS: every later halving picks a part of
    that bracket, so the full search (cone_search_texels=0: all CONE_SEARCHES halvings) ends within that many
    texels of it, and never with fewer fetches."""
    from bumptool.preview.defaults import CONE_SEARCH_TEXELS, CONE_SEARCHES

    depth = _walls()
    uv, view = _rays(2000, 70.0, rng)
    mode = "relaxed" if technique == "relaxed-cone" else "conservative"
    cones = {technique: bake_preview_cone(depth, 0.05, mode)}
    early = trace_rays(technique, depth, uv, view, scale=0.05, cones=cones)
    full = trace_rays(technique, depth, uv, view, scale=0.05, cones=cones, cone_search_texels=0.0)
    apart = np.hypot(*((early.uv[0] - full.uv[0]) * depth.shape[1]).T)
    assert apart.max() <= CONE_SEARCH_TEXELS + 1e-6, apart.max()
    saved = full.fetches[0] - early.fetches[0]
    assert (saved >= 0).all() and (saved <= CONE_SEARCHES).all()
    assert saved.mean() > 1.0  # it does stop early on most rays


def test_cone_march_without_cone_help_still_ends_at_the_surface(rng):
    """A zero cone map (no step but the minimum) still reaches the hit: the minimum step and the search."""
    depth = _walls(48)
    uv, view = _rays(300, 60.0, rng)
    ref = trace_rays("reference", depth, uv, view, scale=0.05)
    got = trace_rays("cone", depth, uv, view, scale=0.05, cones={"cone": np.zeros_like(depth)})
    err = np.hypot(*((got.uv[0] - ref.uv[0]) * depth.shape[1]).T)
    assert np.percentile(err, 95) < 1.0


def test_preview_bakes_cones_or_reads_a_matching_file(cli, tmp_path):
    """`preview` bakes the maps on the fly, or takes `bumptool cone`'s file; a file at another depth is an error."""
    from bumptool.images import write_image

    h = np.zeros((32, 32), np.float32)
    h[8:12, :] = 1.0
    write_image(tmp_path / "h.png", h, bits=8)
    assert cli("cone", tmp_path / "h.png", "-o", tmp_path / "c.png", "--depth", "0.05").code == 0
    r = cli("preview", "--height", tmp_path / "h.png", "--depth", "0.05", "-o", tmp_path / "pv", "--size", "48",
            "--technique", "cone,relaxed-cone,relief", "--cone", tmp_path / "c.png", "--json")
    assert r.code == 0, r.err
    import json

    report = json.loads((tmp_path / "pv" / "report.json").read_text())["techniques"]
    assert report["relaxed-cone"]["cone_map"]["source"] == str(tmp_path / "c.png")
    assert report["cone"]["cone_map"]["source"] == "baked"
    assert (tmp_path / "pv" / "relaxed-cone_error.png").exists()
    bad = cli("preview", "--height", tmp_path / "h.png", "--depth", "0.1", "-o", tmp_path / "pv2", "--size", "16",
              "--technique", "relaxed-cone", "--cone", tmp_path / "c.png")
    assert bad.code == 1 and "baked at depth 0.05" in bad.err


def test_on_the_fly_map_is_the_cli_map(tmp_path):
    """The preview's own bake equals what `bumptool cone --bits 8` writes, decoded."""
    from bumptool.cone_files import make_cone_map, read_cone_map
    from bumptool.images import read_height, write_image
    from bumptool.preview.render import Textures

    rng = np.random.default_rng(3)
    write_image(tmp_path / "h.png", rng.random((20, 20)).astype(np.float32), bits=8)
    make_cone_map(tmp_path / "h.png", tmp_path / "c.png", depth=0.05)
    h, _ = read_height(tmp_path / "h.png")
    tex = Textures(np.ascontiguousarray(1 - h, np.float32), np.zeros((1, 1, 3), np.float32),
                   np.zeros((1, 1, 3), np.float32), 0.05)
    ensure_cones(tex, ["relaxed-cone"])
    assert np.array_equal(tex.cones["relaxed-cone"], read_cone_map(tmp_path / "c.png")[0])
