"""bumptool normal / pack / inspect through the CLI: the error contract, batch mode, JSON, tiny images."""

from __future__ import annotations

import json
import os
import struct
import zlib
from pathlib import Path

import numpy as np
import png
import pytest

from bumptool.images import write_image


def pypng(path):
    w, h, rows, info = png.Reader(filename=str(path)).asDirect()
    return np.vstack([np.asarray(r, dtype=np.int64) for r in rows]).reshape(h, w, info["planes"]), info["bitdepth"]


def png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def zero_by_zero_png() -> bytes:
    """A syntactically valid PNG whose header claims 0x0 pixels (OIIO cannot write one, so build it)."""
    ihdr = struct.pack(">IIBBBBB", 0, 0, 8, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", ihdr) + png_chunk(b"IDAT", zlib.compress(b""))
            + png_chunk(b"IEND", b""))


@pytest.fixture
def height(tmp_path):
    """A 16-bit 32x32 periodic height file."""
    c = (np.arange(32) + 0.5) / 32
    h = 0.5 + 0.3 * np.sin(2 * np.pi * c)[None, :] * np.cos(2 * np.pi * 2 * c)[:, None]
    path = tmp_path / "h.png"
    write_image(path, h, bits=16)
    return path


def no_leftovers(folder: Path, output: str) -> bool:
    """No output file and no temp file of it in ``folder``."""
    stem = Path(output).stem
    return not (folder / Path(output).name).exists() and not list(folder.glob(f".{stem}.tmp-*"))


def assert_one_line_error(res, code, path):
    assert res.code == code, res.err
    lines = res.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bumptool: error: ") and str(path) in lines[0], res.err
    assert "Traceback" not in res.err


