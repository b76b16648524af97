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
from .constants import AFFORDANCE_NEGATIVE as LABEL_NEGATIVE, AFFORDANCE_POSITIVE as LABEL_POSITIVE
from .constants import AFFORDANCE_UNLABELED as LABEL_UNLABELED, N_ROTATIONS, ROTATION_STEP_DEG
from .errors import InputError
from .textfiles import read_lines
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
    if not all(np.isfinite(flat)):
        raise InputError(path, "values must be finite (found nan or inf)")
    return np.array(flat, dtype=np.float64).reshape(shape)


def read_intrinsics(path: str | Path, width: int = 640, height: int = 480) -> Intrinsics:
    K = read_matrix(path, (3, 3))
    if K[0, 0] <= 0 or K[1, 1] <= 0 or K[0, 1] != 0 or K[1, 0] != 0 or list(K[2]) != [0, 0, 1]:
        raise InputError(path, "not a camera matrix [[fx 0 cx] [0 fy cy] [0 0 1]] with fx, fy > 0")
    return Intrinsics.from_K(K, width, height)


def read_pose(path: str | Path) -> np.ndarray:
    T = read_matrix(path, (4, 4))
    problem = rigid_problem(T, tol=1e-3)
    if problem:
        raise InputError(path, f"camera pose is not a rigid transform: {problem}")
    return T


def camera_ids(capture_dir: Path) -> list[int]:
    import re

    ids = set()
    for kind in ("color", "depth"):  # a camera with either image is a camera: the other must be there too
        for p in Path(capture_dir).glob(f"input-*.{kind}.png"):
            m = re.fullmatch(rf"input-(\d{{1,4}})\.{kind}\.png", p.name)
            if m is None:
                raise InputError(p, f"capture images are named input-<camera number>.{kind}.png")
            ids.add(int(m.group(1)))
    ids = sorted(ids)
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
            "depth_m": images.read_depth_deci_mm(d / f"input-{k}.depth.png", shape, np.float64),  # as MATLAB
            "bg_color": images.read_color(d / f"background-{k}.color.png", shape),
            "bg_depth_m": images.read_depth_deci_mm(d / f"background-{k}.depth.png", shape, np.float64),
            "intrinsics": intr,
            "cam_to_world": read_pose(d / f"camera-{k}.pose.txt"),
        })
    bin_pos = read_matrix(d / "bin-position.txt", (3,))
    if not (np.abs(bin_pos) <= 10.0).all():  # meters from the robot's base: the ARC cell is a few meters across
        raise InputError(d / "bin-position.txt", f"the bin position {bin_pos.tolist()} lies more than 10 m from the "
                                                 "robot's base (meters expected)")
    return views, bin_pos


# --- the image-matching (recognition) set ---------------------------------------------------------------------

MATCHING_CROP = (120, 30, 520, 430)  # x0, y0, x1, y1 of the observed images, as the original test.lua crops them


def read_list(path: Path) -> list[str]:
    """A list file of the image-matching set: one entry a line (blank lines skipped)."""
    return [line.strip() for line in read_lines(path) if line.strip()]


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


# --- the suction and parallel-jaw affordance sets ------------------------------------------------------------------
#
# Suction (suction-based-grasping-dataset.zip, and `generators run affordance`'s suction/): DIR/color-input/NAME.png,
# depth-input/NAME.png (uint16, 1e-4 m), color-background/, depth-background/, camera-intrinsics/NAME.txt (3x3),
# label/NAME.png (0 negative, 128 positive, 255 unlabeled), test-split.txt and train-split.txt (one NAME a line).
# Parallel-jaw (parallel-jaw-grasping-dataset.zip): DIR/heightmap-color/NAME.png, heightmap-depth/NAME.png (224x320,
# uint16, 1e-4 m), label/NAME.good.txt and NAME.bad.txt (one grasp a line: x1 y1 x2 y2, the fingers' positions in
# 1-based heightmap pixels), test-split.txt, train-split.txt; generated sets (`generators run affordance`'s
# parallel-jaw/) hold label/NAME-RR.png per rotation instead (RR = 00..15, in the frame of `heightmap.rotate(., RR)`).
#
# One split rule for both: SPLIT-split.txt where it exists; without it, test is every labelled image and train
# every labelled image not listed in test-split.txt.

