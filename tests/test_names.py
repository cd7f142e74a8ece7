"""bumptool.names is the one home of every choice-name list: the CLI, the scene schema, the bench and the
preview's kernel ids all read it, and no other module writes a copy."""

from __future__ import annotations

import argparse
import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from bumptool import names
from bumptool.names import (
    ALPHA_MODES,
    BENCH_SUBJECTS,
    CHANNEL_CHOICES,
    CHANNELS,
    CONE_MODES,
    EDGE_MODES,
    HEIGHT_TECHNIQUES,
    KERNELS,
    LAYER_MODES,
    LAYERED_TECHNIQUES,
    MESH_OUTPUT_SUFFIXES,
    MESH_SUFFIXES,
    NORMAL_CONVENTIONS,
    NORMAL_MAP_TECHNIQUES,
    OUTPUT_BITS,
    PARALLAX_TECHNIQUES,
    PREVIEW_MODES,
    PREVIEW_TECHNIQUES,
    SHADINGS,
    TECHNIQUE_FAMILY,
    TECHNIQUE_ID,
    TECHNIQUE_TABLE,
    TECHNIQUES,
    UNWRAP_MODES,
    WEIGHTINGS,
)

PACKAGE = Path(names.__file__).resolve().parent
NAME_LISTS = {k: v for k, v in vars(names).items() if k.isupper() and isinstance(v, tuple) and k != "TECHNIQUE_TABLE"}


def test_every_list_is_unique_names():
    """Each list is a non-empty tuple of distinct values; every default is one of its list's names."""
    assert len(NAME_LISTS) >= 15
    for key, values in NAME_LISTS.items():
        assert values and len(set(values)) == len(values), key
    assert names.DEFAULT_KERNEL in KERNELS and names.DEFAULT_WEIGHTING in WEIGHTINGS
    assert names.DEFAULT_GLTF_TECHNIQUE in HEIGHT_TECHNIQUES


