"""Orthographic RGB-D heightmaps as the ARC 2017 system made them (`getHeightmap.m`), and their rotations.

The grid is `ny` x `nx` pixels of `pixel_m` (2 mm) with its origin at `origin` (world meters); column j spans
x, row i spans y, as in the original, then the map is flipped up-down and padded (12 rows, 10 columns on
each side in the ARC system: 200x300 -> 224x320). Per view, points that differ from the empty-bin background
in color (any channel by >= 0.3 of full scale) or depth (> 2 cm, where the background has depth) are
foreground; a pixel's height is the highest foreground point above the origin's z (the original kept the last
point written, which depends on pixel order; the highest is the order-free equivalent). Connected components
under 50 pixels (8-connected, MATLAB `bwareaopen`) are removed per view; views are fused by max; heights are
capped at 30 cm. Optionally, pixels without data where every view's depth was missing are filled at 3 cm
(the original's `heightMap` used for grasping; its saved `raw-heightmap` is unfilled). Color is the color of
the highest point of any kind (background included) over the pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import depth_to_points
from .transforms import apply


@dataclass(frozen=True)
class HeightmapSpec:
    origin: tuple[float, float, float]
    nx: int = 300
    ny: int = 200
    pixel_m: float = 0.002
    max_height_m: float = 0.3
    pad_rows: int = 12
    pad_cols: int = 10
    min_component_px: int = 50
    missing_fill_m: float = 0.03

    @classmethod
    def arc2017(cls, bin_middle_bottom) -> "HeightmapSpec":
        """The ARC 2017 bin heightmap: 0.6 m x 0.4 m around the bin's middle-bottom point."""
        b = np.asarray(bin_middle_bottom, dtype=np.float64).reshape(3)
        return cls(origin=(float(b[0] - 0.3), float(b[1] - 0.2), float(b[2])))

    @property
    def shape(self) -> tuple[int, int]:
        """Output (rows, cols) after padding."""
        return self.ny + 2 * self.pad_rows, self.nx + 2 * self.pad_cols


def foreground_mask(color: np.ndarray, depth_m: np.ndarray, bg_color: np.ndarray, bg_depth_m: np.ndarray,
                    color_tol: float = 0.3, depth_tol_m: float = 0.02) -> np.ndarray:
    """ARC background subtraction: some channel differs by >= `color_tol` (of 255), or the depth differs by
    more than `depth_tol_m` where the background has depth."""
    diff = np.abs(color.astype(np.float32) - bg_color.astype(np.float32)) / 255.0
    fg_color = ~np.all(diff < color_tol, axis=2)
    fg_depth = (bg_depth_m != 0) & (np.abs(depth_m - bg_depth_m) > depth_tol_m)
    return fg_color | fg_depth


def _grid_index(pts: np.ndarray, spec: HeightmapSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row, col, inside) of world points; the original's 1-based round() and bounds, made 0-based."""
    x0, y0, _ = spec.origin
    col = np.round((pts[:, 0] - x0) / spec.pixel_m).astype(np.int64)
    row = np.round((pts[:, 1] - y0) / spec.pixel_m).astype(np.int64)
    inside = (col > 0) & (col <= spec.nx) & (row > 0) & (row <= spec.ny)
    return row - 1, col - 1, inside


def _remove_small(mask: np.ndarray, min_px: int) -> np.ndarray:
    from scipy import ndimage

    lab, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
    if n == 0:
        return mask
    sizes = np.bincount(lab.ravel())
    keep = sizes >= min_px
    keep[0] = False
    return keep[lab]


