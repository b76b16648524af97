"""Orthographic RGB-D heightmaps as the ARC 2017 system made them (`getHeightmap.m`), and their rotations.

The grid is `ny` x `nx` pixels of `pixel_m` (2 mm) with its origin at `origin` (world meters); column j spans
x, row i spans y, as in the original, then the map is flipped up-down and padded (12 rows, 10 columns on each
side in the ARC system: 200x300 -> 224x320). Per view, points that differ from the empty-bin background in
color (not every channel within 0.3 of full scale) or depth (by more than 2 cm, where the background has depth)
are foreground. Connected components under 50 pixels (8-connected, MATLAB `bwareaopen`) are removed per view;
views are fused by max; heights are capped at 30 cm. Optionally, pixels without data where every view's depth
was missing are filled at 3 cm (the original's `heightMap` used for grasping; its saved `raw-heightmap` is
unfilled).

Rules (`rule`):
- "arc2017" (default), the original's, which the released ARC heightmaps and any network trained on them used:
  pixels back-projected with 1-based coordinates (`meshgrid(1:640, 1:480)` minus cx, cy), grid cells by MATLAB's
  round (half away from zero), and each cell keeping the last point written in MATLAB's column-major pixel
  order: a view's height from its foreground points with depth and positive height, the color from every
  point of every view (camera 1 after camera 0; pixels without depth too, which land under the camera).
- "highest" (order-free): 0-based pixel coordinates, each cell's highest point (foreground for the height, any
  valid point for the color), independent of pixel order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .constants import N_ROTATIONS
from .geometry import depth_to_points
from .transforms import apply

RULES = ("arc2017", "highest")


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
    flip: bool = True  # the ARC maps are flipped up-down; the pushing benchmark's (row = y) are not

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
    """ARC background subtraction: not every channel within `color_tol` (of 255), or the depth differs by more
    than `depth_tol_m` where the background has depth."""
    diff = np.abs(color.astype(np.float64) / 255.0 - bg_color.astype(np.float64) / 255.0)
    fg_color = ~np.all(diff < color_tol, axis=2)
    fg_depth = (bg_depth_m != 0) & (np.abs(depth_m.astype(np.float64) - bg_depth_m) > depth_tol_m)
    return fg_color | fg_depth


def matlab_round(x: np.ndarray) -> np.ndarray:
    """MATLAB's round: half away from zero."""
    return np.sign(x) * np.floor(np.abs(x) + 0.5)