def make_bad(tmp_path: Path, kind: str) -> Path:
    p = tmp_path / f"{kind}.png"
    if kind == "missing":
        return p
    if kind == "empty":
        p.write_bytes(b"")
    elif kind == "text":
        p.write_text("this is not an image\n")
    elif kind == "truncated":
        write_image(tmp_path / "full.png", np.random.default_rng(1).random((64, 64)), bits=16)
        data = (tmp_path / "full.png").read_bytes()
        p.write_bytes(data[: len(data) // 2])
    elif kind == "zero":
        p.write_bytes(zero_by_zero_png())
    elif kind == "nan":
        p = tmp_path / "nan.exr"
        px = np.full((4, 4), 0.5, np.float32)
        px[2, 2] = np.nan
        write_image(p, px)
    return p


@pytest.mark.parametrize("kind", ["missing", "empty", "text", "truncated", "zero", "nan"])
@pytest.mark.parametrize("command", ["normal", "pack"])
def test_bad_inputs(cli, tmp_path, kind, command):
    """Each bad input exits 1 with one line naming the file, and leaves no output or temp file."""
    bad = make_bad(tmp_path, kind)
    out = tmp_path / "out.png"
    res = cli(command, bad, "-o", out)
    assert_one_line_error(res, 1, bad)
    assert no_leftovers(tmp_path, str(out))


@pytest.mark.parametrize("kind", ["missing", "empty", "text", "truncated", "zero"])
def test_inspect_bad_inputs(cli, tmp_path, kind):
    """inspect fails the same way (a NaN EXR is reported, not refused: see test_inspect_reports_nan)."""
    bad = make_bad(tmp_path, kind)
    assert_one_line_error(cli("inspect", bad), 1, bad)


def test_inspect_reports_nan(cli, tmp_path):
    """inspect reads NaN EXRs and counts the NaNs."""
    res = cli("inspect", make_bad(tmp_path, "nan"), "--json")
    assert res.code == 0 and json.loads(res.out)["results"]["nan"] == 1


@pytest.mark.parametrize("shape", [(1, 1), (1, 9), (9, 1), (2, 2)])
def test_tiny_images_are_valid(cli, tmp_path, shape):
    """1x1, 1xN and Nx1 heights give a sane map: unit normals, flat along a 1-texel axis."""
    h = tmp_path / "tiny.png"
    write_image(h, np.linspace(0, 1, shape[0] * shape[1]).reshape(shape), bits=16)
    out = tmp_path / "n.png"
    res = cli("normal", h, "-o", out, "--edges", "clamp")
    assert res.code == 0, res.err
    codes, bits = pypng(out)
    n = codes / 65535.0 * 2 - 1
    assert codes.shape == shape + (3,) and bits == 16
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-4)
    if shape[0] == 1:
        np.testing.assert_allclose(n[..., 1], 0.0, atol=1e-4)
    if shape[1] == 1:
        np.testing.assert_allclose(n[..., 0], 0.0, atol=1e-4)
    assert cli("pack", h, "-o", tmp_path / "p.png").code == 0


def test_unwritable_output_folder(cli, tmp_path, height):
    """An output folder that cannot be written is exit 1, one line naming the output, no file left."""
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        if os.access(folder, os.W_OK):  # root ignores mode bits: use a folder the kernel refuses instead
            folder = Path("/proc")
        out = folder / "n.png"
        res = cli("normal", height, "-o", out)
        assert_one_line_error(res, 1, out)
        assert no_leftovers(folder, str(out))
    finally:
        (tmp_path / "ro").chmod(0o755)


def test_missing_output_folder_is_created(cli, tmp_path, height):
    """A missing output folder is created; one that cannot be (its parent is a file) is exit 1 naming the output."""
    out = tmp_path / "new" / "deeper" / "n.png"
    assert cli("normal", height, "-o", out).code == 0 and out.exists()
    (tmp_path / "file").write_text("x")
    bad = tmp_path / "file" / "sub" / "n.png"
    assert_one_line_error(cli("normal", height, "-o", bad), 1, bad)
    assert_one_line_error(cli("pack", height, "-o", bad), 1, bad)


def test_mismatched_pack_sizes(cli, tmp_path, height):
    """pack with a normal map of another size: exit 1, both sizes named, no output; --resize works."""
    small = tmp_path / "small.png"
    write_image(small, np.full((8, 16), 0.5), bits=16)
    n = tmp_path / "n.png"
    assert cli("normal", small, "-o", n).code == 0
    out = tmp_path / "p.png"
    res = cli("pack", height, "--normal", n, "-o", out)
    assert_one_line_error(res, 1, n)
    assert "32x32" in res.err and "16x8" in res.err
    assert no_leftovers(tmp_path, str(out))
    res = cli("pack", height, "--normal", n, "-o", out, "--resize")
    assert res.code == 0 and "resized" in res.err
    assert pypng(out)[0].shape == (8, 16, 4)


@pytest.mark.parametrize("argv", [
    ["--depth-world", "1"],
    ["--depth", "0.1", "--depth-world", "1", "--width-world", "2"],
    ["--bits", "32"],
    ["--depth", "nan"],
    ["--kernel", "magic"],
])
def test_usage_errors(cli, tmp_path, height, argv):
    """Contradictory or impossible options exit 2 and write nothing."""
    out = tmp_path / "n.png"
    res = cli("normal", height, "-o", out, *argv)
    assert res.code == 2, res.err
    assert res.err.strip().splitlines()[-1].startswith("bumptool: error: ")
    assert no_leftovers(tmp_path, str(out))


def test_unsupported_output_extension(cli, tmp_path, height):
    """An output extension bumptool cannot write is a usage error naming it."""
    assert_one_line_error(cli("normal", height, "-o", tmp_path / "n.jpg"), 2, tmp_path / "n.jpg")


def test_depth_world(cli, tmp_path, height):
    """--depth-world D --width-world W is the same as --depth D/W."""
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    assert cli("normal", height, "-o", a, "--depth", "0.025").code == 0
    res = cli("normal", height, "-o", b, "--depth-world", "0.5", "--width-world", "20", "--json")
    assert res.code == 0 and json.loads(res.out)["options"]["depth"] == 0.025
    np.testing.assert_array_equal(pypng(a)[0], pypng(b)[0])


def test_batch_one_bad_file(cli, tmp_path, height):
    """In batch mode a bad file does not stop the others; the summary names it; exit 1; JSON Lines."""
    src = tmp_path / "src"
    src.mkdir()
    for name in ("a_height.png", "c_height.png"):
        (src / name).write_bytes(height.read_bytes())
    (src / "b_height.png").write_text("not a png")
    outdir = tmp_path / "out"
    outdir.mkdir()
    res = cli("normal", str(src / "*_height.png"), "-o", str(outdir / "{stem}_n.png"), "-j", "2", "--json")
    assert res.code == 1
    assert "b_height.png" in res.err and "2 done, 1 failed" in res.err
    assert sorted(p.name for p in outdir.iterdir()) == ["a_height_n.png", "c_height_n.png"]
    reports = [json.loads(line) for line in res.out.splitlines()]
    assert sorted(r["ok"] for r in reports) == [False, True, True]


def test_json_report(cli, tmp_path, height):
    """--json prints one object with inputs, outputs, options, per-stage seconds and warnings."""
    out = tmp_path / "n.png"
    res = cli("normal", height, "-o", out, "--json", "--kernel", "central")
    r = json.loads(res.out)
    assert r["inputs"] == [str(height)] and r["outputs"] == [str(out)]
    assert r["options"]["kernel"] == "central" and set(r["seconds"]) == {"read", "normal", "write"}
    assert r["warnings"] == [] and r["results"]["bits_out"] == 16


def test_banding_warning(cli, tmp_path):
    """An 8-bit height at a depth where a code step is > 2 deg warns with the angle and suggests 16-bit."""
    h = tmp_path / "h8.png"
    write_image(h, np.random.default_rng(0).random((256, 256)), bits=8)
    res = cli("normal", h, "-o", tmp_path / "n.png", "--json")
    w = json.loads(res.out)["warnings"]
    assert len(w) == 1 and "2.87 degrees" in w[0] and "16-bit" in w[0]
    res = cli("normal", h, "-o", tmp_path / "n.png", "--json", "--depth", "0.01")
    assert json.loads(res.out)["warnings"] == []


def test_replaces_existing_output_and_is_deterministic(cli, tmp_path, height):
    """An existing output is replaced, and reruns give identical bytes."""
    out = tmp_path / "n.png"
    out.write_bytes(b"old")
    assert cli("normal", height, "-o", out).code == 0
    first = out.read_bytes()
    assert first != b"old" and cli("normal", height, "-o", out).code == 0 and out.read_bytes() == first


def test_pack_metadata_and_alpha(cli, tmp_path, height):
    """pack writes 16-bit RGBA by default, A = 1 - h, and records depth/alpha/convention."""
    from bumptool.textures import read_relief_metadata

    out = tmp_path / "p.png"
    assert cli("pack", height, "-o", out, "--depth", "0.08").code == 0
    px, bits = pypng(out)
    hcodes, _ = pypng(height)
    assert bits == 16 and px.shape[2] == 4
    np.testing.assert_array_equal(px[..., 3], 65535 - hcodes[..., 0])
    meta = read_relief_metadata(out)
    assert meta["depth"] == 0.08 and meta["alpha"] == "depth" and meta["convention"] == "opengl"


def test_inspect_normal_map_and_height(cli, tmp_path, height):
    """inspect reports the convention guess, tiling, and near-zero angles against the source height."""
    n = tmp_path / "n.png"
    assert cli("normal", height, "-o", n, "--depth", "0.3").code == 0
    res = cli("inspect", n, "--height", height, "--json")
    r = json.loads(res.out)["results"]
    assert r["normal_map"] and r["convention_guess"]["convention"] == "opengl" and r["tiling"]["tiles"]
    assert r["compare"]["depth"] == 0.3 and r["compare"]["p95_deg"] < 0.05
    human = cli("inspect", n)
    assert human.code == 0 and "convention guess: opengl" in human.out and "32x32" in human.out


def test_help_shows_example(cli):
    """Each texture command's --help ends with an example."""
    for command in ("normal", "pack", "inspect"):
        res = cli(command, "--help")
        assert res.code == 0 and "example:" in res.out and f"bumptool {command} " in res.out


def test_verbose_shows_traceback(cli, tmp_path):
    """-v adds the traceback to a user error."""
    res = cli("normal", tmp_path / "missing.png", "-o", tmp_path / "n.png", "-v")
    assert res.code == 1 and "Traceback" in res.err


@pytest.mark.parametrize("kind", ["truncated", "zero", "crc"])
def test_damaged_png_one_line_at_fd_level(capfd, tmp_path, kind):
    """Damaged PNGs give exactly one stderr line even counting C libraries' own output (libpng prints otherwise)."""
    from bumptool.cli.main import main

    if kind == "crc":
        write_image(tmp_path / "full.png", np.random.default_rng(2).random((64, 64)), bits=16)
        data = bytearray((tmp_path / "full.png").read_bytes())
        data[len(data) // 2] ^= 0xFF
        bad = tmp_path / "crc.png"
        bad.write_bytes(bytes(data))
    else:
        bad = make_bad(tmp_path, kind)
    code = main(["normal", str(bad), "-o", str(tmp_path / "o.png")])
    err = capfd.readouterr().err
    assert code == 1 and len(err.strip().splitlines()) == 1 and str(bad) in err, err


def test_float_outputs(cli, tmp_path, height):
    """EXR normal maps and packs are float, unit length after decoding, and the pack's RGB equals the map."""
    from bumptool.conventions import decode_normals
    from bumptool.images import read_image

    n, p = tmp_path / "n.exr", tmp_path / "p.exr"
    assert cli("normal", height, "-o", n, "--convention", "directx").code == 0
    assert cli("pack", height, "-o", p, "--bits", "32", "--convention", "directx").code == 0
    ni, pi = read_image(n), read_image(p)
    assert ni.is_float and ni.bits == 32 and pi.is_float and pi.nchannels == 4
    normals = decode_normals(ni.pixels, convention="directx", normalize=False)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=-1), 1.0, atol=1e-5)
    np.testing.assert_array_equal(pi.pixels[..., :3], ni.pixels)
    hcodes, _ = pypng(height)
    np.testing.assert_allclose(pi.pixels[..., 3], 1 - hcodes[..., 0] / 65535.0, atol=1e-6)


