"""shelftote download against local HTTP servers on 127.0.0.1 started here (bounded, loopback only)."""

import hashlib
import http.server
import io
import json
import os
import signal
import subprocess
import sys
import tarfile
import threading
import time
import zipfile

import pytest

from shelftote import download as dl
from shelftote.errors import InputError


class Server:
    """Serves `files` (path -> bytes). Knobs: range support, answer 500 to the first `fail` requests, drop the
    connection after `cut` bytes on the first request, stall for `stall_s` after `stall_at` bytes, throttle."""

    def __init__(self, files, range_ok=True, fail=0, cut=None, stall_at=None, stall_s=0.0, throttle_s=0.0):
        self.files, self.range_ok, self.fail, self.cut = files, range_ok, fail, cut
        self.stall_at, self.stall_s, self.throttle_s = stall_at, stall_s, throttle_s
        self.requests = []
        srv = self

        class H(http.server.BaseHTTPRequestHandler):
            def log_message(self, *a):
                pass

            def do_GET(self):
                srv.requests.append((self.path, self.headers.get("Range")))
                if srv.fail > 0:
                    srv.fail -= 1
                    self.send_error(500, "try later")
                    return
                data = srv.files.get(self.path)
                if data is None:
                    self.send_error(404)
                    return
                start = 0
                rng = self.headers.get("Range")
                if rng and srv.range_ok:
                    start = int(rng.split("=")[1].split("-")[0])
                    if start >= len(data):
                        self.send_error(416)
                        return
                    self.send_response(206)
                    self.send_header("Content-Range", f"bytes {start}-{len(data) - 1}/{len(data)}")
                else:
                    self.send_response(200)
                self.send_header("Content-Length", str(len(data) - start))
                self.end_headers()
                body = data[start:]
                cut = srv.cut
                srv.cut = None
                sent = 0
                for i in range(0, len(body), 4096):
                    if cut is not None and sent >= cut:
                        return  # connection dropped mid-file
                    if srv.stall_at is not None and sent >= srv.stall_at:
                        srv.stall_at = None
                        time.sleep(srv.stall_s)
                    try:
                        self.wfile.write(body[i:i + 4096])
                    except (BrokenPipeError, ConnectionResetError):
                        return
                    sent += 4096
                    if srv.throttle_s:
                        time.sleep(srv.throttle_s)

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), H)
        self.httpd.daemon_threads = True
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()
        self.base = f"http://127.0.0.1:{self.httpd.server_address[1]}"

    def close(self):
        self.httpd.shutdown()
        self.httpd.server_close()


def _registry(tmp_path, name, files, archive=False, base=None, sizes=True):
    recs = [{"name": name, "title": "test", "license": "test", "archive": archive, "converter": None,
             "files": [{"name": n, "size": len(b) if sizes else None, "sha256": hashlib.sha256(b).hexdigest(),
                        "urls": [f"{base}/{n}"]} for n, b in files.items()]}]
    p = tmp_path / "registry.json"
    p.write_text(json.dumps({"version": 1, "datasets": recs}))
    return p


@pytest.fixture
def blob():
    return os.urandom(300_000)


def _opt(tmp_path, **kw):
    kw.setdefault("retries", 3)
    kw.setdefault("backoff_s", 0.05)
    kw.setdefault("timeout_s", 5.0)
    return dl.Options(dest=tmp_path / "data", quiet=True, **kw)


@pytest.mark.parametrize("range_ok", [True, False])
def test_dropped_connection_resumes(tmp_path, monkeypatch, blob, range_ok):
    srv = Server({"/d/a.bin": blob}, range_ok=range_ok, cut=100_000)
    try:
        monkeypatch.setenv("SHELFTOTE_REGISTRY", str(_registry(tmp_path, "t", {"a.bin": blob}, base=srv.base + "/d")))
        root = dl.download("t", _opt(tmp_path))
        assert (root / "raw" / "a.bin").read_bytes() == blob
        assert dl.is_present(tmp_path / "data", "t")
        ranges = [r for _, r in srv.requests]
        assert ranges[0] is None and ranges[1] is not None and ranges[1].startswith("bytes=")
        assert not list((root / "raw").glob("*.part"))
    finally:
        srv.close()