GRID_CELL = 8  # the ARC grasping network's output stride: labels and scores on a 40x40 grid of the padded map
GRID_PAD_ROWS = 48  # processLabels.m pads the 224x320 heightmap to 320x320 (rows 49:272)


def _listed(path: Path) -> list[str]:
    return read_list(path)


def _label_names(label_dir: Path, kind: str) -> list[str]:
    if not label_dir.is_dir():
        return []
    if kind == "suction":
        return sorted(p.stem for p in label_dir.glob("*.png"))
    names = {p.name[: -len("-00.png")] for p in label_dir.glob("*-00.png")}
    names |= {p.name.rsplit(".", 2)[0] for p in label_dir.glob("*.good.txt")}
    names |= {p.name.rsplit(".", 2)[0] for p in label_dir.glob("*.bad.txt")}
    return sorted(names)


def split_names(root: Path, kind: str, split: str = "test") -> list[str]:
    """The image names of `split` (see the split rule above); `root` may also be a bare label folder (every
    labelled image)."""
    root = Path(root)
    listing = root / f"{split}-split.txt"
    if listing.is_file():
        return _listed(listing)
    label_dir = root / "label" if (root / "label").is_dir() else root
    names = _label_names(label_dir, kind)
    if split != "test" and (root / "test-split.txt").is_file():
        test = set(_listed(root / "test-split.txt"))
        names = [n for n in names if n not in test]
    if not names:
        raise InputError(label_dir, f"no {kind} labels for the {split} split (not an ARC affordance dataset?)")
    return names


def suction_sample(root: Path, name: str):
    """(inputs, labels) of one image of a suction set: inputs {"color", "depth_m", "bg_color", "bg_depth_m",
    "intrinsics"}, labels() -> HxW uint8 (read when called)."""
    root = Path(root)
    color = images.read_color(root / "color-input" / f"{name}.png")
    shape = color.shape[:2]
    return {
        "color": color,
        "depth_m": images.read_depth_deci_mm(root / "depth-input" / f"{name}.png", shape),
        "bg_color": images.read_color(root / "color-background" / f"{name}.png", shape),
        "bg_depth_m": images.read_depth_deci_mm(root / "depth-background" / f"{name}.png", shape),
        "intrinsics": read_intrinsics(root / "camera-intrinsics" / f"{name}.txt", shape[1], shape[0]),
    }, (lambda p=root / "label" / f"{name}.png", s=shape: images.read_affordance_label(p, s))


def suction_samples(root: Path, split: str = "test"):
    """(name, inputs, labels) per image of `split` (see `suction_sample`)."""
    for name in split_names(root, "suction", split):
        yield (name, *suction_sample(root, name))


class GraspLabels:
    """The labels of one heightmap: `maps()` -> 16 x H x W uint8 in the frames of `heightmap.rotate(., r)`;
    `grid()` -> 16 x 40 x 40 on the original's grid in its rotation order (rotation k: the padded map turned
    clockwise by k x 22.5 degrees), for sets labelled with grasp endpoints (else None)."""

    def __init__(self, label_dir: Path, name: str, shape: tuple[int, int]):
        self.label_dir, self.name, self.shape = Path(label_dir), name, shape
        self.endpoints = any((self.label_dir / f"{name}.{k}.txt").is_file() for k in ("good", "bad"))

    def _txt(self):
        return (read_grasp_endpoints(self.label_dir / f"{self.name}.good.txt"),
                read_grasp_endpoints(self.label_dir / f"{self.name}.bad.txt"))

    def grid(self) -> np.ndarray | None:
        return grasp_label_grid(*self._txt()) if self.endpoints else None

    def maps(self) -> np.ndarray:
        if self.endpoints:
            return grid_to_maps(self.grid(), self.shape)
        out = []
        for r in range(N_ROTATIONS):
            p = self.label_dir / f"{self.name}-{r:02d}.png"
            if not p.is_file():
                raise InputError(p, "file not found (each heightmap needs 16 rotation labels, or NAME.good.txt / "
                                    "NAME.bad.txt grasp endpoints)")
            out.append(images.read_affordance_label(p, self.shape))
        return np.stack(out)


