"""Errors that reach the user as one line: ``bumptool: error: FILE: what is wrong``."""

from __future__ import annotations

import os


class BumptoolError(Exception):
    """A failure caused by the input or the environment, not by a bug.

    The CLI prints it as one line on stderr and exits with ``exit_code``
    (1: the work failed). ``path`` names the file the problem is about.
    """

    exit_code = 1

    def __init__(self, message: str, path: str | os.PathLike | None = None):
        super().__init__(message)
        self.message = message
        self.path = None if path is None else os.fspath(path)

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class UsageError(BumptoolError):
    """Options that contradict each other or are out of range (exit code 2)."""

    exit_code = 2
