"""Readers for the ARC 2017 layouts (arc-robot-vision): captures, intrinsics and pose text files.

Parallel-jaw capture folder: `input-K.color.png`, `input-K.depth.png`, `background-K.color.png`,
`background-K.depth.png`, `camera-K.intrinsics.txt` (3x3), `camera-K.pose.txt` (4x4 camera-to-world),
`bin-position.txt` (the bin's middle-bottom point, world meters). Depth: plain uint16 deci-millimetres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import images
from .camera import Intrinsics
from .errors import InputError
from .transforms import rigid_problem


def read_matrix(path: str | Path, shape: tuple[int, ...]) -> np.ndarray:
    """A whitespace-separated numeric matrix of exactly `shape`."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    rows = []
    for lineno, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            rows.append([float(v) for v in line.split()])
        except ValueError:
            raise InputError(path, f"non-numeric value in {line.strip()[:60]!r}", row=lineno) from None
    flat = [v for r in rows for v in r]
    n = int(np.prod(shape))
    if len(flat) != n:
        raise InputError(path, f"expected {n} numbers ({'x'.join(map(str, shape))}), got {len(flat)}")
    return np.array(flat, dtype=np.float64).reshape(shape)


def read_intrinsics(path: str | Path, width: int = 640, height: int = 480) -> Intrinsics:
    return Intrinsics.from_K(read_matrix(path, (3, 3)), width, height)


def read_pose(path: str | Path) -> np.ndarray:
    T = read_matrix(path, (4, 4))
    problem = rigid_problem(T, tol=1e-3)
    if problem:
        raise InputError(path, f"camera pose is not a rigid transform: {problem}")
    return T


def camera_ids(capture_dir: Path) -> list[int]:
    ids = sorted(int(p.name.split("-")[1].split(".")[0]) for p in Path(capture_dir).glob("input-*.color.png"))
    if not ids:
        raise InputError(capture_dir, "no input-K.color.png files (not an ARC 2017 capture folder)")
    return ids


def read_capture(capture_dir: str | Path) -> tuple[list[dict], np.ndarray]:
    """(views for `heightmap.heightmap`, bin middle-bottom point) of a parallel-jaw capture folder."""
    d = Path(capture_dir)
    if not d.is_dir():
        raise InputError(d, "capture folder not found")
    views = []
    for k in camera_ids(d):
        color = images.read_color(d / f"input-{k}.color.png")
        shape = color.shape[:2]
        intr = read_intrinsics(d / f"camera-{k}.intrinsics.txt", shape[1], shape[0])
        views.append({
            "color": color,
            "depth_m": images.read_depth_deci_mm(d / f"input-{k}.depth.png", shape),
            "bg_color": images.read_color(d / f"background-{k}.color.png", shape),
            "bg_depth_m": images.read_depth_deci_mm(d / f"background-{k}.depth.png", shape),
            "intrinsics": intr,
            "cam_to_world": read_pose(d / f"camera-{k}.pose.txt"),
        })
    return views, read_matrix(d / "bin-position.txt", (3,))
