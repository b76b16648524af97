"""Reading the small text formats (JSON files, case files, action and throw logs, prediction CSVs, list files): a
missing file or one that is not UTF-8 text is one line naming it, and a CSV's header is checked before any row."""

from __future__ import annotations

import contextlib

import json
from pathlib import Path

from .errors import InputError


def read_text(path: str | Path) -> str:
    """The file's text (UTF-8)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "is a folder, not a file" if path.is_dir() else "file not found")
    try:
        return path.read_text()
    except UnicodeDecodeError as e:
        raise InputError(path, f"not a text file ({e.reason} at byte {e.start})") from None
    except OSError as e:
        raise InputError(path, f"cannot read ({e.strerror or e})") from None


def read_lines(path: str | Path) -> list[str]:
    """The file's lines (without line ends)."""
    return read_text(path).splitlines()


def csv_lines(path: str | Path, header: list[str]) -> list[str]:
    """The file's lines, the first being `header` (its fields compared stripped; else an error at row 1)."""
    lines = read_lines(path)
    if not lines or [h.strip() for h in lines[0].split(",")] != list(header):
        raise InputError(Path(path), "header must be " + ",".join(header), row=1)
    return lines


def load_json(path: str | Path, kind: type | None = dict):
    """A JSON file (a `kind` at the top, unless None); one clear line (file, line, what) when it is not."""
    path = Path(path)
    try:
        out = json.loads(read_text(path))
    except json.JSONDecodeError as e:
        raise InputError(path, f"invalid JSON at line {e.lineno}: {e.msg}") from None
    except RecursionError:
        raise InputError(path, "JSON nested too deeply") from None
    if kind is not None and not isinstance(out, kind):
        raise InputError(path, f"expected a JSON {'object' if kind is dict else kind.__name__} at the top, got "
                               f"{type(out).__name__}")
    return out


@contextlib.contextmanager
def reading(path: Path):
    """Turn a malformed file's KeyError / TypeError / ValueError ... while its content is used into one line
    naming the file."""
    try:
        yield
    except InputError:
        raise
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as e:
        what = f"missing key {e}" if isinstance(e, KeyError) else f"{type(e).__name__}: {e}"
        raise InputError(path, f"unexpected content ({what})") from None
