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


_MEMO: dict = {}  # (root, max_bytes, every file's path, size and mtime) -> the result: read once per process


def tree_sha256(root: str | Path, max_bytes: int = MAX_BYTES) -> dict:
    """{"sha256": hex or None (over `max_bytes`), "files": n, "bytes": n} of every file below `root` (hidden
    ones left out); a single file is hashed alone. A folder whose files have not changed (path, size, mtime) since
    it was last hashed in this process is not read again (the mini benchmark's check, then each method's
    results.json)."""
    root = Path(root)
    files = [root] if root.is_file() else _files(root)
    stats = [p.stat() for p in files]
    key = (str(root.resolve()), max_bytes, tuple((str(p), st.st_size, st.st_mtime_ns) for p, st in zip(files, stats)))
    if key not in _MEMO:
        _MEMO.clear()  # one folder's at a time: keys hold every path
        _MEMO[key] = _hash(root, files, stats, max_bytes)
    return dict(_MEMO[key])


def _hash(root: Path, files: list[Path], stats: list, max_bytes: int) -> dict:
    total = sum(st.st_size for st in stats)
    if total > max_bytes:
        return {"sha256": None, "files": len(files), "bytes": total}
    h = hashlib.sha256()
    for p, st in zip(files, stats):
        rel = p.name if p == root else p.relative_to(root).as_posix()
        h.update(rel.encode() + b"\0" + str(st.st_size).encode() + b"\0")
        _update(h, p)
    return {"sha256": h.hexdigest(), "files": len(files), "bytes": total}


def _update(h, path: Path) -> None:
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)


def file_sha256(path: str | Path) -> str:
    """sha256 of one file, read in 1 MB blocks (downloads, weights, journal seals)."""
    h = hashlib.sha256()
    _update(h, Path(path))
    return h.hexdigest()


def file_matches(path: str | Path, size: int | None, sha256: str | None) -> bool:
    """Whether `path` is a file of the recorded size and sha256 (None: not recorded, not checked); the size is
    checked first, so a file of another size is not read."""
    path = Path(path)
    if not path.is_file() or (size is not None and path.stat().st_size != size):
        return False
    return sha256 is None or file_sha256(path) == sha256