def grasp_sample(root: Path, name: str):
    """(inputs, GraspLabels) of one heightmap of a parallel-jaw set: inputs {"color", "height_m"}."""
    root = Path(root)
    color = images.read_color(root / "heightmap-color" / f"{name}.png")
    shape = color.shape[:2]
    return ({"color": color, "height_m": images.read_depth_deci_mm(root / "heightmap-depth" / f"{name}.png", shape)},
            GraspLabels(root / "label", name, shape))


def grasp_samples(root: Path, split: str = "test"):
    """(name, inputs, GraspLabels) per heightmap of `split` (see `grasp_sample`)."""
    for name in split_names(root, "grasp", split):
        yield (name, *grasp_sample(root, name))


def read_grasp_endpoints(path: Path) -> np.ndarray:
    """N x 4 grasps (x1, y1, x2, y2: the fingers, 1-based heightmap pixels) of a `.good.txt` / `.bad.txt` file;
    none where the file is absent or empty (the original's try/catch around dlmread)."""
    path = Path(path)
    if not path.is_file():
        return np.zeros((0, 4))
    rows = []
    for row, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            vals = [float(v) for v in line.replace(",", " ").split()]
        except ValueError:
            raise InputError(path, f"non-numeric value in {line.strip()[:60]!r}", row=row) from None
        if len(vals) != 4 or not np.isfinite(vals).all():
            raise InputError(path, f"expected 4 numbers (x1 y1 x2 y2), got {len(vals)}", row=row)
        if vals[:2] == vals[2:]:
            raise InputError(path, "the two finger positions coincide (no grasp direction)", row=row)
        rows.append(vals)
    return np.array(rows, dtype=np.float64).reshape(-1, 4)


def _matlab_round(x):
    return np.sign(x) * np.floor(np.abs(x) + 0.5)


