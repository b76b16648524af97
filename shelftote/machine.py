"""What a generated dataset's bytes and a method's floats depend on besides the seed and the package versions: the
CPU, the SIMD code paths numpy dispatches to on it, and the Vulkan driver that renders (Mesa's lavapipe).

The same seed gives the same bytes on one machine, but not on every CPU: numpy picks its vectorised kernels at run
time by what the CPU offers (AVX2, AVX-512, ...), and they round some results differently in the last bit. The
generators quantise rendered depth and the physics settles objects from sampled poses, so a last-bit difference can
move a depth value by one step or an object's resting pose, and with them every number measured on the data
(docs/evaluation.md, "Numbers and the machine"). To see it on one machine, generate the same data with numpy's
AVX-512 paths turned off (`NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL"`, a variable numpy reads when it is
imported) and compare the content hashes.

So results.json records `describe()` beside the dataset's content sha256 (config.machine), and every number the
documentation states on generated data names that hash."""

from __future__ import annotations

import platform
import shutil
import subprocess
from functools import lru_cache
from pathlib import Path


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _numpy_simd() -> list[str]:
    """numpy's run-time dispatch targets this CPU enables (beyond numpy's compiled-in baseline)."""
    try:
        from numpy._core import _multiarray_umath as m
    except ImportError:  # numpy < 2
        from numpy.core import _multiarray_umath as m
    return [k for k in getattr(m, "__cpu_dispatch__", []) if m.__cpu_features__.get(k)]


def _mesa() -> str | None:
    """The installed Mesa Vulkan drivers' package version (Debian's), or None."""
    if not shutil.which("dpkg-query"):
        return None
    try:
        p = subprocess.run(["dpkg-query", "-W", "-f", "${Version}", "mesa-vulkan-drivers"], capture_output=True,
                           text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return p.stdout.strip() or None if p.returncode == 0 else None


@lru_cache(maxsize=1)
def describe() -> dict:
    """{"cpu": model name, "numpy_simd": [dispatch targets in use], "mesa": Debian package version or None}."""
    return {"cpu": _cpu(), "numpy_simd": _numpy_simd(), "mesa": _mesa()}


def summary(d: dict | None = None) -> str:
    """One line: `AMD EPYC, numpy SIMD X86_V3 X86_V4 AVX512_ICL, Mesa 25.0.7-2~bpo12+1`."""
    d = describe() if d is None else d
    parts = [d.get("cpu") or "unknown CPU", "numpy SIMD " + (" ".join(d.get("numpy_simd") or []) or "baseline")]
    if d.get("mesa"):
        parts.append(f"Mesa {d['mesa']}")
    return ", ".join(parts)
