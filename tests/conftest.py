"""Shared test fixtures: run the CLI in-process, and locate the dev-only npm oracles."""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from bumptool.cli.main import main

REPO = Path(__file__).resolve().parents[1]
NPM_DIR = REPO / ".npm-oracles" / "node_modules"


@dataclass
class CliResult:
    code: int
    out: str
    err: str


@pytest.fixture
def cli(capsys):
    """Call ``bumptool`` in-process: cli("normal", "h.png", "-o", "n.png") -> CliResult."""

    def run(*argv: str) -> CliResult:
        code = main([str(a) for a in argv])
        captured = capsys.readouterr()
        return CliResult(code, captured.out, captured.err)

    return run


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def npm_package(name: str) -> Path:
    """Path of an npm oracle package installed by `make test` (skip if absent outside CI)."""
    path = NPM_DIR / name
    if not path.exists():
        if os.environ.get("CI"):
            pytest.fail(f"npm oracle {name} missing: run `make setup`")
        pytest.skip(f"npm oracle {name} not installed (run `make setup`)")
    if shutil.which("node") is None:
        pytest.skip("node not on PATH")
    return path
