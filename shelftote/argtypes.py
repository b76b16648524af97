"""Argument types for every numeric command-line option: a value is checked where it enters (a count is at least
1, a seed a non-negative integer, a rate finite and positive, a fraction in (0, 1]), so that `--runs 0` or
`--depth-scale -1` is refused by the parser in one line instead of silently meaning a default or nothing.
`tests/test_hostile_input.py` fails on any bare int or float type left in an `add_argument`."""

from __future__ import annotations

import argparse
import math


def _int(s: str) -> int:
    try:
        return int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{s!r} is not an integer") from None


def _float(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{s!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{s!r} is not finite")
    return v


def count(s: str) -> int:
    """An integer >= 1 (runs, steps, epochs, scenes, batch size, ...)."""
    v = _int(s)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
    return v


def nonneg(s: str) -> int:
    """An integer >= 0 (worker processes, trial counts, an index)."""
    v = _int(s)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {v}")
    return v


def seed(s: str) -> int:
    """A random seed: an integer in [0, 2^32)."""
    v = _int(s)
    if not 0 <= v < 2**32:
        raise argparse.ArgumentTypeError(f"a seed is an integer in [0, 2^32), got {v}")
    return v


def positive(s: str) -> float:
    """A finite number > 0 (a learning rate, a scale)."""
    v = _float(s)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be greater than 0, got {v:g}")
    return v


def finite(s: str) -> float:
    """Any finite number (a score threshold)."""
    return _float(s)


def fraction(s: str) -> float:
    """A share in (0, 1]."""
    v = _float(s)
    if not 0 < v <= 1:
        raise argparse.ArgumentTypeError(f"must be in (0, 1], got {v:g}")
    return v


def share(s: str) -> float:
    """A share in [0, 1)."""
    v = _float(s)
    if not 0 <= v < 1:
        raise argparse.ArgumentTypeError(f"must be in [0, 1), got {v:g}")
    return v


def columns(s: str) -> int:
    """A terminal width: at least 40 columns."""
    v = _int(s)
    if v < 40:
        raise argparse.ArgumentTypeError(f"must be at least 40 columns, got {v}")
    return v


def is_split_name(s) -> bool:
    """A dataset split's name (train, test, val, ...) is a plain name, since it becomes a folder (no '..', no '/')."""
    import re

    return isinstance(s, str) and re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_-]*", s) is not None


def split_name(s: str) -> str:
    """A split's name as an option gives it: see `is_split_name`."""
    if not is_split_name(s):
        raise argparse.ArgumentTypeError(f"a split is a plain name (letters, digits, - and _), got {s!r}")
    return s
