"""Run scene jobs locally (K processes) or on a Ray cluster; resumable, deterministic, sharded by scene index.

Every job is a pure function of (generator config, scene index). A finished scene is written to a temporary
folder, renamed to `<split>/<index:06d>`, and only then recorded in `manifest/<index:06d>.json` (its files'
sizes and sha256). A re-run skips scenes whose manifest exists and whose files have the listed sizes, removes
temporary folders left by a killed run, and redoes anything else. Several machines can share one output store:
each scene and its manifest entry are separate files named by index."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Callable

from shelftote import argtypes
from shelftote.atomic import atomic_file
from shelftote.errors import InputError

RUN_FILE = "generator_run.json"


def file_hashes(folder: Path) -> dict[str, dict]:
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            out[p.relative_to(folder).as_posix()] = {"size": p.stat().st_size,
                                                      "sha256": hashlib.sha256(p.read_bytes()).hexdigest()}
    return out


def scene_done(out: Path, split: str, index: int) -> bool:
    d = out / split / f"{index:06d}"
    return d.is_dir() and _listed_files_present(d, _manifest_files(out, index))


def write_scene_atomically(out: Path, split: str, index: int, write: Callable[[Path], None]) -> None:
    """`write(tmp_dir)` fills a temporary folder; it becomes `<split>/<index>` and then gets its manifest."""
    final = out / split / f"{index:06d}"
    tmp = out / f".tmp-{index:06d}-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        write(tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if final.exists():
        shutil.rmtree(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    os.replace(tmp, final)
    with atomic_file(out / "manifest" / f"{index:06d}.json") as f:
        json.dump({"index": index, "split": split, "files": file_hashes(final)}, f, indent=0, sort_keys=True)


def read_config(path: str | None, overrides: dict) -> dict:
    """The mapping in the YAML file `path` (none: empty), updated with the `overrides` that are not None."""
    raw = {}
    if path:
        import yaml

        from shelftote.textfiles import read_text

        p = Path(path)
        text = read_text(p)
        try:
            raw = yaml.safe_load(text)
        except yaml.YAMLError as e:
            raise InputError(p, "invalid YAML (" + " ".join(str(e).split()) + ")") from None
        if raw is None:
            raise InputError(p, "empty config; expected a mapping of config keys (`generators describe NAME` "
                                "prints one)")
        if not isinstance(raw, dict):
            raise InputError(p, f"expected a mapping of config keys, got {type(raw).__name__}")
    raw.update({k: v for k, v in overrides.items() if v is not None})
    return raw


def check_types(path, defaults, raw: dict, prefix: str = "") -> None:
    """Each value of a YAML config mapping of the type its key's default has in the dataclass instance
    `defaults` (bool, int, float, str, a list for tuples; nested dataclasses as mappings, checked the same way)."""
    import dataclasses

    for k, v in raw.items():
        d = getattr(defaults, k)
        if dataclasses.is_dataclass(d):
            if not isinstance(v, dict):
                raise InputError(path, f"{prefix}{k}: expected a mapping, got {type(v).__name__} {v!r}")
            check_types(path, d, v, f"{prefix}{k}.")
            continue
        ok = (isinstance(v, bool) if isinstance(d, bool) else
              (isinstance(v, int) and not isinstance(v, bool)) if isinstance(d, int) else
              (isinstance(v, (int, float)) and not isinstance(v, bool)) if isinstance(d, float) else
              isinstance(v, str) if isinstance(d, str) else
              isinstance(v, (list, tuple)) if isinstance(d, tuple) else True)
        if not ok:
            raise InputError(path, f"{prefix}{k}: expected {type(d).__name__}, got {type(v).__name__} {v!r}")


def config_yaml(cfg) -> str:
    """A dataclass config as the YAML `--config` takes (tuples as lists, None as null)."""
    import dataclasses

    import yaml

    def plain(o):
        if isinstance(o, dict):
            return {k: plain(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [plain(v) for v in o]
        return o

    return yaml.safe_dump(plain(dataclasses.asdict(cfg)), sort_keys=False, default_flow_style=None)


def _manifest_files(out: Path, index: int) -> dict | None:
    m = out / "manifest" / f"{index:06d}.json"
    if not m.is_file():
        return None
    try:
        return json.loads(m.read_text())["files"]
    except (json.JSONDecodeError, KeyError):
        return None


def _listed_files_present(root: Path, files: dict | None) -> bool:
    """A manifest's files (relative to `root`) all exist with their sizes and sha256 (a file changed after it was
    written, even by a flipped byte, is made again)."""
    if files is None:
        return False
    for rel, f in files.items():
        p = root / rel
        if not p.is_file() or p.stat().st_size != f["size"]:
            return False
        if "sha256" in f and hashlib.sha256(p.read_bytes()).hexdigest() != f["sha256"]:
            return False
    return True


def files_done(out: Path, index: int) -> bool:
    """For flat layouts (one file per index in several folders, as the ARC sets): the manifest of `index`
    exists and every file it lists has its size and hash."""
    return _listed_files_present(out, _manifest_files(out, index))


def write_files_atomically(out: Path, index: int, files: dict[str, Callable[[Path], None]]) -> None:
    """`files`: relative path -> writer(temp path). Each file is written to a temporary name and renamed, in
    the given order (put what readers list by, the labels, last); the manifest of `index` comes after all."""
    hashes = {}
    for rel, write in files.items():
        final = out / rel
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.with_name(f".tmp-{os.getpid()}-{final.name}")
        try:
            write(tmp)
            os.replace(tmp, final)
        finally:
            tmp.unlink(missing_ok=True)
        data = final.read_bytes()
        hashes[rel] = {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    with atomic_file(out / "manifest" / f"{index:06d}.json") as f:
        json.dump({"index": index, "files": hashes}, f, indent=0, sort_keys=True)


def add_run_options(p) -> None:
    """The options every generator's `run` takes: where to write, and how to spread the jobs."""
    p.add_argument("--out", required=True, help="output folder (a run there with the same config resumes)")
    p.add_argument("--workers", type=argtypes.count, default=1, help="jobs run side by side (default 1)")
    p.add_argument("--backend", choices=["local", "ray"], default="local",
                   help="local processes, or a Ray cluster (default local)")
    p.add_argument("--ray-address", help="with --backend ray: the cluster's address (default: start one here)")
    p.add_argument("--overwrite", action="store_true", help="discard what --out holds")