def test_names_module_imports_nothing():
    """names.py has no import statement at all, and importing it loads no numpy (the CLI's --help reads it)."""
    tree = ast.parse(Path(names.__file__).read_text())
    assert not [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    code = "import sys, json, bumptool.names; print(json.dumps('numpy' in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert json.loads(out) is False


def test_technique_lists_come_from_the_table():
    """Every technique list is a family selection of the one table, in the table's (contact-sheet) order."""
    order = [name for name, _family, _id in TECHNIQUE_TABLE]
    assert list(PREVIEW_TECHNIQUES) == order and list(TECHNIQUE_ID) == order
    ids = [kernel_id for _name, _family, kernel_id in TECHNIQUE_TABLE]
    assert len(set(ids)) == len(ids) and all(isinstance(i, int) and i >= 0 for i in ids)  # written, unique
    assert [TECHNIQUE_ID[n] for n in order] == ids
    for subset in (TECHNIQUES, LAYERED_TECHNIQUES, PARALLAX_TECHNIQUES, NORMAL_MAP_TECHNIQUES, HEIGHT_TECHNIQUES):
        assert sorted(subset, key=order.index) == list(subset), subset
    assert set(TECHNIQUES) == set(order) - {"reference"}
    assert {TECHNIQUE_FAMILY[n] for n in LAYERED_TECHNIQUES} == {"layered"}
    shifting = ("parallax", "layered", "cone")
    assert set(NORMAL_MAP_TECHNIQUES) == {n for n, f, _ in TECHNIQUE_TABLE if f in ("normal",) + shifting}
    assert set(HEIGHT_TECHNIQUES) == {n for n, f, _ in TECHNIQUE_TABLE if f in ("height",) + shifting}
    assert CHANNEL_CHOICES == ("auto",) + CHANNELS
    assert tuple(names.CONE_TECHNIQUE_MODE) == names.CONE_TECHNIQUES  # each cone technique steps by one mode
    assert sorted(names.CONE_TECHNIQUE_MODE.values()) == sorted(CONE_MODES)
    assert set(MESH_OUTPUT_SUFFIXES) <= set(MESH_SUFFIXES)


def test_kernel_ids_follow_the_table():
    """The render kernel's T_* ids, layer modes, shading ids, seed layers and derivative taps all follow names."""
    from bumptool.heightfield import _TAPS
    from bumptool.preview import techniques as tq
    from bumptool.preview.defaults import SEED_LAYERS

    consts = {n: getattr(tq, n) for n in dir(tq) if n.startswith("T_")}
    assert len(consts) == len(TECHNIQUE_TABLE)
    for name in PREVIEW_TECHNIQUES:
        key = "T_" + {"pom-zink": "zink"}.get(name, name).replace("-", "_").upper()
        assert consts.pop(key) == TECHNIQUE_ID[name], name
    assert not consts
    assert (tq.M_SEED, tq.M_AUTO, tq.M_RANGE) == tuple(LAYER_MODES.index(m) for m in ("seed", "auto", "range"))
    assert tuple(SEED_LAYERS) == LAYERED_TECHNIQUES
    assert tuple(_TAPS) == KERNELS


def _subcommand_choices() -> dict[tuple[str, str], tuple]:
    """(command, --option) -> choices, for every option with choices of every registered subcommand."""
    from bumptool.cli.main import build_parser

    parser = build_parser()
    subs = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = {}
    for command, sub in subs.choices.items():
        for action in sub._actions:
            if action.choices is not None and action.option_strings:
                out[(command, action.option_strings[-1])] = tuple(action.choices)
    return out


CLI_EXPECTED = {
    ("normal", "--kernel"): KERNELS, ("normal", "--edges"): EDGE_MODES, ("normal", "--convention"): NORMAL_CONVENTIONS,
    ("normal", "--channel"): CHANNEL_CHOICES, ("normal", "--bits"): OUTPUT_BITS,
    ("pack", "--kernel"): KERNELS, ("pack", "--edges"): EDGE_MODES, ("pack", "--alpha"): ALPHA_MODES,
    ("pack", "--channel"): CHANNEL_CHOICES, ("pack", "--bits"): OUTPUT_BITS,
    ("inspect", "--convention"): NORMAL_CONVENTIONS,
    ("gltf", "--alpha"): ALPHA_MODES, ("gltf", "--channel"): CHANNEL_CHOICES,
    ("gltf", "--technique"): HEIGHT_TECHNIQUES,
    ("gltf", "--unwrap"): UNWRAP_MODES, ("gltf", "--weighting"): WEIGHTINGS, ("tangents", "--weighting"): WEIGHTINGS,
    ("preview", "--alpha"): ALPHA_MODES, ("preview", "--convention"): NORMAL_CONVENTIONS,
    ("preview", "--shading"): SHADINGS, ("build", "--previews"): PREVIEW_MODES, ("bench", "--only"): BENCH_SUBJECTS,
}


def test_cli_choices_are_the_names():
    """Every CLI option with choices offers exactly one list of bumptool.names (no private copy)."""
    found = _subcommand_choices()
    for key, expected in CLI_EXPECTED.items():
        assert found.get(key) == expected, key
    lists = set(NAME_LISTS.values())
    strays = {key: choices for key, choices in found.items() if choices not in lists}
    assert not strays, f"CLI choices not from bumptool.names: {strays}"


def test_scene_schema_uses_the_names():
    """Every choice key of the scene schema accepts exactly a bumptool.names list."""
    from bumptool.pipeline import scene

    expected = {"technique": TECHNIQUES, "kernel": KERNELS, "edges": EDGE_MODES, "convention": NORMAL_CONVENTIONS,
                "alpha": ALPHA_MODES, "unwrap": UNWRAP_MODES, "weighting": WEIGHTINGS, "channel": CHANNEL_CHOICES,
                "cone": CONE_MODES}
    seen = set()
    for table in (scene._DEFAULT_KEYS, scene._MATERIAL_KEYS, scene._MESH_KEYS):
        for key, (kind, choices) in table.items():
            if kind == "str" and choices is not None:
                assert tuple(choices) == expected[key], key
                seen.add(key)
    assert seen == set(expected)
    assert scene.MESH_SUFFIXES == MESH_SUFFIXES and scene.PREVIEW_MODES == PREVIEW_MODES


def test_scene_rejects_a_name_outside_the_list(tmp_path):
    """A technique not in names.TECHNIQUES is a scene error that lists the names' techniques."""
    from bumptool.pipeline.scene import SceneError, load_scene

    (tmp_path / "h.png").write_bytes(b"")
    (tmp_path / "scene.toml").write_text('[materials.m]\ntechnique = "reference"\nheight = "h.png"\n')
    with pytest.raises(SceneError) as e:
        load_scene(tmp_path / "scene.toml")
    assert ", ".join(TECHNIQUES) in str(e.value)


def test_bench_subjects_are_the_names():
    """The bench runs names.BENCH_SUBJECTS, each from bumptool/bench/<subject>.py declaring that SUBJECT."""
    import importlib

    from bumptool import bench
    from bumptool.bench import runner

    assert bench.SUBJECTS is BENCH_SUBJECTS and runner.SUBJECTS is BENCH_SUBJECTS
    for subject in BENCH_SUBJECTS:
        assert (PACKAGE / "bench" / f"{subject}.py").is_file(), subject
        assert importlib.import_module(f"bumptool.bench.{subject}").SUBJECT == subject


def _literal_string_lists(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)) and len(node.elts) >= 2 and all(
                isinstance(e, ast.Constant) and isinstance(e.value, str) for e in node.elts):
            yield node.lineno, frozenset(e.value for e in node.elts)


def test_no_module_writes_a_copy_of_a_name_list():
    """No module but names.py spells out a whole choice list (a copy would drift)."""
    lists = {frozenset(v): k for k, v in NAME_LISTS.items() if all(isinstance(x, str) for x in v) and len(v) >= 2}
    copies = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "names.py":
            continue
        for line, values in _literal_string_lists(path):
            if values in lists:
                copies.append(f"{path.relative_to(PACKAGE.parent)}:{line} copies names.{lists[values]}")
    assert not copies, "\n".join(copies)
