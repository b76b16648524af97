"""Progress display for long work: items/s and ETA on a terminal, quiet otherwise."""

from __future__ import annotations

import sys
from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")


def track(items: Iterable[T], total: int | None = None, description: str = "", unit: str = "items") -> Iterator[T]:
    """Iterate with a rich progress bar (rate and ETA) on stderr when it is a terminal."""
    if not sys.stderr.isatty():
        yield from items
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