def prepare(out: Path, run_info: dict, overwrite: bool) -> None:
    """Create `out`, or check that an existing run there had the same config (resume), or clear it."""
    out.mkdir(parents=True, exist_ok=True)
    rf = out / RUN_FILE
    if rf.is_file() and not overwrite:
        old = json.loads(rf.read_text())
        if old != run_info:
            diff = sorted(k for k in set(old) | set(run_info) if old.get(k) != run_info.get(k))
            raise InputError(rf, f"{out} holds a run with another config (differs in {', '.join(diff)}); "
                                 "use another --out or --overwrite")
    elif overwrite:
        for p in out.iterdir():
            shutil.rmtree(p) if p.is_dir() else p.unlink()
    for stale in out.glob(".tmp-*"):
        shutil.rmtree(stale, ignore_errors=True)
    for stale in out.glob("*/*/.tmp-*"):  # flat layouts' half-written files
        stale.unlink(missing_ok=True)
    with atomic_file(rf) as f:
        json.dump(run_info, f, indent=1, sort_keys=True)


def _progress():
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)

    return Progress(TextColumn("[bold]generate"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]}"),
                    TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), disable=not sys.stderr.isatty())


def run(job: Callable[[int], None], todo: list[int], workers: int = 1, backend: str = "local",
        ray_address: str | None = None, initializer: Callable[[], None] | None = None,
        frames_per_scene: float = 16.5) -> float:
    """Run `job(index)` for every index in `todo`; returns wall seconds. `job` and `initializer` must be
    picklable (module-level functions or functools.partial of them)."""
    t0 = time.perf_counter()
    if not todo:
        return 0.0
    prog = _progress()
    with prog:
        task = prog.add_task("scenes", total=len(todo), rate="")

        def tick(n_done: int) -> None:
            _report(prog, task, n_done, len(todo), t0, frames_per_scene)

        if backend == "ray":
            _run_ray(job, todo, workers, ray_address, initializer, tick)
        elif workers <= 1:
            if initializer:
                initializer()
            for k, i in enumerate(todo, start=1):
                job(i)
                tick(k)
        else:
            import multiprocessing as mp

            ctx = mp.get_context("spawn")  # SAPIEN and Vulkan do not survive fork
            with ctx.Pool(workers, initializer=initializer) as pool:
                for k, _ in enumerate(pool.imap_unordered(job, todo), start=1):
                    tick(k)
    return time.perf_counter() - t0


