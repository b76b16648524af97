"""The one error type that user-facing code raises for bad input.

The CLI turns it into a single line on stderr and exit code 2; everything else is a bug and keeps its
traceback.
"""

from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """Bad user input: which file, which row (optional), what is wrong."""

    def __init__(self, path: str | Path | None, message: str, row: int | None = None):
        self.path = None if path is None else str(path)
        self.row = row
        self.message = message
        super().__init__(self.line())

    def line(self) -> str:
        where = ""
        if self.path is not None:
            where = self.path
            if self.row is not None:
                where += f", row {self.row}"
            where += ": "
        return where + self.message
