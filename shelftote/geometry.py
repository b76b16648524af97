"""Pinhole geometry: depth to points and back, multi-view fusion. Pure numpy; meters."""

from __future__ import annotations

import numpy as np

from .camera import Intrinsics
from .transforms import apply


def depth_to_points(depth_m: np.ndarray, intr: Intrinsics, mask: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Back-project valid depth pixels. Returns (Nx3 camera-frame points, Nx2 int pixel (u, v)).

    x = (u - cx) z / fx, y = (v - cy) z / fy, z = depth; pixels with depth <= 0 or outside `mask` are dropped.
    """
    valid = depth_m > 0
    if mask is not None:
        valid &= mask
    v, u = np.nonzero(valid)
    z = depth_m[v, u].astype(np.float64)
    pts = np.stack([(u - intr.cx) * z / intr.fx, (v - intr.cy) * z / intr.fy, z], axis=1)
    return pts, np.stack([u, v], axis=1)


def project(points_cam: np.ndarray, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Project Nx3 camera-frame points. Returns (Nx2 float pixel (u, v), N depth z); z <= 0 is behind."""
    z = points_cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = intr.fx * points_cam[:, 0] / z + intr.cx
        v = intr.fy * points_cam[:, 1] / z + intr.cy
    return np.stack([u, v], axis=1), z


def points_to_depth(points_cam: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """Z-buffer camera-frame points into an HxW float32 depth image (nearest point per pixel, 0 = empty)."""
    uv, z = project(points_cam, intr)
    ui, vi = np.round(uv[:, 0]).astype(np.int64), np.round(uv[:, 1]).astype(np.int64)
    ok = (z > 0) & (ui >= 0) & (ui < intr.width) & (vi >= 0) & (vi < intr.height)
    ui, vi, z = ui[ok], vi[ok], z[ok]
    flat = vi * intr.width + ui
    order = np.lexsort((z, flat))  # per pixel, nearest first
    flat, z = flat[order], z[order]
    first = np.ones(len(flat), bool)
    first[1:] = flat[1:] != flat[:-1]
    depth = np.zeros(intr.height * intr.width, np.float32)
    depth[flat[first]] = z[first]
    return depth.reshape(intr.height, intr.width)


def fuse_views(frames, masks=None, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """One world-frame cloud from several frames. Returns (Nx3 points, Nx3 uint8 colors).

    `masks`: optional list of HxW boolean masks, one per frame; `stride` subsamples pixels.
    """
    all_pts, all_cols = [], []
    for k, fr in enumerate(frames):
        depth, color = fr.depth, fr.color
        m = None if masks is None else masks[k]
        if stride > 1:
            sub = np.zeros_like(depth, dtype=bool)
            sub[::stride, ::stride] = True
            m = sub if m is None else (m & sub)
        pts, uv = depth_to_points(depth, fr.intrinsics, m)
        all_pts.append(apply(fr.cam_to_world, pts))
        all_cols.append(color[uv[:, 1], uv[:, 0]] if color is not None else np.zeros((len(pts), 3), np.uint8))
    if not all_pts:
        return np.zeros((0, 3)), np.zeros((0, 3), np.uint8)
    return np.concatenate(all_pts), np.concatenate(all_cols)
