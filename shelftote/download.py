"""`shelftote download`: fetch a registered dataset, verify it, extract it safely, convert it, and only then
write the manifest that marks it present.

Layout under DEST/NAME/: `raw/<relative name>` (the downloaded files; `.part` while incomplete),
`canonical/` (the converted dataset, where the record has a converter), `extracted/` (archives),
`manifest.json` (written last; its presence means the dataset is complete and verified).

Transfers stream in chunks with a progress bar; a partial file resumes with an HTTP Range request (a server that
ignores Range sends the whole file again, and we start over); size and sha256 are checked before a file gets its
final name; failed attempts are retried with exponential backoff; a stalled connection times out. `--mirror BASE`
(or SHELFTOTE_MIRROR) fetches `BASE/NAME/<relative name>` instead of the canonical URL; file://, http(s):// and a
plain folder path all work."""

from __future__ import annotations

import json
import os
import shutil
import sys
import tarfile
import time
import urllib.error
import urllib.request
import zipfile
from dataclasses import dataclass
from pathlib import Path

from .atomic import atomic_file
from .errors import InputError
from .hashing import file_matches, file_sha256
from .paths import data_dir
from .registry import DatasetRecord, FileRecord, get, load

CHUNK = 1 << 16
MANIFEST = "manifest.json"


class DownloadError(Exception):
    """A transfer or verification failed; the message is one line for the user."""


@dataclass
class Options:
    dest: Path
    mirror: str | None = None
    timeout_s: float = 30.0
    retries: int = 4
    backoff_s: float = 1.0
    quiet: bool = False


def dataset_dir(dest: Path, name: str) -> Path:
    return Path(dest) / name


def is_present(dest: Path, name: str) -> bool:
    return (dataset_dir(dest, name) / MANIFEST).is_file()


def mirror_base(mirror: str) -> str:
    """A mirror as a URL: http(s):// and file:// as given; a plain folder path becomes a file:// URL."""
    if "://" in mirror:
        if not mirror.startswith(("http://", "https://", "file://")):
            raise InputError(None, f"--mirror {mirror!r}: only http://, https:// and file:// mirrors (or a folder)")
        return mirror
    p = Path(mirror).expanduser()
    if not p.is_dir():
        raise InputError(p, "mirror folder not found (--mirror takes a URL or a folder holding <dataset>/<files>)")
    return p.resolve().as_uri()


def _url_for(rec: DatasetRecord, fr: FileRecord, mirror: str | None) -> str:
    if mirror:
        return f"{mirror_base(mirror).rstrip('/')}/{rec.name}/{fr.name}"
    return fr.urls[0]


class _Bar:
    def __init__(self, name: str, total: int | None, quiet: bool):
        self.enabled = not quiet and sys.stderr.isatty()
        self.name, self.total, self.done, self.t0 = name, total, 0, time.perf_counter()
        self.prog = None
        if self.enabled:
            from rich.progress import (BarColumn, DownloadColumn, Progress, TextColumn, TimeRemainingColumn,
                                       TransferSpeedColumn)

            self.prog = Progress(TextColumn("{task.description}"), BarColumn(), DownloadColumn(),
                                 TransferSpeedColumn(), TextColumn("ETA"), TimeRemainingColumn())
            self.prog.start()
            self.task = self.prog.add_task(name, total=total)

    def advance(self, n: int) -> None:
        self.done += n
        if self.prog:
            self.prog.update(self.task, advance=n)

    def close(self) -> None:
        if self.prog:
            self.prog.stop()


