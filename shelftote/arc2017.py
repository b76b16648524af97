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


# --- the image-matching (recognition) set ---------------------------------------------------------------------

MATCHING_CROP = (120, 30, 520, 430)  # x0, y0, x1, y1 of the observed images, as the original test.lua crops them


def read_list(path: Path) -> list[str]:
    """A list file of the image-matching set: one entry a line (blank lines skipped)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    try:
        return [line.strip() for line in path.read_text().splitlines() if line.strip()]
    except UnicodeDecodeError as e:
        raise InputError(path, f"not a text file ({e.reason} at byte {e.start})") from None


def read_int_list(path: Path, lo: int, hi: int) -> list[int]:
    """One integer label a line, each in [lo, hi] (1-based class indices)."""
    out = []
    for row, s in enumerate(read_list(path), start=1):
        try:
            v = int(float(s))
        except ValueError:
            raise InputError(path, f"expected an integer label, got {s[:40]!r}", row=row) from None
        if not lo <= v <= hi:
            raise InputError(path, f"label {v} is outside 1..{hi} (the classes' 1-based indices)", row=row)
        out.append(v)
    return out


def read_candidate_rows(path: Path, n_classes: int) -> list[list[int]]:
    """`test-other-objects-list.txt`: per test image, the 1-based ids of the objects in the bin (its candidates),
    separated by spaces, tabs or commas; zeros (MATLAB's dlmread padding) are dropped."""
    out = []
    for row, s in enumerate(read_list(path), start=1):
        try:
            ids = [int(float(x)) for x in s.replace(",", " ").split()]
        except ValueError:
            raise InputError(path, f"expected class ids, got {s[:40]!r}", row=row) from None
        ids = [i for i in ids if i != 0]
        bad = [i for i in ids if not 1 <= i <= n_classes]
        if bad:
            raise InputError(path, f"class id {bad[0]} is outside 1..{n_classes}", row=row)
        seen = []
        for i in ids:
            if i not in seen:
                seen.append(i)
        out.append(seen)
    return out


def class_folders(path: Path) -> list[str]:
    """The class folders of `path` in MATLAB `dir` order (byte order), as the original evaluator lists them."""
    path = Path(path)
    if not path.is_dir():
        raise InputError(path, "folder not found (the image-matching set's class folders)")
    names = sorted((p.name for p in path.iterdir() if p.is_dir() and not p.name.startswith(".")),
                   key=lambda n: n.encode())
    if not names:
        raise InputError(path, "holds no class folders")
    return names
