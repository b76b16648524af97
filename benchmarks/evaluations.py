"""What the table benchmarks share: one `shelftote eval` run per method and setting, written to its own folder
and reused when its results.json is there (so a table benchmark resumes, and --no-eval reads only what exists)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path


def cached_eval(dest: Path, task: str, method: str, args: list[str], run_it: bool = True) -> dict | None:
    """`shelftote eval --task TASK --method METHOD --out DEST ARGS`'s result, run unless DEST has one; None when
    it has none and `run_it` is off."""
    if not (dest / "results.json").is_file():
        if not run_it:
            return None
        subprocess.run([sys.executable, "-m", "shelftote.cli", "eval", "--task", task, "--method", method,
                        "--out", str(dest), *args], check=True)
    return json.loads((dest / "results.json").read_text())["result"]


def fmt(v) -> str:
    """A table cell: one decimal, a dash for what was not measured."""
    return "—" if v is None else f"{v:.1f}"


def env_version(manifest: dict) -> int:
    """The environment version a policy's manifest says it was trained in (1: before versions were recorded)."""
    return manifest.get("environment", {}).get("version", 1)


def trained_label(method: str, version: int, current: int) -> str:
    """A table row's name: the method, and the environment version it was trained in where that is not `current`."""
    return method if version == current else f"{method} (trained in environment version {version})"


def standard_errors(p: float, n: int, q: float, m: int) -> str:
    """How far apart two rates p (over n trials) and q (over m) are, in standard errors of their difference."""
    se = math.sqrt(p * (1 - p) / max(n, 1) + q * (1 - q) / max(m, 1))
    return f"{abs(p - q) / se:.1f} standard errors" if se > 0 else "no spread"
