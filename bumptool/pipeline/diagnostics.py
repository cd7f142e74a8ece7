"""Scene-file diagnostics: line numbers for TOML keys, "did you mean", error collection.

``tomllib`` reports no positions for keys, so :func:`key_lines` scans the text
once for table headers and ``key =`` lines; :class:`Checker` collects every
problem as ``line N: dotted.key: message`` and raises one :class:`SceneError`.
"""

from __future__ import annotations

import difflib
import re
from pathlib import Path

from bumptool.errors import BumptoolError


class SceneError(BumptoolError):
    """A problem in the scene file; the message starts with ``line N: key:``; ``all_errors`` lists every one."""

    all_errors: list[str] = []


_PART = r"""(?:[A-Za-z0-9_-]+|"[^"]*"|'[^']*')"""
_KEY_LINE = re.compile(rf"^({_PART}(?:\s*\.\s*{_PART})*)\s*=")
"""A ``key =`` line: bare or quoted parts joined by dots (group 1 = the dotted key)."""


def key_lines(text: str) -> dict[tuple[str, ...], int]:
    """Map each table header and key (as a tuple of names) to its 1-based line number."""
    out: dict[tuple[str, ...], int] = {}
    table: tuple[str, ...] = ()
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith("["):
            inner = line.strip("[]").split("]")[0] if not line.startswith("[[") else line[2:].split("]]")[0]
            table = _split_key(inner)
            for i in range(1, len(table) + 1):  # [materials.x] also places 'materials' (for errors about it)
                out.setdefault(table[:i], number)
            continue
        m = _KEY_LINE.match(line)
        if m:
            key = table + _split_key(m.group(1))
            for i in range(len(table) + 1, len(key) + 1):
                out.setdefault(key[:i], number)
    return out


def _split_key(text: str) -> tuple[str, ...]:
    parts = re.findall(r'"([^"]*)"|\'([^\']*)\'|([A-Za-z0-9_-]+)', text)
    return tuple(a or b or c for a, b, c in parts)


def did_you_mean(word: str, choices) -> str:
    """' (did you mean 'x'?)' for the closest choice, or ''."""
    choices = list(choices)
    same_but_case = [c for c in choices if isinstance(word, str) and c.lower() == word.lower()]
    close = same_but_case or difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


class Checker:
    """Collects errors keyed by their dotted key; :meth:`raise_if_any` raises the first (and counts the rest)."""

    def __init__(self, path: Path, text: str):
        self.path = path
        self.lines = key_lines(text)
        self.errors: list[str] = []

    def line_of(self, key: tuple[str, ...]) -> int:
        for i in range(len(key), 0, -1):
            if key[:i] in self.lines:
                return self.lines[key[:i]]
        return 0

    def error(self, key: tuple[str, ...], message: str) -> None:
        self.errors.append(f"line {self.line_of(key)}: {'.'.join(key)}: {message}")

    def raise_if_any(self) -> None:
        if self.errors:
            more = f" (and {len(self.errors) - 1} more)" if len(self.errors) > 1 else ""
            err = SceneError(self.errors[0] + more, self.path)
            err.all_errors = list(self.errors)
            raise err
