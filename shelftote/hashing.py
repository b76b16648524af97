"""Content hashes that name the inputs of a measured number: a folder's every file (its relative path and bytes,
in sorted order), so that a result says exactly which data it was measured on and a cache can be checked by
what it holds rather than by the version that made it."""

from __future__ import annotations

import hashlib
from pathlib import Path

MAX_BYTES = 4 * 2**30  # folders larger than this (the real benchmark's 130 GB training set) are not hashed
MARKER = ".content-sha256"  # where a cache records the hash of what it holds (never itself hashed)


def _files(root: Path) -> list[Path]:
    out = []
    for p in root.rglob("*"):
        rel = p.relative_to(root)
        if any(part.startswith(".") for part in rel.parts) or not p.is_file():
            continue  # temporary and marker files, hidden folders
        out.append(p)
    return sorted(out, key=lambda p: p.relative_to(root).as_posix())


def tree_sha256(root: str | Path, max_bytes: int = MAX_BYTES) -> dict:
    """{"sha256": hex or None (over `max_bytes`), "files": n, "bytes": n} of every file below `root` (hidden
    ones left out); a single file is hashed alone."""
    root = Path(root)
    files = [root] if root.is_file() else _files(root)
    total = sum(p.stat().st_size for p in files)
    if total > max_bytes:
        return {"sha256": None, "files": len(files), "bytes": total}
    h = hashlib.sha256()
    for p in files:
        rel = p.name if p == root else p.relative_to(root).as_posix()
        h.update(rel.encode() + b"\0" + str(p.stat().st_size).encode() + b"\0")
        with open(p, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
    return {"sha256": h.hexdigest(), "files": len(files), "bytes": total}


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
