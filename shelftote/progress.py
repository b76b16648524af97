"""Progress display for long work: a bar with items/s and ETA on a terminal, a plain line a minute otherwise."""

from __future__ import annotations

import sys
from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")


QUIET_EVERY_S = 60.0


def _plain(items, total, description, unit):
    import time

    t0 = last = time.perf_counter()
    k = 0
    for x in items:
        yield x
        k += 1
        now = time.perf_counter()
        if now - last >= QUIET_EVERY_S:
            last = now
            rate = k / (now - t0)
            eta = f", ETA {(total - k) / rate / 60:.1f} min" if total and rate > 0 else ""
            print(f"{description}: {k}{f'/{total}' if total else ''} {unit}, {rate:.2f} {unit}/s{eta}", file=sys.stderr,
                  flush=True)


def track(items: Iterable[T], total: int | None = None, description: str = "", unit: str = "items") -> Iterator[T]:
    """Iterate with a rich progress bar (rate and ETA) on stderr when it is a terminal; otherwise (a log file, a
    CI job) a plain line every `QUIET_EVERY_S` seconds of work, none for work shorter than that."""
    if not sys.stderr.isatty():
        yield from _plain(items, total, description, unit)
        return
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)

    cols = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn()]
    with Progress(*cols, transient=False) as prog:
        task = prog.add_task(description, total=total, rate="")
        for x in items:
            yield x
            t = prog.tasks[0]
            speed = t.finished_speed or t.speed
            prog.update(task, advance=1, rate=f"{speed:.1f} {unit}/s" if speed else "")
