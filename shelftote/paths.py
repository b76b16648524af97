"""Where shelftote keeps caches and downloaded data (overridable by environment variables)."""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """$SHELFTOTE_CACHE, else $XDG_CACHE_HOME/shelftote, else ~/.cache/shelftote."""
    env = os.environ.get("SHELFTOTE_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "shelftote"


def data_dir() -> Path:
    """$SHELFTOTE_DATA, else ~/.local/share/shelftote: where `shelftote download` puts datasets."""
    env = os.environ.get("SHELFTOTE_DATA")
    return Path(env) if env else Path.home() / ".local" / "share" / "shelftote"