def test_channel_and_invert(cli, tmp_path):
    """--channel picks the height channel of an RGB file (default luma); --invert reads white as deep."""
    rng = np.random.default_rng(4)
    g = rng.random((16, 16))
    rgb = np.zeros((16, 16, 3))
    rgb[..., 1] = g
    write_image(tmp_path / "rgb.png", rgb, bits=16)
    write_image(tmp_path / "g.png", g, bits=16)
    write_image(tmp_path / "inv.png", 1 - g, bits=16)
    outs = {}
    for name, argv in {"green": ["rgb.png", "--channel", "g"], "gray": ["g.png"],
                       "luma": ["rgb.png"], "inverted": ["inv.png", "--invert"]}.items():
        out = tmp_path / f"{name}_n.png"
        assert cli("normal", tmp_path / argv[0], *argv[1:], "-o", out, "--depth", "0.2").code == 0
        outs[name] = pypng(out)[0]
    np.testing.assert_array_equal(outs["green"], outs["gray"])
    assert np.abs(outs["inverted"] - outs["gray"]).max() <= 1  # 1 - g re-quantised: at most one code
    assert not np.array_equal(outs["luma"], outs["gray"])  # luma = 0.7152 g: a flatter map


def test_half_float_exr(cli, tmp_path, height):
    """--bits 16 with .exr writes half floats holding the encoded normal (not integer codes cast to half)."""
    from bumptool.images import read_image

    for command in ("normal", "pack"):
        out = tmp_path / f"{command}.exr"
        assert cli(command, height, "-o", out, "--bits", "16").code == 0
        img = read_image(out)
        assert img.is_float and img.bits == 16
        assert 0.0 <= img.pixels.min() and img.pixels.max() <= 1.0
        n = img.pixels[..., :3] * 2 - 1
        np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=2e-3)