def heightmap(views, spec: HeightmapSpec, fill_missing: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Fuse views into (rows x cols x 3 uint8 color, rows x cols float32 height in meters, 0 = no data).

    `views`: iterable of dicts with `color` (HxWx3 uint8), `depth_m`, `intrinsics`, `cam_to_world`, and
    `bg_color`, `bg_depth_m` (the empty bin from the same camera).
    """
    ny, nx = spec.ny, spec.nx
    fused = np.zeros(ny * nx, np.float32)
    missing_all = np.ones(ny * nx, bool)
    best_z = np.full(ny * nx, -np.inf)
    color = np.zeros((ny * nx, 3), np.uint8)
    z0 = spec.origin[2]
    for v in views:
        depth, bg_depth = v["depth_m"], v["bg_depth_m"]
        # color of the highest point of any kind
        pts_cam, uv = depth_to_points(depth, v["intrinsics"])
        pts = apply(v["cam_to_world"], pts_cam)
        r, c, ok = _grid_index(pts, spec)
        flat, z, cols = r[ok] * nx + c[ok], pts[ok, 2], v["color"][uv[ok, 1], uv[ok, 0]]
        order = np.lexsort((z, flat))
        flat, z, cols = flat[order], z[order], cols[order]
        last = np.ones(len(flat), bool)
        last[:-1] = flat[:-1] != flat[1:]
        f, zz, cc = flat[last], z[last], cols[last]
        higher = zz > best_z[f]
        best_z[f[higher]], color[f[higher]] = zz[higher], cc[higher]
        # foreground heights
        fg = foreground_mask(v["color"], depth, v["bg_color"], bg_depth) & (depth > 0)
        pts_cam, _ = depth_to_points(depth, v["intrinsics"], fg)
        pts = apply(v["cam_to_world"], pts_cam)
        r, c, ok = _grid_index(pts, spec)
        h = pts[:, 2] - z0
        ok &= h > 0
        view_h = np.zeros(ny * nx, np.float32)
        np.maximum.at(view_h, r[ok] * nx + c[ok], h[ok].astype(np.float32))
        view_h[~_remove_small((view_h > 0).reshape(ny, nx), spec.min_component_px).ravel()] = 0
        np.maximum(fused, view_h, out=fused)
        # where this view's depth is missing, seen through the background depth
        miss = (depth == 0) & (bg_depth > 0)
        pts_cam, _ = depth_to_points(bg_depth, v["intrinsics"], miss)
        pts = apply(v["cam_to_world"], pts_cam)
        r, c, ok = _grid_index(pts, spec)
        view_miss = np.zeros(ny * nx, bool)
        view_miss[r[ok] * nx + c[ok]] = True
        view_miss = _remove_small(view_miss.reshape(ny, nx), spec.min_component_px).ravel()
        missing_all &= view_miss
    fused = np.minimum(fused, spec.max_height_m)
    if fill_missing:
        fused[(fused == 0) & missing_all] = spec.missing_fill_m
    height = np.flipud(fused.reshape(ny, nx))
    color = np.flipud(color.reshape(ny, nx, 3))
    pr, pc = spec.pad_rows, spec.pad_cols
    return (np.pad(color, ((pr, pr), (pc, pc), (0, 0))), np.pad(height, ((pr, pr), (pc, pc))).astype(np.float32))


def rotation_of(angle_deg: float, k: int = 16) -> int:
    """The rotation index (0 to k/2 - 1; r + k/2 is equivalent, a parallel-jaw grasp being symmetric under a
    half turn) in whose map (`rotations`) a closing direction at visual angle `angle_deg` (counter-clockwise from
    the image's x axis) is horizontal: round(((-a) mod 180) / (360 / k))."""
    return int(round(((-angle_deg) % 180.0) / (360.0 / k))) % (k // 2)


def rotate_point(x: float, y: float, r: int, shape: tuple[int, int], k: int = 16) -> tuple[float, float]:
    """Where pixel (x, y) of a map of `shape` (rows, cols) lands in rotation r's map (`rotations`)."""
    import cv2

    H, W = shape[:2]
    u, v = cv2.getRotationMatrix2D(((W - 1) / 2, (H - 1) / 2), r * 360.0 / k, 1.0) @ np.array([x, y, 1.0])
    return float(u), float(v)


def rotate(img: np.ndarray, r: int, k: int = 16) -> np.ndarray:
    """`img` turned by r x 360/k degrees about its centre (counter-clockwise in the image), same size;
    nearest-neighbour for integer images (labels), bilinear for float images. r may be negative (back)."""
    import cv2

    H, W = img.shape[:2]
    interp = cv2.INTER_LINEAR if np.issubdtype(img.dtype, np.floating) else cv2.INTER_NEAREST
    M = cv2.getRotationMatrix2D(((W - 1) / 2, (H - 1) / 2), r * 360.0 / k, 1.0)
    return cv2.warpAffine(img, M, (W, H), flags=interp, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def rotations(img: np.ndarray, k: int = 16) -> np.ndarray:
    """`img` in all k rotations (`rotate`), k x H x W[xC]."""
    return np.stack([rotate(img, r, k) for r in range(k)])
