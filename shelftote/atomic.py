"""Write outputs so that nothing half-written ever looks complete: build in a temporary sibling, rename last."""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import socket
import tempfile
from pathlib import Path
from typing import Iterator


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def _publish_mode(tmp: Path, dest: Path, is_dir: bool) -> None:
    """mkstemp / mkdtemp make 0600 files and 0700 folders; give the output the mode the user's umask gives a
    new file or folder (or, for a file replacing another, the old file's mode)."""
    if not is_dir and dest.exists():
        os.chmod(tmp, dest.stat().st_mode & 0o7777)
    else:
        os.chmod(tmp, (0o777 if is_dir else 0o666) & ~_umask())


def _owner_tag() -> str:
    return f"{socket.gethostname()}-{os.getpid()}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def sweep_stale(dest: Path) -> None:
    """Remove the temporaries that a killed writer of `dest` left beside it (`.NAME.HOST-PID.*.partial`, and
    `.NAME.old-HOST-PID` from a replacement): only this host's, and only where that process is gone."""
    host = socket.gethostname()
    pat = re.compile(rf"^\.{re.escape(dest.name)}\.(?:old-)?{re.escape(host)}-(\d+)(?:\..*\.partial)?$")
    with contextlib.suppress(OSError):
        for p in dest.parent.iterdir():
            m = pat.match(p.name)
            if m and int(m.group(1)) != os.getpid() and not _alive(int(m.group(1))):
                if p.is_dir() and not p.is_symlink():
                    shutil.rmtree(p, ignore_errors=True)
                else:
                    with contextlib.suppress(OSError):
                        p.unlink()


def refuse_clobbering_inputs(dest: str | Path, inputs, flag: str = "--overwrite") -> None:
    """Before an output folder is replaced: refuse when `dest` is, holds or lies inside any of `inputs` (the same
    command's input files and folders; None entries skipped), since replacing it would delete them."""
    from .errors import InputError

    d = Path(dest).resolve()
    for p in inputs:
        if p is None:
            continue
        q = Path(p).resolve()
        if d == q or d in q.parents or q in d.parents:
            how = "is" if d == q else "holds" if d in q.parents else "lies inside"
            raise InputError(dest, f"{how} the input {p}: {flag} would delete it; choose another output folder")


def check_output_folder(out: str | Path) -> None:
    """An output folder that can be made, checked before any input is read or work done: neither it nor a
    folder above it is a file, and the nearest existing folder can be written."""
    from .errors import InputError

    for p in (Path(out), *Path(out).absolute().parents):
        if p.exists():
            if not p.is_dir():
                raise InputError(p, "is a file, not a folder")
            if not os.access(p, os.W_OK | os.X_OK):
                raise InputError(p, "cannot write here (permission denied)")
            return


@contextlib.contextmanager
def atomic_dir(dest: str | Path, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary folder beside `dest`; on success it is renamed to `dest`, on error removed. What a
    killed earlier writer of `dest` left beside it is removed first (`sweep_stale`)."""
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    if dest.exists() and not overwrite:
        raise FileExistsError(dest)
    sweep_stale(dest)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.{_owner_tag()}.", suffix=".partial", dir=dest.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _publish_mode(tmp, dest, True)
    if dest.exists():
        old = dest.with_name(f".{dest.name}.old-{_owner_tag()}")
        os.replace(dest, old)
        os.replace(tmp, dest)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, dest)


@contextlib.contextmanager
def atomic_file(dest: str | Path, mode: str = "w") -> Iterator:
    """Open a temporary file beside `dest` for writing; rename onto `dest` when the block succeeds."""
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.{_owner_tag()}.", suffix=".partial", dir=dest.parent)
    try:
        with os.fdopen(fd, mode) as f:
            yield f
        _publish_mode(Path(tmp), dest, False)
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