def test_killed_process_resumes(tmp_path, blob):
    big = blob * 10  # 3 MB, throttled to take a few seconds
    srv = Server({"/d/big.bin": big}, throttle_s=0.002)
    try:
        env = dict(os.environ, SHELFTOTE_REGISTRY=str(_registry(tmp_path, "t", {"big.bin": big}, base=srv.base + "/d")))
        proc = subprocess.Popen([sys.executable, "-m", "shelftote.cli", "download", "t", "--dest", str(tmp_path / "data")],
                                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        part = tmp_path / "data" / "t" / "raw" / "big.bin.part"
        deadline = time.time() + 60
        while (not part.exists() or part.stat().st_size < len(big) // 3) and time.time() < deadline:
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        assert part.exists() and 0 < part.stat().st_size < len(big)
        assert not dl.is_present(tmp_path / "data", "t")
        srv.throttle_s = 0
        p = subprocess.run([sys.executable, "-m", "shelftote.cli", "download", "t", "--dest", str(tmp_path / "data")],
                           env=env, capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
        assert (tmp_path / "data" / "t" / "raw" / "big.bin").read_bytes() == big
        assert srv.requests[-1][1] is not None  # the second run asked for the rest only
    finally:
        srv.close()


def test_corrupted_byte_is_detected(tmp_path, monkeypatch, blob):
    bad = bytearray(blob)
    bad[1234] ^= 0xFF
    srv = Server({"/d/a.bin": bytes(bad), "/d/b.bin": b"fine"})
    try:
        monkeypatch.setenv("SHELFTOTE_REGISTRY", str(_registry(tmp_path, "t", {"b.bin": b"fine", "a.bin": blob}, base=srv.base + "/d")))
        with pytest.raises(dl.DownloadError, match="sha256 mismatch"):
            dl.download("t", _opt(tmp_path))
        raw = tmp_path / "data" / "t" / "raw"
        assert (raw / "b.bin").read_bytes() == b"fine"  # what was verified stays
        assert not (raw / "a.bin").exists() and not (raw / "a.bin.part").exists()
        assert not dl.is_present(tmp_path / "data", "t")
    finally:
        srv.close()


def test_500_then_200_retries(tmp_path, monkeypatch, blob):
    srv = Server({"/d/a.bin": blob}, fail=2)
    try:
        monkeypatch.setenv("SHELFTOTE_REGISTRY", str(_registry(tmp_path, "t", {"a.bin": blob}, base=srv.base + "/d")))
        dl.download("t", _opt(tmp_path))
        assert len(srv.requests) == 3
    finally:
        srv.close()


def test_stalled_server_times_out_and_resumes(tmp_path, monkeypatch, blob):
    srv = Server({"/d/a.bin": blob}, stall_at=50_000, stall_s=3.0)
    try:
        monkeypatch.setenv("SHELFTOTE_REGISTRY", str(_registry(tmp_path, "t", {"a.bin": blob}, base=srv.base + "/d")))
        t = time.time()
        dl.download("t", _opt(tmp_path, timeout_s=0.5))
        assert time.time() - t < 3.0  # it gave up on the stalled connection and resumed on a new one
        assert (tmp_path / "data" / "t" / "raw" / "a.bin").read_bytes() == blob
    finally:
        srv.close()


def test_unreachable_host_one_line(tmp_path):
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there
    env = dict(os.environ, SHELFTOTE_REGISTRY=str(_registry(tmp_path, "t", {"a.bin": b"x"}, base=f"http://127.0.0.1:{port}/d")))
    p = subprocess.run([sys.executable, "-m", "shelftote.cli", "download", "t", "--dest", str(tmp_path / "data"),
                        "--retries", "1"], env=env, capture_output=True, text=True)
    assert p.returncode != 0
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and f"http://127.0.0.1:{port}/d/a.bin" in lines[0] and "--mirror" in lines[0]


def test_write_error_mid_file(tmp_path, monkeypatch, blob):
    srv = Server({"/d/a.bin": blob})
    real_open = open
    written = {"n": 0}

    class Failing(io.FileIO):
        def write(self, b):
            written["n"] += len(b)
            if written["n"] > 100_000:
                raise OSError(28, "No space left on device")
            return super().write(b)

    def fake_open(path, mode="r", *a, **k):
        if str(path).endswith(".part") and "b" in mode and ("a" in mode or "w" in mode):
            return Failing(path, mode.replace("b", ""))
        return real_open(path, mode, *a, **k)

    try:
        monkeypatch.setenv("SHELFTOTE_REGISTRY", str(_registry(tmp_path, "t", {"a.bin": blob}, base=srv.base + "/d")))
        monkeypatch.setattr("builtins.open", fake_open)
        with pytest.raises(dl.DownloadError, match="No space left"):
            dl.download("t", _opt(tmp_path))
        monkeypatch.setattr("builtins.open", real_open)
        raw = tmp_path / "data" / "t" / "raw"
        assert not (raw / "a.bin").exists() and (raw / "a.bin.part").exists()
        dl.download("t", _opt(tmp_path))  # space is back: it resumes
        assert (raw / "a.bin").read_bytes() == blob
    finally:
        srv.close()


def _zip_bytes(entries):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for n, b in entries.items():
            z.writestr(n, b)
    return buf.getvalue()


def test_archives_safe_and_truncated(tmp_path, monkeypatch):
    good = _zip_bytes({"data/a.txt": b"hello", "data/sub/b.txt": b"world"})
    evil = _zip_bytes({"../escape.txt": b"gotcha"})
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as t:
        info = tarfile.TarInfo("link")
        info.type, info.linkname = tarfile.SYMTYPE, "/etc/passwd"
        t.addfile(info)
    evil_tar = buf.getvalue()
    srv = Server({"/d/good.zip": good, "/d/evil.zip": evil, "/d/trunc.zip": good[: len(good) // 2], "/d/evil.tar": evil_tar})
    try:
        for name, data, err in (("good.zip", good, None), ("evil.zip", evil, "refusing entry '../escape.txt'"),
                                ("trunc.zip", good, "sha256 mismatch|truncated"), ("evil.tar", evil_tar, "refusing link")):
            reg = _registry(tmp_path, "z", {name: data}, archive=True, base=srv.base + "/d", sizes=False)
            monkeypatch.setenv("SHELFTOTE_REGISTRY", str(reg))
            dest = tmp_path / f"data-{name}"
            if err is None:
                root = dl.download("z", dl.Options(dest=dest, quiet=True))
                assert (root / "extracted" / "data" / "sub" / "b.txt").read_bytes() == b"world"
            else:
                with pytest.raises(dl.DownloadError, match=err):
                    dl.download("z", dl.Options(dest=dest, quiet=True, retries=0))
                assert not dl.is_present(dest, "z")
                assert not (tmp_path / "escape.txt").exists() and not (dest / "escape.txt").exists()
        # a truncated archive with no recorded hash is caught at extraction
        with pytest.raises(dl.DownloadError, match="truncated|damaged|neither"):
            (tmp_path / "t.zip").write_bytes(good[: len(good) // 2])
            dl.extract(tmp_path / "t.zip", tmp_path / "out")
    finally:
        srv.close()


def test_decompression_bomb_refused(tmp_path, monkeypatch):
    bomb = tmp_path / "bomb.zip"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("zeros.bin", b"\0" * (100 * 2**20))
    assert bomb.stat().st_size < 2**20
    with pytest.raises(dl.DownloadError, match="decompression bomb"):
        dl.extract(bomb, tmp_path / "out")
    assert not (tmp_path / "out").exists() and not (tmp_path / "out.partial").exists()
    monkeypatch.setenv("SHELFTOTE_MAX_EXTRACT_RATIO", "1e9")  # allowed on purpose
    dl.extract(bomb, tmp_path / "out")
    assert (tmp_path / "out" / "zeros.bin").stat().st_size == 100 * 2**20


def test_file_mirror_from_shared_and_verify(tmp_path):
    from tests.conftest import shared_path

    sample = shared_path("apc2016", "sample")
    mirror = tmp_path / "mirror"
    mirror.mkdir()
    (mirror / "apc2016-sample").symlink_to(sample)
    p = subprocess.run([sys.executable, "-m", "shelftote.cli", "download", "apc2016-sample", "--dest", str(tmp_path / "d"),
                        "--mirror", mirror.as_uri()], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    # the printed path is the converted dataset; info takes it, and the download's root too
    assert p.stdout.strip() == str(tmp_path / "d" / "apc2016-sample" / "canonical")
    for where in (p.stdout.strip(), tmp_path / "d" / "apc2016-sample"):
        q = subprocess.run([sys.executable, "-m", "shelftote.cli", "info", str(where), "--json"], capture_output=True,
                           text=True)
        assert json.loads(q.stdout)["frames"] == 15, q.stderr
    p = subprocess.run([sys.executable, "-m", "shelftote.cli", "verify", "apc2016-sample", "--dest", str(tmp_path / "d")],
                       capture_output=True, text=True)
    assert p.returncode == 0 and "all files verified" in p.stdout
    f = tmp_path / "d" / "apc2016-sample" / "raw" / "scene-0000" / "cam.info.txt"
    f.write_text(f.read_text() + " ")
    p = subprocess.run([sys.executable, "-m", "shelftote.cli", "verify", "apc2016-sample", "--dest", str(tmp_path / "d")],
                       capture_output=True, text=True)
    assert p.returncode == 1 and "cam.info.txt" in p.stderr
    p = subprocess.run([sys.executable, "-m", "shelftote.cli", "download", "--list", "--dest", str(tmp_path / "d")],
                       capture_output=True, text=True)
    assert "apc2016-sample" in p.stdout and "present" in p.stdout and "BSD-2-Clause" in p.stdout


def test_registry_records_match_shared_data():
    from shelftote.registry import load
    from tests.conftest import shared_path

    reg = load()
    root = shared_path("apc2016", "sample")
    files = {f.name: f for f in reg["apc2016-sample"].files}
    assert "scene-0000/frame-000000.color.png" in files and "calibration/shelf/cam.poses.A.txt" in files
    on_disk = sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())
    assert sorted(files) == on_disk
    for name, f in files.items():  # the recorded sizes and hashes are those of the real files
        data = (root / name).read_bytes()
        assert (len(data), hashlib.sha256(data).hexdigest()) == (f.size, f.sha256), name
    assert all(f.urls[0].startswith("https://raw.githubusercontent.com/andyzeng/apc-vision-toolbox/") for f in files.values())
    models = {f.name: f for f in reg["apc2016-models"].files}
    assert len([n for n in models if n.startswith("objects/")]) == 39
    assert sum(f.sha256 is None for f in models.values()) == 15
    with pytest.raises(InputError, match="unknown dataset"):
        from shelftote.registry import get

        get("nope")


def test_unsized_file_cut_off_is_not_recorded_complete(tmp_path, monkeypatch, blob):
    """Where the registry has no size, the length the server announced is checked: a file cut off mid-way is
    retried (resumed), and with no retry left it is not recorded in any manifest."""
    srv = Server({"/d/a.bin": blob}, cut=100_000)
    try:
        reg = _registry(tmp_path, "t", {"a.bin": blob}, base=srv.base + "/d", sizes=False)
        recs = json.loads(reg.read_text())
        recs["datasets"][0]["files"][0]["sha256"] = None  # nothing published: size and hash unknown
        reg.write_text(json.dumps(recs))
        monkeypatch.setenv("SHELFTOTE_REGISTRY", str(reg))
        with pytest.raises(dl.DownloadError, match="server announced 300000"):
            dl.download("t", _opt(tmp_path, retries=0))
        assert not dl.is_present(tmp_path / "data", "t")
        assert not (tmp_path / "data" / "t" / "raw" / "a.bin").exists()
        root = dl.download("t", _opt(tmp_path))  # resumes the partial file
        assert (root / "raw" / "a.bin").read_bytes() == blob
        m = json.loads((root / "manifest.json").read_text())["files"]["a.bin"]
        assert m["size"] == len(blob) and m["integrity"].startswith("recorded on first download")
    finally:
        srv.close()


def test_unpublished_archive_hash_recorded_on_first_download_then_verified(tmp_path, monkeypatch):
    good = _zip_bytes({"data/a.txt": b"hello"})
    srv = Server({"/d/big.zip": good[: len(good) // 2]})  # the origin serves a truncated archive, consistently
    try:
        reg = _registry(tmp_path, "z", {"big.zip": good}, archive=True, base=srv.base + "/d", sizes=False)
        recs = json.loads(reg.read_text())
        recs["datasets"][0]["files"][0]["sha256"] = None
        reg.write_text(json.dumps(recs))
        env = dict(os.environ, SHELFTOTE_REGISTRY=str(reg))
        cli = [sys.executable, "-m", "shelftote.cli"]
        p = subprocess.run(cli + ["download", "--list", "--dest", str(tmp_path / "data")], env=env,
                           capture_output=True, text=True)
        assert "unverified" in p.stdout and "records them" in p.stdout
        p = subprocess.run(cli + ["download", "z", "--dest", str(tmp_path / "data")], env=env, capture_output=True,
                           text=True)
        assert p.returncode != 0 and ("truncated" in p.stderr or "damaged" in p.stderr), p.stderr
        n = len(srv.requests)
        assert n == 2  # fetched once more before giving up
        assert not (tmp_path / "data" / "z" / "raw" / "big.zip").exists()  # the bad file blocks no re-run
        srv.files["/d/big.zip"] = good
        p = subprocess.run(cli + ["download", "z", "--dest", str(tmp_path / "data")], env=env, capture_output=True,
                           text=True)
        assert p.returncode == 0, p.stderr
        p = subprocess.run(cli + ["download", "--list", "--dest", str(tmp_path / "data")], env=env,
                           capture_output=True, text=True)
        assert "recorded" in p.stdout and "present" in p.stdout
        p = subprocess.run(cli + ["verify", "z", "--dest", str(tmp_path / "data")], env=env, capture_output=True,
                           text=True)
        assert p.returncode == 0 and "all files verified" in p.stdout
        f = tmp_path / "data" / "z" / "raw" / "big.zip"
        data = bytearray(f.read_bytes())
        data[10] ^= 0xFF
        f.write_bytes(bytes(data))
        p = subprocess.run(cli + ["verify", "z", "--dest", str(tmp_path / "data")], env=env, capture_output=True,
                           text=True)
        assert p.returncode == 1 and "sha256 mismatch (as recorded on its first download)" in p.stderr
    finally:
        srv.close()


def test_a_download_ends_with_a_one_line_summary(tmp_path, capsys):
    from shelftote.cli import main
    from tests.conftest import shared_path

    assert main(["download", "vpg2018", "--dest", str(tmp_path / "d"), "--mirror", str(shared_path("vpg2018").parent)]) == 0
    out = capsys.readouterr()
    assert out.out.strip() == str(tmp_path / "d" / "vpg2018" / "raw")
    line = out.err.strip().splitlines()[-1]
    assert line.startswith("vpg2018: 20 files,") and "checked against published hashes" in line
