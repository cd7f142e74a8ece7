"""The test suite's own contract: with CI set a missing oracle fails and hypothesis is derandomized; without it
an oracle check that cannot run skips only itself, after every other assert of its test has run."""

from __future__ import annotations

import ast
from pathlib import Path

pytest_plugins = ["pytester"]

TESTS = Path(__file__).resolve().parent

INNER = '''
import os

import conftest
from hypothesis import given, settings, strategies as st


def test_structural_assert_runs_without_the_oracle():
    assert conftest.npm_package_or_defer("no-such-oracle") is None
    assert 1 + 1 == 3, "structural assert ran"


def test_oracle_check_left_out_is_reported():
    assert conftest.npm_package_or_defer("no-such-oracle") is None
    assert 1 + 1 == 2


def test_oracle_whose_answer_is_needed():
    conftest.npm_package("no-such-oracle")
    raise AssertionError("not reached")


@given(st.integers())
def test_profile(x):
    assert settings.default.derandomize is bool(os.environ.get("CI"))
    assert (settings.default.database is None) is bool(os.environ.get("CI"))
'''


def _run(pytester, monkeypatch, ci: bool):
    if ci:
        monkeypatch.setenv("CI", "1")
    else:
        monkeypatch.delenv("CI", raising=False)
    pytester.makeconftest((TESTS / "conftest.py").read_text())
    pytester.makepyfile(test_inner=INNER)
    return pytester.runpytest_subprocess("-p", "no:cacheprovider", "-rs")


def test_outside_ci_only_the_oracle_check_is_skipped(pytester, monkeypatch):
    """Without CI: a structural failure still fails, a passing test whose oracle is absent is a named skip."""
    result = _run(pytester, monkeypatch, ci=False)
    result.assert_outcomes(passed=1, failed=1, skipped=2)
    out = result.stdout.str()
    assert "structural assert ran" in out
    assert "every other assert passed; not checked: npm oracle no-such-oracle not installed" in out


def test_in_ci_a_missing_oracle_fails(pytester, monkeypatch):
    """With CI=1 each test that needs the missing oracle fails (none skips) and hypothesis is derandomized."""
    result = _run(pytester, monkeypatch, ci=True)
    result.assert_outcomes(passed=1, failed=3)
    assert result.stdout.str().count("with CI set every oracle must run") >= 3


def test_ci_run_sets_ci():
    """.ci/run exports CI=1 before `make test`."""
    lines = (TESTS.parent / ".ci" / "run").read_text().splitlines()
    assert lines.index("export CI=1") < lines.index("make test")


def test_no_given_test_opts_out_of_derandomize():
    """No @settings(...) in the suite sets derandomize=False (it would override the CI profile)."""
    bad = []
    for path in TESTS.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.keyword) and node.arg == "derandomize" and not (
                    isinstance(node.value, ast.Constant) and node.value.value is True):
                bad.append(f"{path.name}:{node.value.lineno}")
    assert not bad, bad
