"""HHA depth encoding (Gupta et al., ECCV 2014) as the APC 2016 system computed it: its depth input to the
segmentation networks. apc-vision-toolbox `rgbd-utils/matlab/getHHA.m`, `fillHoles.m` and Gupta's
`computeNormalsSquareSupport.m`, here vectorised; MATLAB's conventions kept (1-based pixel coordinates in the
back-projection, `filter2` with zero padding, uint8 conversion rounding half away from zero and saturating,
NaN -> 0).

Channels (uint8):
1. disparity: (1/z - 1/z_ceil) / (1/z_floor - 1/z_ceil), clipped to [0, 1], x 255, with z_floor, z_ceil =
   0.3, 0.8 m (shelf) or 0.2, 0.6 m (tote); 0 where the depth is missing;
2. height in the bin's frame: (z_bin + 0.05) / 0.25, clipped to [0, 1], x 255 (the floor 5 cm below the bin,
   the ceiling 20 cm above), 0 where missing;
3. angle with gravity: the angle in degrees between the surface normal (a plane fitted to the 7x7 window of
   points, `computeNormalsSquareSupport(depth, depth == 0, 3, ...)`, pointing away from the camera) and the
   world's -z seen in the camera, + 38: a floor seen from above 38, a wall 128; 38 where the depth is missing
   (the original zeroes the angle there before adding 38), 0 where no plane fits (NaN, which uint8 makes 0).
The runtime pipeline (`runEval.m`) reads the depth in double, fills 1-pixel holes (`fill_holes`), then encodes
(`frame_hha`).
"""

from __future__ import annotations

import numpy as np

from .camera import Intrinsics

DISPARITY_RANGE_M = {"shelf": (0.3, 0.8), "tote": (0.2, 0.6)}
HEIGHT_RANGE_M = (-0.05, 0.20)
WINDOW_RADIUS = 3


def _uint8(x: np.ndarray) -> np.ndarray:
    """MATLAB's uint8(x): round half away from zero, saturate, NaN -> 0."""
    x = np.nan_to_num(np.asarray(x, dtype=np.float64), nan=0.0, posinf=255.0, neginf=0.0)
    return np.clip(np.floor(np.abs(x) + 0.5) * np.sign(x), 0, 255).astype(np.uint8)


def fill_holes(depth_m: np.ndarray) -> np.ndarray:
    """`fillHoles.m`, in double as the original: an interior pixel without depth takes the mean of its first pair
    of opposite neighbours that both have depth, tried in the original's order (horizontal, vertical, upper left
    to lower right, lower left to upper right; each later search runs only on the pixels still empty, so a hole
    is never an average over pairs); then an edge pixel takes the mean of its two neighbours along the edge.
    The neighbours are the input's, never pixels filled in the same call: one pass, holes wider than a pixel
    stay. Returns float64 meters."""
    src = np.asarray(depth_m, dtype=np.float64)
    d = src.copy()
    roi = d[1:-1, 1:-1]  # a view: filled in place
    pairs = [(src[1:-1, :-2], src[1:-1, 2:]), (src[:-2, 1:-1], src[2:, 1:-1]), (src[:-2, :-2], src[2:, 2:]),
             (src[2:, :-2], src[:-2, 2:])]
    for a, b in pairs:
        m = (roi == 0) & (a > 0) & (b > 0)
        roi[m] = (a[m] + b[m]) / 2
    for col in (0, -1):  # vertical averaging on the left and right edges
        e, up, lo = d[1:-1, col], src[:-2, col], src[2:, col]
        m = (e == 0) & (up > 0) & (lo > 0)
        e[m] = (up[m] + lo[m]) / 2
    for row in (0, -1):  # horizontal averaging on the top and bottom edges
        e, le, ri = d[row, 1:-1], src[row, :-2], src[row, 2:]
        m = (e == 0) & (le > 0) & (ri > 0)
        e[m] = (le[m] + ri[m]) / 2
    return d


def frame_hha(frame, bin_to_world: np.ndarray, environment: str) -> np.ndarray:
    """The HHA image of one view as `runEval.m` made it: the depth as the source stores it read in double
    (`double(depth) / 10000`; a frame without stored deci-millimetres uses its float depth), `fillHoles.m`, then
    `getHHA.m`."""
    raw = frame.depth_deci_mm
    depth = raw.astype(np.float64) / 10000.0 if raw is not None else frame.depth
    return hha(fill_holes(depth), frame.intrinsics, frame.cam_to_world, bin_to_world, environment)


