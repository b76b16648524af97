"""The annotation tools' front-end library ships with the package (annotate/frontend.py): fetched from a registry
(here a local server) and checked against the lock's integrity, refused when it does not match, and carried
inside a built wheel, so that a pip install serves the tools without npm."""

import base64
import hashlib
import http.server
import io
import subprocess
import sys
import tarfile
import threading
import zipfile
from pathlib import Path

import pytest

from annotate import frontend

ROOT = Path(__file__).resolve().parents[1]


def _tarball(files: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
        for name, data in files.items():
            info = tarfile.TarInfo(f"package/{name}")
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    return buf.getvalue()


def _integrity(data: bytes) -> str:
    return "sha512-" + base64.b64encode(hashlib.sha512(data).digest()).decode()


@pytest.fixture
def registry(tmp_path):
    """A local registry serving three-9.9.9.tgz, the way registry.npmjs.org lays tarballs out."""
    files = {f: f"// {f}\n".encode() for f in frontend.FILES}
    data = _tarball(files)
    (tmp_path / "reg" / "three" / "-").mkdir(parents=True)
    (tmp_path / "reg" / "three" / "-" / "three-9.9.9.tgz").write_bytes(data)
    handler = lambda *a, **k: http.server.SimpleHTTPRequestHandler(*a, directory=str(tmp_path / "reg"), **k)  # noqa: E731
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}", data, files
    httpd.shutdown()
    httpd.server_close()


def test_install_from_a_registry_checks_the_lock_integrity(registry, tmp_path, monkeypatch):
    url, data, files = registry
    monkeypatch.setattr(frontend, "pinned", lambda lock=None: ("9.9.9", _integrity(data)))
    monkeypatch.setattr(frontend, "FILE_SHA256", {"9.9.9": {f: hashlib.sha256(b).hexdigest() for f, b in files.items()}})
    monkeypatch.setattr(frontend, "NODE_MODULES", tmp_path / "no-npm-tree")
    monkeypatch.setattr(frontend, "VENDOR", tmp_path / "no-copy")
    dest = frontend.install(tmp_path / "vendor" / "three", registry=url)
    assert frontend.installed(dest) == "9.9.9"
    assert all((dest / f).read_bytes() == files[f] for f in frontend.FILES)
    assert sorted(p.name for p in (tmp_path / "vendor").iterdir()) == ["three"]  # no temporary left


def test_a_tarball_that_does_not_match_the_lock_is_refused(registry, tmp_path, monkeypatch):
    url, data, _ = registry
    monkeypatch.setattr(frontend, "pinned", lambda lock=None: ("9.9.9", _integrity(data + b"x")))
    monkeypatch.setattr(frontend, "NODE_MODULES", tmp_path / "no-npm-tree")
    monkeypatch.setattr(frontend, "VENDOR", tmp_path / "no-copy")
    with pytest.raises(ValueError, match="does not match"):
        frontend.install(tmp_path / "vendor" / "three", registry=url)
    assert not (tmp_path / "vendor" / "three").exists()
    assert not list((tmp_path / "vendor").iterdir())


def test_the_wheel_carries_the_page_and_the_library(tmp_path):
    if frontend.find() is None:
        pytest.skip("no copy of the pinned three.js here to build from (and no registry in tests)")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", str(ROOT),
                        "-w", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    names = zipfile.ZipFile(next(tmp_path.glob("shelftote-*.whl"))).namelist()
    for f in ("annotate/web/index.html", "annotate/web/app.js", "annotate/web/style.css",
              *(f"annotate/web/vendor/three/{x}" for x in (*frontend.FILES, "VERSION"))):
        assert f in names, f