def grid_cell(pts: np.ndarray, spec: HeightmapSpec, rule: str = "arc2017") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row, col, inside) of Nx3 world points in the unflipped, unpadded grid: the original's 1-based rounded
    cells and bounds, made 0-based (MATLAB's round for "arc2017", numpy's for "highest")."""
    x0, y0, _ = spec.origin
    rnd = matlab_round if rule == "arc2017" else np.round
    with np.errstate(invalid="ignore"):
        col = rnd((pts[:, 0] - x0) / spec.pixel_m)
        row = rnd((pts[:, 1] - y0) / spec.pixel_m)
        inside = (col > 0) & (col <= spec.nx) & (row > 0) & (row <= spec.ny)
    return np.where(inside, row, 1).astype(np.int64) - 1, np.where(inside, col, 1).astype(np.int64) - 1, inside


def _remove_small(mask: np.ndarray, min_px: int) -> np.ndarray:
    from scipy import ndimage

    lab, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
    if n == 0:
        return mask
    sizes = np.bincount(lab.ravel())
    keep = sizes >= min_px
    keep[0] = False
    return keep[lab]


def _last_per_cell(flat: np.ndarray) -> np.ndarray:
    """Indices of the last occurrence of each cell in `flat` (the value a MATLAB indexed assignment keeps)."""
    rev = flat[::-1]
    _, first_in_rev = np.unique(rev, return_index=True)
    return len(flat) - 1 - first_in_rev


def _world_points(depth: np.ndarray, intr, cam_to_world: np.ndarray, one_based: bool, column_major: bool):
    """World points of every pixel (depth 0 included: the camera centre) in MATLAB's column-major order or
    row-major, with 1- or 0-based pixel coordinates; and the flat pixel index of each."""
    H, W = depth.shape
    off = 1.0 if one_based else 0.0
    u, v = np.meshgrid(np.arange(W, dtype=np.float64) + off, np.arange(H, dtype=np.float64) + off)
    order = "F" if column_major else "C"
    z = depth.astype(np.float64).ravel(order)
    pts = np.stack([(u.ravel(order) - intr.cx) * z / intr.fx, (v.ravel(order) - intr.cy) * z / intr.fy, z], axis=1)
    pix = np.arange(H * W).reshape(H, W).ravel(order)
    return apply(cam_to_world, pts), pix


def heightmap(views, spec: HeightmapSpec, fill_missing: bool = False, rule: str = "arc2017"
              ) -> tuple[np.ndarray, np.ndarray]:
    """Fuse views into (rows x cols x 3 uint8 color, rows x cols float32 height in meters, 0 = no data).

    `views`: iterable of dicts with `color` (HxWx3 uint8), `depth_m`, `intrinsics`, `cam_to_world`, and
    `bg_color`, `bg_depth_m` (the empty bin from the same camera; without them every point with depth counts as
    foreground and nothing as missing). `rule`: "arc2017" or "highest" (above)."""
    if rule not in RULES:
        raise ValueError(f"rule must be one of {RULES}, got {rule!r}")
    ny, nx = spec.ny, spec.nx
    arc = rule == "arc2017"
    fused = np.zeros(ny * nx, np.float64)
    missing_all = np.ones(ny * nx, bool)
    color = np.zeros((ny * nx, 3), np.uint8)
    best_z = np.full(ny * nx, -np.inf)
    z0 = spec.origin[2]
    for v in views:
        depth = v["depth_m"]
        bg_depth = v.get("bg_depth_m")
        img = v["color"].reshape(-1, 3)
        fg = depth != 0
        if bg_depth is not None:
            fg = fg & foreground_mask(v["color"], depth, v["bg_color"], bg_depth)
        else:
            bg_depth = np.zeros_like(depth)
        fg = fg.ravel()
        if arc:
            pts, pix = _world_points(depth, v["intrinsics"], v["cam_to_world"], True, True)
            r, c, ok = grid_cell(pts, spec, rule)
            flat = r * nx + c
            # color: every point, the last written per cell (and later views over earlier ones)
            sel = np.flatnonzero(ok)
            last = sel[_last_per_cell(flat[sel])]
            color[flat[last]] = img[pix[last]]
            # height: foreground points with depth and positive height, the last written per cell
            h = pts[:, 2] - z0
            sel = np.flatnonzero(ok & (h > 0) & fg[pix])
            last = sel[_last_per_cell(flat[sel])]
            view_h = np.zeros(ny * nx, np.float64)
            view_h[flat[last]] = h[last]
        else:
            pts_cam, uv = depth_to_points(depth, v["intrinsics"])
            pts = apply(v["cam_to_world"], pts_cam)
            r, c, ok = grid_cell(pts, spec, rule)
            f, z, cols = r[ok] * nx + c[ok], pts[ok, 2], v["color"][uv[ok, 1], uv[ok, 0]]
            order = np.lexsort((z, f))
            f, z, cols = f[order], z[order], cols[order]
            top = np.ones(len(f), bool)
            top[:-1] = f[:-1] != f[1:]
            higher = z[top] > best_z[f[top]]
            best_z[f[top][higher]], color[f[top][higher]] = z[top][higher], cols[top][higher]
            fg2 = fg.reshape(depth.shape)[uv[:, 1], uv[:, 0]]
            h = pts[:, 2] - z0
            keep = ok & fg2 & (h > 0)
            view_h = np.zeros(ny * nx, np.float64)
            np.maximum.at(view_h, r[keep] * nx + c[keep], h[keep])
        if spec.min_component_px > 1:
            view_h[~_remove_small((view_h > 0).reshape(ny, nx), spec.min_component_px).ravel()] = 0
        np.maximum(fused, view_h, out=fused)
        # where this view's depth is missing, seen through the background depth
        miss = (depth == 0) & (bg_depth > 0)
        if arc:
            bpts, bpix = _world_points(bg_depth, v["intrinsics"], v["cam_to_world"], True, True)
            bpts = bpts[miss.ravel(order="F")]
        else:
            bcam, _ = depth_to_points(bg_depth, v["intrinsics"], miss)
            bpts = apply(v["cam_to_world"], bcam)
        r, c, ok = grid_cell(bpts, spec, rule)
        view_miss = np.zeros(ny * nx, bool)
        view_miss[r[ok] * nx + c[ok]] = True
        missing_all &= _remove_small(view_miss.reshape(ny, nx), spec.min_component_px).ravel()
    fused = np.minimum(fused, spec.max_height_m)
    if fill_missing:
        fused[(fused == 0) & missing_all] = spec.missing_fill_m
    height, color = fused.reshape(ny, nx), color.reshape(ny, nx, 3)
    if spec.flip:
        height, color = np.flipud(height), np.flipud(color)
    pr, pc = spec.pad_rows, spec.pad_cols
    return (np.pad(color, ((pr, pr), (pc, pc), (0, 0))), np.pad(height, ((pr, pr), (pc, pc))).astype(np.float32))


def rotation_of(angle_deg: float, k: int = N_ROTATIONS) -> int:
    """The rotation index (0 to k/2 - 1; r + k/2 is equivalent, a parallel-jaw grasp being symmetric under a
    half turn) in whose map (`rotations`) a closing direction at visual angle `angle_deg` (counter-clockwise from
    the image's x axis) is horizontal: round(((-a) mod 180) / (360 / k))."""
    return int(round(((-angle_deg) % 180.0) / (360.0 / k))) % (k // 2)


def rotate_point(x: float, y: float, r: int, shape: tuple[int, int], k: int = N_ROTATIONS) -> tuple[float, float]:
    """Where pixel (x, y) of a map of `shape` (rows, cols) lands in rotation r's map (`rotations`)."""
    import cv2

    H, W = shape[:2]
    u, v = cv2.getRotationMatrix2D(((W - 1) / 2, (H - 1) / 2), r * 360.0 / k, 1.0) @ np.array([x, y, 1.0])
    return float(u), float(v)


def rotate(img: np.ndarray, r: int, k: int = N_ROTATIONS) -> np.ndarray:
    """`img` turned by r x 360/k degrees about its centre (counter-clockwise in the image), same size;
    nearest-neighbour for integer images (labels), bilinear for float images. r may be negative (back)."""
    import cv2

    H, W = img.shape[:2]
    interp = cv2.INTER_LINEAR if np.issubdtype(img.dtype, np.floating) else cv2.INTER_NEAREST
    M = cv2.getRotationMatrix2D(((W - 1) / 2, (H - 1) / 2), r * 360.0 / k, 1.0)
    return cv2.warpAffine(img, M, (W, H), flags=interp, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def rotations(img: np.ndarray, k: int = N_ROTATIONS) -> np.ndarray:
    """`img` in all k rotations (`rotate`), k x H x W[xC]."""
    return np.stack([rotate(img, r, k) for r in range(k)])