def fetch(url: str, target: Path, size: int | None, sha256: str | None, opt: Options, label: str = "") -> None:
    """Download `url` to `target`, resuming `target.part`, verifying size and sha256; retries with backoff."""
    target.parent.mkdir(parents=True, exist_ok=True)
    if file_matches(target, size, sha256):
        return
    part = target.with_name(target.name + ".part")
    last_error = None
    for attempt in range(opt.retries + 1):
        if attempt:
            time.sleep(opt.backoff_s * 2 ** (attempt - 1))
        try:
            _transfer(url, part, size, opt, label or target.name)
        except _Retryable as e:
            last_error = e
            continue
        except _Fatal as e:
            raise DownloadError(str(e)) from None
        got_size = part.stat().st_size
        if size is not None and got_size != size:
            if got_size > size:  # more than the whole file: the partial file cannot be trusted
                part.unlink()
            last_error = _Retryable(f"{url}: got {got_size} bytes, expected {size}")
            continue
        if sha256 is not None and file_sha256(part) != sha256:
            part.unlink()  # corrupted: never keep a bad file, under any name we would resume from
            raise DownloadError(f"{url}: sha256 mismatch (the file is corrupted or the source changed); "
                                "deleted it, run again to download it afresh")
        os.replace(part, target)
        return
    raise DownloadError(f"{url}: {last_error}; check the connection, or fetch from a mirror with "
                        f"--mirror BASE (files at BASE/<dataset>/<name>)")


class _Retryable(Exception):
    pass


class _Fatal(Exception):
    pass


def _transfer(url: str, part: Path, size: int | None, opt: Options, label: str) -> None:
    if url.startswith("file://"):
        src = Path(urllib.request.url2pathname(url[len("file://"):]))
        if not src.is_file():
            raise _Fatal(f"{url}: file not found in the mirror")
        offset = part.stat().st_size if part.exists() else 0
        with open(src, "rb") as fin, open(part, "ab" if offset else "wb") as fout:
            fin.seek(offset)
            shutil.copyfileobj(fin, fout, CHUNK)
        return
    offset = part.stat().st_size if part.exists() else 0
    if size is not None and offset >= size:
        return
    req = urllib.request.Request(url, headers={"User-Agent": "shelftote"})
    if offset:
        req.add_header("Range", f"bytes={offset}-")
    try:
        resp = urllib.request.urlopen(req, timeout=opt.timeout_s)
    except urllib.error.HTTPError as e:
        if e.code == 416 and offset:  # range past the end: the partial file is complete or bad; verify it
            return
        if 500 <= e.code < 600 or e.code in (408, 429):
            raise _Retryable(f"server answered {e.code} {e.reason}") from None
        raise _Fatal(f"{url}: server answered {e.code} {e.reason}") from None
    except (urllib.error.URLError, TimeoutError, ConnectionError, OSError) as e:
        reason = getattr(e, "reason", e)
        raise _Retryable(f"cannot reach the host ({reason})") from None
    with resp:
        if offset and resp.status != 206:
            offset = 0  # the server ignored Range: it sends the whole file; start over
        announced = _content_length(resp)
        expected = None if announced is None else offset + announced
        total = size if size is not None else expected
        bar = _Bar(label, total, opt.quiet)
        bar.advance(offset)
        try:
            with open(part, "ab" if offset else "wb") as f:
                while True:
                    try:
                        block = resp.read(CHUNK)
                    except (TimeoutError, ConnectionError, OSError) as e:
                        raise _Retryable(f"transfer interrupted ({e})") from None
                    if not block:
                        break
                    try:
                        f.write(block)
                    except OSError as e:
                        raise _Fatal(f"{part}: cannot write ({e.strerror or e}); the partial file is kept "
                                     "and the next run resumes it") from None
                    bar.advance(len(block))
        finally:
            bar.close()
        got = part.stat().st_size
        if expected is not None and got != expected:  # the connection closed early (or the server lied)
            if got > expected:
                part.unlink()
            raise _Retryable(f"got {got} bytes, the server announced {expected}")


def _content_length(resp) -> int | None:
    try:
        n = int(resp.headers.get("Content-Length", ""))
    except ValueError:
        return None
    return n if n >= 0 else None


# --- archives -----------------------------------------------------------------------------------------------

def _safe_name(name: str) -> bool:
    """An archive member name that stays inside the target: relative, no `..`, no drive letter."""
    from pathlib import PurePosixPath

    if not name or name.startswith(("/", "\\")):
        return False
    p = PurePosixPath(name.replace("\\", "/"))
    return not (p.is_absolute() or ".." in p.parts or (p.parts and ":" in p.parts[0]))


