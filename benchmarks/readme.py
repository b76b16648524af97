"""Benchmarks write their measured numbers into README.md themselves, between marker lines

    <!-- bench:KEY -->
    ...
    <!-- /bench:KEY -->

so that every measured number in the README comes from the script that measures it (run with `--readme`).
"""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def update(key: str, text: str, readme: Path = README) -> None:
    """Replace the block `key` of the README with `text` (the block must exist: it says where the numbers go)."""
    body = readme.read_text()
    pat = re.compile(rf"(<!-- bench:{re.escape(key)} -->\n).*?(<!-- /bench:{re.escape(key)} -->)", re.S)
    if not pat.search(body):
        raise SystemExit(f"{readme}: no block <!-- bench:{key} --> ... <!-- /bench:{key} --> to write into")
    readme.write_text(pat.sub(lambda m: m.group(1) + text.rstrip("\n") + "\n" + m.group(2), body, count=1))