def test_output_must_not_overwrite_input(cli, tmp_path, height):
    """-o naming the input (or pack's --normal) is a usage error and leaves the input untouched."""
    before = height.read_bytes()
    res = cli("normal", height, "-o", height)
    assert_one_line_error(res, 2, height)
    n = tmp_path / "n.png"
    assert cli("normal", height, "-o", n).code == 0
    assert_one_line_error(cli("pack", height, "--normal", n, "-o", n), 2, n)
    assert height.read_bytes() == before


SAMPLES = Path(__file__).resolve().parents[1] / "samples" / "textures"


def test_samples_are_small_tileable_and_consistent(cli, tmp_path):
    """Every sample is < 1 MiB and tiles; their normal maps tile and read as OpenGL; metal_normal is OpenGL."""
    from bumptool.inspection import inspect_file

    names = ["bricks_height.png", "bricks_color.png", "rivets_height.png", "sine_height.png",
             "metal_normal.png", "paint_color.png"]
    for name in names:
        path = SAMPLES / name
        assert path.stat().st_size < 1 << 20, name
        assert inspect_file(str(path))["tiling"]["tiles"], name
    metal = inspect_file(str(SAMPLES / "metal_normal.png"))
    assert metal["normal_map"] and metal["convention_guess"]["convention"] == "opengl"
    res = cli("normal", str(SAMPLES / "*_height.png"), "-o", str(tmp_path / "{stem}_n.png"), "--json")
    assert res.code == 0
    for stem in ("bricks_height", "rivets_height", "sine_height"):
        r = inspect_file(str(tmp_path / f"{stem}_n.png"))
        assert r["convention_guess"]["convention"] == "opengl" and r["tiling"]["tiles"], stem