def run_pipelined(produce: Callable[[int], object], consume: Callable[[int, object], None], todo: list[int],
                  initializer: Callable[[], None] | None = None) -> float:
    """`consume(i, produce(i))` for each index, the consume of one index overlapping the produce of the next
    (one background thread, at most one result waiting: memory stays at two scenes)."""
    from concurrent.futures import ThreadPoolExecutor

    t0 = time.perf_counter()
    if not todo:
        return 0.0
    if initializer:
        initializer()
    with _progress() as prog, ThreadPoolExecutor(1) as writer:
        task = prog.add_task("scenes", total=len(todo), rate="")
        pending = None
        for k, i in enumerate(todo, start=1):
            item = produce(i)
            if pending is not None:
                pending.result()
                _report(prog, task, k - 1, len(todo), t0)
            pending = writer.submit(consume, i, item)
        pending.result()
        _report(prog, task, len(todo), len(todo), t0)
    return time.perf_counter() - t0


def _report(prog, task, n_done, total, t0, frames_per_scene: float | None = None) -> None:
    dt = time.perf_counter() - t0
    rate = f"{n_done / dt:.2f} scenes/s" if dt > 0 else ""
    if dt > 0 and frames_per_scene:
        rate += f", {n_done * frames_per_scene / dt:.1f} frames/s"
    prog.update(task, completed=n_done, rate=rate)
    if not sys.stderr.isatty() and (n_done == total or n_done % max(1, total // 10) == 0):
        print(f"generate: {n_done}/{total} scenes, {n_done / dt:.2f} scenes/s", file=sys.stderr)


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """A cluster address (HOST:PORT or ray://HOST:PORT; "auto" is Ray's own lookup) that nothing answers at is one
    line at once, not Ray's minute of retries."""
    import socket

    if address == "auto":
        return
    host, _, port = address.split("://", 1)[-1].rpartition(":")
    if not host or not port.isdigit():
        raise InputError(None, f"--ray-address {address!r}: expected HOST:PORT (or ray://HOST:PORT, or auto)")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as e:
        raise InputError(None, f"--ray-address {address}: no Ray cluster answers there ({e.strerror or e})") from None


def _run_ray(job, todo, workers, address, initializer, tick) -> None:
    try:
        import ray
    except ImportError:
        raise InputError(None, "the ray backend needs ray (pip install 'shelftote[dist]')") from None
    started = False
    if not ray.is_initialized():
        if address:
            _check_reachable(address)
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=max(1, workers), include_dashboard=False, log_to_driver=False)
        started = True

    @ray.remote(num_cpus=1)
    def remote_job(i):
        if initializer:
            initializer()
        job(i)
        return i

    try:
        pending = [remote_job.remote(i) for i in todo]
        n = 0
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            ray.get(ready)
            n += len(ready)
            tick(n)
    finally:
        if started:
            ray.shutdown()