def _check_unpacked_size(archive: Path, total: int) -> None:
    """An archive whose entries add up to more than SHELFTOTE_MAX_EXTRACT_RATIO (default 100) times its own
    size, and more than 64 MiB, is refused (a decompression bomb; image datasets compress about 1:1)."""
    ratio = float(os.environ.get("SHELFTOTE_MAX_EXTRACT_RATIO", "100"))
    limit = max(ratio * archive.stat().st_size, 64 * 2**20)
    if total > limit:
        raise DownloadError(f"{archive}: unpacks to {total / 2**20:.0f} MiB, more than {ratio:g} times its size "
                            "(a decompression bomb?); set SHELFTOTE_MAX_EXTRACT_RATIO to allow it")


def extract(archive: Path, dest: Path) -> None:
    """Extract a zip or tar archive into `dest` (via a temporary folder), refusing absolute paths, `..`
    components, links that point outside and decompression bombs (`_check_unpacked_size`); a truncated
    archive is an error."""
    tmp = dest.with_name(dest.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        if zipfile.is_zipfile(archive):
            with zipfile.ZipFile(archive) as z:
                for info in z.infolist():
                    if not _safe_name(info.filename):
                        raise DownloadError(f"{archive}: refusing entry {info.filename!r} (outside the target)")
                    if (info.external_attr >> 16) & 0o170000 == 0o120000:
                        raise DownloadError(f"{archive}: refusing symbolic link {info.filename!r}")
                _check_unpacked_size(archive, sum(i.file_size for i in z.infolist()))
                bad = z.testzip()
                if bad is not None:
                    raise DownloadError(f"{archive}: entry {bad!r} is corrupted")
                z.extractall(tmp)
        elif tarfile.is_tarfile(archive):
            with tarfile.open(archive) as t:
                members = t.getmembers()
                for m in members:
                    if not _safe_name(m.name):
                        raise DownloadError(f"{archive}: refusing entry {m.name!r} (outside the target)")
                    if m.issym() or m.islnk():
                        target = (Path(m.name).parent / m.linkname) if m.issym() else Path(m.linkname)
                        if Path(m.linkname).is_absolute() or ".." in target.parts:
                            raise DownloadError(f"{archive}: refusing link {m.name!r} -> {m.linkname!r}")
                    if m.isdev():
                        raise DownloadError(f"{archive}: refusing device entry {m.name!r}")
                _check_unpacked_size(archive, sum(m.size for m in members))
                t.extractall(tmp, filter="data") if hasattr(tarfile, "data_filter") else t.extractall(tmp)
        else:
            raise DownloadError(f"{archive}: neither a zip nor a tar archive (truncated?)")
    except (zipfile.BadZipFile, tarfile.TarError, EOFError) as e:
        shutil.rmtree(tmp, ignore_errors=True)
        raise DownloadError(f"{archive}: damaged or truncated archive ({e})") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    shutil.rmtree(dest, ignore_errors=True)
    os.replace(tmp, dest)


# --- the whole dataset --------------------------------------------------------------------------------------

def download(name: str, opt: Options) -> Path:
    rec = get(name)
    root = dataset_dir(opt.dest, name)
    if rec.generated:
        raise InputError(None, f"{name} is generated locally, not downloaded (shelftote eval uses it by default)")
    if is_present(opt.dest, name):
        return root
    mirror = opt.mirror or os.environ.get("SHELFTOTE_MIRROR")
    raw = root / "raw"
    for k, fr in enumerate(rec.files, start=1):
        fetch(_url_for(rec, fr, mirror), raw / fr.name, fr.size, fr.sha256, opt, label=fr.name)
        if not opt.quiet and not sys.stderr.isatty() and (k == len(rec.files) or k % 25 == 0):
            print(f"download {name}: {k}/{len(rec.files)} files", file=sys.stderr)
        if fr.size is None and fr.name.endswith(".ply") and not (raw / fr.name).read_bytes()[:3] == b"ply":
            (raw / fr.name).unlink()
            raise DownloadError(f"{fr.name}: not a PLY file (the source answered something else)")
    src = raw
    if rec.archive:
        for fr in rec.files:
            try:
                extract(raw / fr.name, root / "extracted")
            except DownloadError:
                if fr.sha256 is not None:
                    raise
                # no published hash to have caught a damaged file: fetch it once more, from scratch
                (raw / fr.name).unlink()
                fetch(_url_for(rec, fr, mirror), raw / fr.name, fr.size, fr.sha256, opt, label=fr.name)
                try:
                    extract(raw / fr.name, root / "extracted")
                except DownloadError:
                    (raw / fr.name).unlink()
                    raise
        src = root / "extracted"
    converted = None
    if rec.converter == "apc2016":
        from .convert import convert_apc2016

        canonical = root / "canonical"
        # an interrupted conversion of these files resumes; anything else there is replaced
        resume = (canonical / ".convert.json").is_file() and not (canonical / "dataset_info.json").is_file()
        r = convert_apc2016(src, canonical, overwrite=not resume, name=name, **rec.convert_options)
        converted = {"format": "canonical", "path": "canonical",
                     **{k: r[k] for k in ("scenes", "frames", "objects", "posed")}}
    today = time.strftime("%Y-%m-%d")
    if rec.converter == "arc2017-image-matching":
        from .convert import convert_arc2017_image_matching

        r = convert_arc2017_image_matching(src, root / "products", overwrite=True, **rec.convert_options)
        converted = {"format": "products", "path": "products", **{k: r[k] for k in ("classes", "episodes")}}
    manifest = {"name": name, "title": rec.title, "license": rec.license, "source": "mirror" if mirror else "canonical",
                "files": {fr.name: {"size": (raw / fr.name).stat().st_size, "sha256": file_sha256(raw / fr.name),
                                    # the registry's published size and hash, or ours, recorded now: later
                                    # `verify` runs check against it (trust on first download)
                                    "integrity": "published" if fr.sha256 else f"recorded on first download {today}"}
                          for fr in rec.files},
                "converted": converted}
    with atomic_file(root / MANIFEST) as f:
        json.dump(manifest, f, indent=1)
    return root


def verify(name: str, dest: Path) -> list[str]:
    """Re-check a downloaded dataset: every file against the registry (or, where it records no hash, the
    manifest). Returns the problems (empty = all good)."""
    rec = get(name)
    root = dataset_dir(dest, name)
    from .textfiles import load_json

    if not (root / MANIFEST).exists():
        raise InputError(root / MANIFEST, f"file not found: {name} has not been downloaded to {dest} "
                                          f"(`shelftote download {name}`)")
    manifest = load_json(root / MANIFEST)
    if not isinstance(manifest.get("files"), dict):
        raise InputError(root / MANIFEST, "has no \"files\" mapping (download the dataset again)")
    problems = []
    for fr in rec.files:
        p = root / "raw" / fr.name
        if not p.is_file():
            problems.append(f"{p}: missing")
            continue
        recorded = manifest["files"].get(fr.name)
        recorded = recorded if isinstance(recorded, dict) else {}
        want = fr.sha256 or recorded.get("sha256")
        want_size = fr.size if fr.size is not None else recorded.get("size")
        where = "" if fr.sha256 else " (as recorded on its first download)"
        if want is None:
            problems.append(f"{p}: no size or hash recorded for it; download it again to record them")
        elif want_size is not None and p.stat().st_size != want_size:
            problems.append(f"{p}: {p.stat().st_size} bytes, expected {want_size}{where}")
        elif file_sha256(p) != want:
            problems.append(f"{p}: sha256 mismatch{where}")
    return problems


def listing(dest: Path) -> list[dict]:
    """Per registered dataset: name, title, size, license, whether it is present in `dest`, and `integrity`:
    "published" (the registry has every file's size and sha256), "recorded" (some have none published, and
    the first download recorded them: later `verify` runs check against those), or "unverified" (some have
    none published and the dataset was never downloaded here: the first download can only check that the
    transfer is complete and the archive opens)."""
    out = []
    for rec in load().values():
        present = is_present(dest, rec.name) if not rec.generated else None
        integrity = None
        if not rec.generated:
            integrity = ("published" if all(f.sha256 for f in rec.files) else "recorded" if present
                         else "unverified")
        out.append({"name": rec.name, "title": rec.title, "size": rec.known_size, "files": len(rec.files),
                    "license": rec.license, "present": present, "generated": bool(rec.generated),
                    "integrity": integrity})
    return out


def default_dest() -> Path:
    return data_dir()
