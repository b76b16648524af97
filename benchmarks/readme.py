"""Benchmarks write their measured numbers into the documentation themselves, between marker lines

    <!-- bench:KEY -->
    ...
    <!-- /bench:KEY -->

in README.md or a page of docs/ (most in docs/results.md), so that every measured number comes from the script
that measures it (run with `--readme`). A key lives in exactly one file.
"""

from __future__ import annotations

import re
from pathlib import Path

from shelftote.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def files() -> list[Path]:
    return [README, *sorted((ROOT / "docs").rglob("*.md"))]


def where(key: str) -> Path:
    """The one file holding the block `key`."""
    hits = [p for p in files() if p.is_file() and f"<!-- bench:{key} -->" in p.read_text()]
    if len(hits) != 1:
        raise InputError(None, f"block <!-- bench:{key} --> is in {len(hits)} files "
                               f"({', '.join(map(str, hits)) or 'none'}); it must be in exactly one")
    return hits[0]


def update(key: str, text: str, readme: Path | None = None) -> None:
    """Replace the block `key` with `text` (the block must exist: it says where the numbers go)."""
    readme = readme or where(key)
    body = readme.read_text()
    pat = re.compile(rf"(<!-- bench:{re.escape(key)} -->\n).*?(<!-- /bench:{re.escape(key)} -->)", re.S)
    if not pat.search(body):
        raise InputError(readme, f"no block <!-- bench:{key} --> ... <!-- /bench:{key} --> to write into")
    readme.write_text(pat.sub(lambda m: m.group(1) + text.rstrip("\n") + "\n" + m.group(2), body, count=1))


def block(key: str, readme: Path | None = None) -> str:
    """The text of the block `key` as it stands (for a benchmark that keeps some of it)."""
    readme = readme or where(key)
    m = re.search(rf"<!-- bench:{re.escape(key)} -->\n(.*?)<!-- /bench:{re.escape(key)} -->", readme.read_text(), re.S)
    if not m:
        raise InputError(readme, f"no block <!-- bench:{key} --> ... <!-- /bench:{key} -->")
    return m.group(1).rstrip("\n")
