"""`shelftote doctor`: what is installed, whether SAPIEN finds a Vulkan device, what to install when not."""

from __future__ import annotations

import importlib.metadata as md
import os
import platform
import subprocess
import sys

PACKAGES = [("numpy", "core"), ("scipy", "core"), ("opencv-python-headless", "core"), ("open3d", "core"),
            ("trimesh", "core"), ("pillow", "core"), ("rich", "core"), ("pyyaml", "core"), ("scikit-image", "core"),
            ("matplotlib", "core"), ("pycocotools", "core"), ("sapien", "sim"), ("mani-skill", "sim"),
            ("gymnasium", "sim"), ("coacd", "sim"), ("manifold3d", "sim"), ("torch", "models"), ("pycolmap", "models"), ("ray", "dist"),
            ("pytest", "dev"), ("selenium", "dev")]

VULKAN_HELP = ("install Mesa's lavapipe Vulkan driver (Mesa >= 24.3): on Debian 12 add the bookworm-backports "
               "suite to /etc/apt/sources.list.d/debian.sources and run `apt-get install -t bookworm-backports "
               "mesa-vulkan-drivers libvulkan1`; on Debian 13 `apt-get install mesa-vulkan-drivers libvulkan1`; "
               "or run `bash .ci/system-deps` from the shelftote repository")

_PROBE = r"""
import sapien
dev = sapien.render.get_device_summary() if hasattr(sapien.render, 'get_device_summary') else ''
scene = sapien.Scene()
cam = scene.add_camera('probe', 32, 24, 1.0, 0.01, 10.0)
scene.update_render(); cam.take_picture()
print('OK', str(dev).replace('\n', ' | ')[:300], flush=True)
import os; os._exit(0)  # SAPIEN on lavapipe can crash in teardown after a good frame
"""


def vulkan_status(timeout: float = 60.0) -> tuple[bool, str]:
    """(usable, detail): renders one tiny SAPIEN frame in a subprocess (a failing driver can abort the process)."""
    try:
        md.version("sapien")
    except md.PackageNotFoundError:
        return False, "sapien is not installed (pip install 'shelftote[sim]')"
    try:
        p = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, f"SAPIEN render probe timed out after {timeout:.0f} s"
    out = (p.stdout + p.stderr).strip()
    if p.returncode == 0 and "OK" in p.stdout:
        return True, p.stdout.strip().split("OK", 1)[1].strip() or "rendered a frame"
    last = [line for line in out.splitlines() if line.strip()][-1:] or ["no output"]
    return False, f"SAPIEN could not render ({last[0][:200]})"


def report(check_vulkan: bool = True) -> tuple[list[tuple[str, str, str]], bool]:
    """Rows (what, status, detail) and whether the core is complete."""
    from . import machine

    rows = [("python", platform.python_version(), sys.executable), ("platform", platform.platform(), ""),
            ("machine", machine.summary(), "what generated data's bytes depend on (docs/evaluation.md, "
                                           "'Numbers and the machine')")]
    core_ok = True
    for name, extra in PACKAGES:
        try:
            rows.append((name, md.version(name), extra))
        except md.PackageNotFoundError:
            rows.append((name, "missing", f"pip install 'shelftote[{extra}]'" if extra != "core" else "required"))
            core_ok &= extra != "core"
    try:
        import open3d  # noqa: F401
    except OSError as e:
        rows.append(("open3d import", "fails", f"{e}; on Debian: apt-get install libusb-1.0-0"))
        core_ok = False
    checks = {ep.name: ep for ep in md.entry_points(group="shelftote.checks")}  # the other packages' own checks
    if "annotate" not in checks:
        rows.append(("annotation front end", "missing", "the annotate package is not installed"))
    for name, ep in sorted(checks.items()):
        try:
            rows.append(ep.load()())
        except Exception as e:  # noqa: BLE001  (one broken check should not hide the others)
            rows.append((name, "fails", f"{type(e).__name__}: {e}"))
    if check_vulkan:
        ok, detail = vulkan_status()
        rows.append(("vulkan (SAPIEN)", "ok" if ok else "unusable", detail if ok else f"{detail}; {VULKAN_HELP}"))
    rows.append(("SHELFTOTE_CACHE", os.environ.get("SHELFTOTE_CACHE", "(default)"), ""))
    return rows, core_ok