def _box_sum(x: np.ndarray, r: int) -> np.ndarray:
    """filter2(ones(2r+1), x): the sum over the (2r+1)^2 window, zero outside the image."""
    import cv2

    return cv2.boxFilter(x, -1, (2 * r + 1, 2 * r + 1), normalize=False, borderType=cv2.BORDER_CONSTANT)


def surface_normals(depth_m: np.ndarray, intr: Intrinsics, radius: int = WINDOW_RADIUS) -> np.ndarray:
    """HxWx3 unit normals (camera frame) as `computeNormalsSquareSupport(depth, depth == 0, radius, 1, K, 1)`:
    least squares over each window of the plane through the points; NaN where no plane is determined.
    Oriented as the original's sign rules leave them: n_z >= 0, then n . p >= 0, i.e. pointing away from the
    camera, into the surface (so a floor seen from above has the direction of gravity, angle 0)."""
    z = np.asarray(depth_m, dtype=np.float64) * 100.0  # centimetres, as the original
    H, W = z.shape
    u, v = np.meshgrid(np.arange(1, W + 1, dtype=np.float64), np.arange(1, H + 1, dtype=np.float64))
    xf = (u - intr.cx) * z / intr.fx
    yf = (v - intr.cy) * z / intr.fy
    missing = z == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        Z = np.where(missing, np.nan, z)
        X, Y = np.where(missing, np.nan, xf), np.where(missing, np.nan, yf)
        xz, yz, one = X / Z, Y / Z, np.where(missing, np.nan, 1.0)
        raw = [xz * xz, xz * yz, xz, yz * yz, yz, one, X / (Z * Z), Y / (Z * Z), 1.0 / Z]
    s = [_box_sum(np.nan_to_num(f, nan=0.0), radius) for f in raw]
    a = s[:6]
    A = a[3] * a[5] - a[4] * a[4]
    D = -(a[1] * a[5] - a[2] * a[4])
    G = a[1] * a[4] - a[2] * a[3]
    E = a[0] * a[5] - a[2] * a[2]
    Hh = -(a[0] * a[4] - a[1] * a[2])
    K = a[0] * a[3] - a[1] * a[1]
    b1, b2, b3 = s[6], s[7], s[8]
    n = np.stack([A * b1 + D * b2 + G * b3, D * b1 + E * b2 + Hh * b3, G * b1 + Hh * b2 + K * b3], axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    sn = np.sign(n[..., 2])
    sn[sn == 0] = 1  # NaN stays NaN, as MATLAB's sign
    n = n * sn[..., None]
    s2 = np.sign((n * np.stack([xf, yf, z], axis=-1)).sum(axis=-1))
    s2[np.isnan(s2) | (s2 == 0)] = 1
    return n * s2[..., None]


def hha(depth_m: np.ndarray, intr: Intrinsics, cam_to_world: np.ndarray, bin_to_world: np.ndarray,
        environment: str) -> np.ndarray:
    """HxWx3 uint8 HHA image of one view (`getHHA.m`); depth in meters, 0 = missing."""
    depth = np.asarray(depth_m, dtype=np.float64)
    floor, ceil = DISPARITY_RANGE_M["shelf" if environment == "shelf" else "tote"]
    with np.errstate(divide="ignore", invalid="ignore"):
        disp = (1.0 / depth - 1.0 / ceil) / (1.0 / floor - 1.0 / ceil)
    disp[np.isinf(disp)] = 0
    disparity = _uint8(np.clip(disp, 0, 1) * 255)
    H, W = depth.shape
    u, v = np.meshgrid(np.arange(1, W + 1, dtype=np.float64), np.arange(1, H + 1, dtype=np.float64))
    pts = np.stack([(u - intr.cx) * depth / intr.fx, (v - intr.cy) * depth / intr.fy, depth], axis=-1)
    cam_to_bin = np.linalg.inv(np.asarray(bin_to_world, dtype=np.float64)) @ np.asarray(cam_to_world, np.float64)
    z_bin = pts @ cam_to_bin[2, :3] + cam_to_bin[2, 3]
    lo, hi = HEIGHT_RANGE_M
    height = _uint8(np.clip((z_bin - lo) / (hi - lo), 0, 1) * 255)
    height[depth == 0] = 0
    n = surface_normals(depth, intr)
    down = np.linalg.inv(np.asarray(cam_to_world, dtype=np.float64))[:3, :3] @ np.array([0.0, 0.0, -1.0])
    down /= np.linalg.norm(down)
    with np.errstate(invalid="ignore"):
        angle = np.rad2deg(np.arccos(np.clip(n @ down, -1, 1)))
    angle[depth == 0] = 0
    return np.stack([disparity, height, _uint8(angle + 128 - 90)], axis=-1)
