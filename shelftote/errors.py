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


def exit_status(prog: str, e: BaseException, no_space: str = "what was being written was removed") -> int:
    """The exit status of a command stopped by `e`, after its one line on stderr (`prog: what`): 2 for bad input
    and unusable paths, 0 when the reader of our output stopped early (`... | head`), 130 when interrupted.
    Anything else is re-raised: a bug keeps its traceback."""
    import errno
    import os
    import sys

    if isinstance(e, InputError):
        print(f"{prog}: {e.line()}", file=sys.stderr)
        return 2
    if isinstance(e, BrokenPipeError):  # not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second complaint at exit
        return 0
    if isinstance(e, FileExistsError):  # a file where a folder is to be made, or a result not to be overwritten
        where = e.filename or e
        what = "is a file, not a folder" if e.filename and Path(e.filename).is_file() else "already exists"
        print(f"{prog}: {where}: {what}", file=sys.stderr)
        return 2
    if isinstance(e, OSError) and e.errno == errno.ENOSPC:
        print(f"{prog}: {e.filename or 'the output'}: no space left on device ({no_space})", file=sys.stderr)
        return 2
    if isinstance(e, OSError) and e.filename is not None:  # an unusable path the user gave (no permission ...)
        print(f"{prog}: {e.filename}: {e.strerror or e}", file=sys.stderr)
        return 2
    if isinstance(e, KeyboardInterrupt):
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    raise e
