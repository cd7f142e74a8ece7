"""Package faces only re-export: every ``__init__.py`` holds a docstring, imports and ``__all__`` (the root one
also ``__version__``); the code lives in modules named for their job."""

from __future__ import annotations

import ast
from pathlib import Path

import bumptool

PACKAGE = Path(bumptool.__file__).resolve().parent


def _holds_code(node: ast.stmt) -> bool:
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        return False
    if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
        return False  # a docstring
    if isinstance(node, ast.Assign) and [getattr(t, "id", None) for t in node.targets] in (["__all__"],
                                                                                          ["__version__"]):
        return False
    return True


def test_package_inits_only_re_export():
    """No __init__.py defines a function, a class or a value of its own."""
    inits = sorted(PACKAGE.rglob("__init__.py"))
    assert len(inits) >= 6
    code = [f"{p.relative_to(PACKAGE.parent)}:{node.lineno}" for p in inits
            for node in ast.parse(p.read_text()).body if _holds_code(node)]
    assert not code, code


def test_preview_face_re_exports_its_jobs():
    """bumptool.preview offers the same names as the modules that define them."""
    from bumptool import preview
    from bumptool.preview import inputs, measuring, options, running

    assert preview.render_preview is running.render_preview and preview.load_textures is inputs.load_textures
    assert preview.measure is measuring.measure and preview.parse_layers is options.parse_layers
    assert all(hasattr(preview, name) for name in preview.__all__)