def imrotate_nearest_crop(img: np.ndarray, angle_deg: float) -> np.ndarray:
    """MATLAB `imrotate(img, angle, 'nearest', 'crop')`: turned counter-clockwise (as displayed) by `angle` about
    the image centre, same size, nearest neighbour, 0 outside; multiples of 90 degrees exactly (rot90)."""
    a = angle_deg % 360.0
    H, W = img.shape[:2]
    if a % 90 == 0:
        if a % 180 and H != W:
            raise ValueError("a quarter turn of a non-square image does not fit the same frame")
        return np.rot90(img, int(a // 90)).copy()
    cy, cx = (H + 1) / 2.0, (W + 1) / 2.0
    yy, xx = np.meshgrid(np.arange(1, H + 1, dtype=np.float64), np.arange(1, W + 1, dtype=np.float64), indexing="ij")
    t = np.deg2rad(a)
    # output (x', y') came from input (x, y) = rotated back by the angle (y points down)
    dx, dy = xx - cx, yy - cy
    xs = _matlab_round(dx * np.cos(t) - dy * np.sin(t) + cx).astype(np.int64)
    ys = _matlab_round(dx * np.sin(t) + dy * np.cos(t) + cy).astype(np.int64)
    ok = (xs >= 1) & (xs <= W) & (ys >= 1) & (ys <= H)
    out = np.zeros_like(img)
    out[ok] = img[ys[ok] - 1, xs[ok] - 1]
    return out


def grasp_label_grid(good: np.ndarray, bad: np.ndarray, shape: tuple[int, int] = (224, 320)) -> np.ndarray:
    """The labels `processLabels.m` makes from grasp endpoints: 16 x 40 x 40 uint8 (128 good, 0 bad, 255 none)
    on the 1/8 grid of the heightmap padded to 320 x 320, in the original's rotation order (rotation k: the map
    turned clockwise by k x 22.5 degrees, `imrotate(., 360 - 22.5 k, 'crop')`). Each grasp marks the cell of its
    centre, round((centre - 1) / 8 + 1), in the rotation round(angle / 22.5 + 1) of its direction (finger 1
    minus finger 2, angle counter-clockwise from the x axis) and in the opposite one; a rotation index of 17
    (angles of 348.75 degrees and more) marks only the opposite one, as the original's 16-channel loop sees
    it; a centre outside the grid is dropped. Good labels win over bad ones."""
    side = shape[1] // GRID_CELL
    pad = (shape[1] - shape[0]) // 2

    def marks(grasps):
        m = np.zeros((N_ROTATIONS, side, side), np.uint8)
        for x1, y1, x2, y2 in np.asarray(grasps, dtype=np.float64).reshape(-1, 4):
            y1, y2 = y1 + pad, y2 + pad
            cx, cy = _matlab_round(((x1 + x2) / 2 - 1) / GRID_CELL + 1), _matlab_round(((y1 + y2) / 2 - 1) / GRID_CELL + 1)
            if not (1 <= cx <= side and 1 <= cy <= side):
                continue
            d = np.array([x1 - x2, y1 - y2]) / np.hypot(x1 - x2, y1 - y2)
            angle = np.rad2deg(np.arctan2(-d[1], d[0])) % 360.0
            rot = int(_matlab_round(angle / ROTATION_STEP_DEG + 1))
            if rot <= N_ROTATIONS:
                m[rot - 1, int(cy) - 1, int(cx) - 1] = 1
            m[(rot - 1 + 8) % N_ROTATIONS, int(cy) - 1, int(cx) - 1] = 1
        return m

    g, b = marks(good), marks(bad)
    out = np.full((N_ROTATIONS, side, side), LABEL_UNLABELED, np.uint8)
    for k in range(N_ROTATIONS):
        angle = 360.0 - k * ROTATION_STEP_DEG
        out[k][imrotate_nearest_crop(b[k], angle) > 0] = LABEL_NEGATIVE
        out[k][imrotate_nearest_crop(g[k], angle) > 0] = LABEL_POSITIVE
    return out


def grid_to_maps(grid: np.ndarray, shape: tuple[int, int] = (224, 320)) -> np.ndarray:
    """16 x 40 x 40 labels in the original's order -> 16 x H x W at heightmap resolution in shelftote's rotation
    frames: each cell an 8 x 8 block of the padded map, the padding rows cut. The original's rotation k (clockwise
    k x 22.5 degrees) is shelftote's rotation (16 - k) mod 16 (counter-clockwise), about the same centre."""
    pad = (shape[1] - shape[0]) // 2
    out = np.empty((N_ROTATIONS,) + tuple(shape), np.uint8)
    for k in range(N_ROTATIONS):
        full = np.repeat(np.repeat(grid[k], GRID_CELL, axis=0), GRID_CELL, axis=1)
        out[(N_ROTATIONS - k) % N_ROTATIONS] = full[pad: pad + shape[0], : shape[1]]
    return out


def maps_to_grid(maps: np.ndarray) -> np.ndarray:
    """16 x H x W scores in shelftote's rotation frames -> 16 x 40 x 40 on the original's grid and rotation order:
    the map placed in the padded 320 x 320 frame (0 in the padding) and max-pooled over each 8 x 8 cell."""
    n, H, W = maps.shape
    pad = (W - H) // 2
    side = W // GRID_CELL
    out = np.empty((N_ROTATIONS, side, side), np.float64)
    for k in range(N_ROTATIONS):
        full = np.zeros((W, W), np.float64)
        full[pad: pad + H] = maps[(N_ROTATIONS - k) % N_ROTATIONS]
        out[k] = full.reshape(side, GRID_CELL, side, GRID_CELL).max(axis=(1, 3))
    return out
