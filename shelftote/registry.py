"""The dataset registry: records as data (`datasets.json` beside this file), one per dataset.

A record has a name, a title, a license, its files (relative name, canonical URLs, size and sha256 where
known), whether the file is an archive to extract, and the converter that turns the download into the
canonical format (None: the layout is kept, e.g. ARC 2017 affordance data)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .errors import InputError


@dataclass(frozen=True)
class FileRecord:
    name: str
    urls: tuple[str, ...]
    size: int | None = None
    sha256: str | None = None


@dataclass(frozen=True)
class DatasetRecord:
    name: str
    title: str
    license: str
    files: tuple[FileRecord, ...]
    converter: str | None = None
    convert_options: dict = field(default_factory=dict)
    archive: bool = False
    generated: str | None = None
    note: str = ""

    @property
    def known_size(self) -> int | None:
        sizes = [f.size for f in self.files]
        return None if any(s is None for s in sizes) else sum(sizes)


def load(path: Path | None = None) -> dict[str, DatasetRecord]:
    """The packaged registry, or the JSON file named by $SHELFTOTE_REGISTRY (a private registry, e.g. for an
    institute's own mirror, or tests)."""
    import os

    from .textfiles import load_json, reading

    path = Path(path or os.environ.get("SHELFTOTE_REGISTRY") or Path(__file__).with_name("datasets.json"))
    raw = load_json(path)
    with reading(path):
        return _records(raw)


def _records(raw: dict) -> dict:
    out = {}
    for d in raw["datasets"]:
        files = tuple(FileRecord(f["name"], tuple(f["urls"]), f.get("size"), f.get("sha256")) for f in d["files"])
        out[d["name"]] = DatasetRecord(d["name"], d["title"], d["license"], files, d.get("converter"),
                                       d.get("convert_options", {}), d.get("archive", False), d.get("generated"),
                                       d.get("note", ""))
    return out


def get(name: str) -> DatasetRecord:
    reg = load()
    if name not in reg:
        raise InputError(None, f"unknown dataset {name!r}; known: {', '.join(sorted(reg))} (shelftote download --list)")
    return reg[name]


def recognise(folder: str | Path, converter: str) -> DatasetRecord | None:
    """The registered dataset (of `converter`) that `folder` holds a copy of, by content: the record's files
    under its named scenes (the keys of its `scene_names` option) present with the record's size and sha256, in
    `folder` or, where `folder` is one such scene, in that scene. A copy of the APC 2016 sample, say, converts
    then under the benchmark's own scene names."""
    from .hashing import file_matches

    folder = Path(folder)
    for rec in load().values():
        names = rec.convert_options.get("scene_names") or {}
        if rec.converter != converter or not names or rec.archive:
            continue
        root, scenes = (folder.parent, {folder.name}) if folder.name in names else (folder, set(names))
        files = [f for f in rec.files if f.sha256 and f.name.split("/")[0] in scenes]
        if files and all(file_matches(root / f.name, f.size, f.sha256) for f in files):
            return rec
    return None