@pytest.mark.parametrize("command", ["normal", "pack"])
def test_output_that_is_a_folder(cli, tmp_path, height, command):
    """-o naming an existing folder is one error line naming it (not an internal error), and no temp file is left."""
    out = tmp_path / "n.png"
    out.mkdir()
    res = cli(command, height, "-o", out)
    assert_one_line_error(res, 1, out)
    assert "internal error" not in res.err and out.is_dir() and not list(tmp_path.glob(".n.tmp-*"))


@pytest.mark.parametrize("template", ["{stem}_{bad}.png", "{stem}_{0}.png"])
def test_unknown_template_placeholder_is_usage_error(cli, tmp_path, height, template):
    """An -o template with a placeholder bumptool does not know is a usage error naming it, not an internal error."""
    res = cli("normal", height, "-o", tmp_path / template)
    assert res.code == 2, res.err
    lines = res.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bumptool: error: ") and "placeholder" in lines[0], res.err
    assert list(tmp_path.iterdir()) == [height]


def test_interrupt_stops_a_batch(cli, tmp_path, height, monkeypatch):
    """Ctrl-C in a batch (KeyboardInterrupt) exits 130 without starting the files still queued."""
    import bumptool.textures as textures

    for i in range(6):
        (tmp_path / f"h{i}.png").write_bytes(height.read_bytes())
    calls = []

    def interrupted(inp, out, **kw):
        calls.append(inp)
        if len(calls) == 1:
            raise KeyboardInterrupt
        return textures_make(inp, out, **kw)

    textures_make = textures.make_normal_map
    monkeypatch.setattr(textures, "make_normal_map", interrupted)
    res = cli("normal", str(tmp_path / "h*.png"), "-o", str(tmp_path / "out" / "{stem}_n.png"), "-j", "1")
    assert res.code == 130 and len(calls) <= 2, (res.code, calls)


@pytest.mark.parametrize("depth", ["-0.05", "0"])
def test_pack_refuses_a_depth_that_is_not_positive(cli, tmp_path, height, depth):
    """A pack records its depth for preview and build, which need S > 0; a negative S would also flip the RGB
    relief but not the alpha. So pack refuses S <= 0 (usage error, no file); --invert is the way to flip."""
    out = tmp_path / "p.png"
    res = cli("pack", height, "-o", out, "--depth", depth)
    assert res.code == 2 and "--depth" in res.err and "--invert" in res.err, res.err
    assert no_leftovers(tmp_path, str(out))


def test_inspect_warns_about_options_it_ignores(cli, tmp_path, height):
    """inspect --depth without --height says it is ignored instead of silently dropping it."""
    normal = tmp_path / "n.png"
    assert cli("normal", height, "-o", normal).code == 0
    r = cli("inspect", normal, "--depth", "0.2")
    assert r.code == 0
    assert "only apply with --height" in r.err
    assert "only apply with --height" not in cli("inspect", normal).err
