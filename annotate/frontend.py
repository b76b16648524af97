"""The annotation tools' front-end library (three.js), shipped inside the package: what `package-lock.json` pins,
taken from the npm registry's tarball (checked against the lock's sha512 integrity) or from an `npm ci` tree
beside it, and only the files the page imports (`build/three.module.js`, the OrbitControls addon, the license).

`pip install` puts them in the package (setup.py's build step calls `install`), so no npm is needed at run time;
`python -m annotate.frontend` does the same for a source checkout. Standard library only: setup.py loads this
file before anything is installed."""

from __future__ import annotations

import base64
import hashlib
import io
import json
import os
import shutil
import sys
import tarfile
import tempfile
import urllib.request
from pathlib import Path

WEB = Path(__file__).with_name("web")
VENDOR = WEB / "vendor" / "three"  # where the package carries the library
NODE_MODULES = WEB / "node_modules" / "three"  # a developer's `npm ci --prefix annotate/web`
FILES = ("build/three.module.js", "examples/jsm/controls/OrbitControls.js", "LICENSE")
REGISTRY = "https://registry.npmjs.org"


def pinned(lock: Path = WEB / "package-lock.json") -> tuple[str, str]:
    """(version, sha512 integrity) of three.js in the lock file."""
    entry = json.loads(lock.read_text())["packages"]["node_modules/three"]
    return entry["version"], entry["integrity"]


# sha256 of each file the page serves, taken from the pinned tarball (whose sha512 package-lock.json holds): a
# copy is served only when its files are these, so one edited after installation is not
FILE_SHA256 = {"0.170.0": {
    "build/three.module.js": "ce1fa418de16a19495a9f72495580e3015d7745c296d3ce0485897f902ddedfb",
    "examples/jsm/controls/OrbitControls.js": "80efaadea4f8a636a65fb0bd08bfef62f3d93a0bb94e2e7500f23176c5c07f4e",
    "LICENSE": "4c40a1ef62450b857c3b2aaf294936304cd552d965fbcd9d32d4c5bcf4ba4454",
}}


def installed(folder: Path) -> str | None:
    """The three.js version a folder holds (its package.json, or the marker `install` writes), when it has every
    file the page needs, each as the pinned release has it (FILE_SHA256)."""
    if not all((folder / f).is_file() for f in FILES):
        return None
    version = _version(folder)
    want = FILE_SHA256.get(version)
    if want is None or any(hashlib.sha256((folder / f).read_bytes()).hexdigest() != want[f] for f in FILES):
        return None
    return version


def _version(folder: Path) -> str | None:
    for meta in (folder / "package.json", folder / "VERSION"):
        if meta.is_file():
            text = meta.read_text()
            return json.loads(text)["version"] if meta.suffix == ".json" else text.strip()
    return None


def find() -> Path | None:
    """The folder to serve three.js from: the package's copy, else a matching `npm ci` tree."""
    version = pinned()[0]
    for folder in (VENDOR, NODE_MODULES):
        if installed(folder) == version:
            return folder
    return None


def _check(data: bytes, integrity: str) -> None:
    algo, _, want = integrity.partition("-")
    if algo != "sha512":  # what npm writes; a weaker algorithm in an edited lock is not accepted
        raise ValueError(f"package-lock.json's three.js integrity must be sha512-..., got {algo or integrity!r}")
    got = base64.b64encode(hashlib.new(algo, data).digest()).decode()
    if got != want:
        raise ValueError(f"three.js tarball {algo} {got} does not match package-lock.json's {want}")


def fetch_tarball(version: str, integrity: str, registry: str = REGISTRY, timeout: float = 60) -> bytes:
    url = f"{registry.rstrip('/')}/three/-/three-{version}.tgz"
    with urllib.request.urlopen(url, timeout=timeout) as r:
        data = r.read()
    _check(data, integrity)
    return data


def install(dest: Path = VENDOR, tarball: bytes | None = None, registry: str = REGISTRY) -> Path:
    """Put the pinned three.js files into `dest` (atomically: a temporary folder renamed at the end). The source:
    `tarball` (bytes of three-VERSION.tgz), else the checkout's own copy or `npm ci` tree where it matches, else
    the registry."""
    version, integrity = pinned()
    dest = Path(dest)
    if installed(dest) == version:
        return dest
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".partial", dir=dest.parent))
    local = next((f for f in (VENDOR, NODE_MODULES) if f.resolve() != dest.resolve() and installed(f) == version),
                 None)  # a source checkout's own copy, or its `npm ci` tree
    try:
        if tarball is None and local is not None:
            for f in FILES:
                (tmp / f).parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(local / f, tmp / f)
        else:
            data = tarball if tarball is not None else fetch_tarball(version, integrity, registry)
            _check(data, integrity)
            with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
                for f in FILES:
                    member = tar.extractfile(f"package/{f}")
                    if member is None:
                        raise ValueError(f"three-{version}.tgz has no package/{f}")
                    (tmp / f).parent.mkdir(parents=True, exist_ok=True)
                    (tmp / f).write_bytes(member.read())
        (tmp / "VERSION").write_text(version + "\n")
        for p in [tmp, *tmp.rglob("*")]:
            os.chmod(p, 0o755 if p.is_dir() else 0o644)
        if dest.exists():
            shutil.rmtree(dest)
        os.replace(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return dest


if __name__ == "__main__":
    try:
        print(install())
    except (OSError, ValueError, KeyError) as e:
        print(f"annotate.frontend: {e}", file=sys.stderr)
        sys.exit(2)
