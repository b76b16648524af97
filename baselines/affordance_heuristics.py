"""The ARC 2017 system's hand-designed baselines (arc-robot-vision `*/baseline/predict.m`), Table 3.1 "baseline".

Suction: foreground by background subtraction, surface normals of the foreground point cloud (PCA over 50
nearest neighbours, turned towards the sensor), then affordance = 1 - (mean over the 3 normal components of their
local standard deviation in a 25x25 window) / its maximum; 0 where there is no foreground depth. Flat surfaces
score high.

Parallel-jaw: brute-force search for "hill-like" structures in the heightmap: at the centre of every 10x10-pixel
cell holding more than 75 pixels above the floor, for 8 orientations (22.5 degree steps) and jaw openings of 3-11 cm
(2 cm steps), two fingers (60 mm wide, 36 mm thick, 2 mm pixels) must sit in concavities: the cell's median height
more than 2 cm above the fingers' median and 90th percentile heights. The smallest valid opening wins; its
confidence is the fraction of heightmap points between the fingers above the fingers' median height.

Grasp convention (as the ARC labels): rotation r's map is the heightmap turned counter-clockwise by r x 22.5 degrees
(shelftote.heightmap.rotations), in which the grasp's closing direction is horizontal; a grasp whose closing
direction makes the visual angle a with the image's x axis (counter-clockwise) belongs to rotation
r = round(((-a) mod 180) / 22.5) and, a parallel-jaw grasp being symmetric under a half turn, to r + 8."""

from __future__ import annotations

import numpy as np

from shelftote.geometry import depth_to_points
from shelftote.heightmap import foreground_mask, rotate_point, rotation_of

from shelftote.constants import N_ROTATIONS as N_ROT, ROTATION_STEP_DEG


def suction_affordance(color, depth_m, bg_color, bg_depth_m, intrinsics, knn: int = 50, window: int = 25) -> np.ndarray:
    import open3d as o3d
    from scipy.ndimage import uniform_filter

    fg = foreground_mask(color, depth_m, bg_color, bg_depth_m) & (depth_m > 0)
    H, W = depth_m.shape
    out = np.zeros((H, W), np.float64)
    pts, uv = depth_to_points(depth_m, intrinsics, fg)
    if len(pts) < knn:
        return out
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn))
    n = np.asarray(pc.normals)
    flip = (n * pts).sum(axis=1) > 0  # point normals towards the sensor at the origin
    n[flip] *= -1
    nmap = np.zeros((H, W, 3))
    nmap[uv[:, 1], uv[:, 0]] = n
    # MATLAB stdfilt: sample standard deviation over the window, symmetric padding
    m1 = uniform_filter(nmap, size=(window, window, 1), mode="reflect")
    m2 = uniform_filter(nmap ** 2, size=(window, window, 1), mode="reflect")
    k = window * window
    std = np.sqrt(np.clip(m2 - m1 ** 2, 0, None) * k / (k - 1)).mean(axis=2)
    if std.max() > 0:
        out = 1.0 - std / std.max()
    out[~fg] = 0.0
    return out


def hill_grasps(height_m: np.ndarray, pixel_m: float = 0.002, finger_w_m: float = 0.06,
                finger_t_m: float = 0.036, cell: int = 10) -> list[tuple[float, float, float, float]]:
    """[(x, y, closing-direction visual angle in degrees, confidence)] in heightmap pixels."""
    H, W = height_m.shape
    fw, ft = int(round(finger_w_m / pixel_m)), int(round(finger_t_m / pixel_m))
    gx, gy = np.meshgrid(np.arange(fw) - fw / 2, np.arange(ft) + 1.0)
    out = []
    for cy in range(cell // 2, H - cell // 2, cell):
        for cx in range(cell // 2, W - cell // 2, cell):
            local = height_m[cy - cell // 2:cy + cell // 2, cx - cell // 2:cx + cell // 2]
            if (local > 0).sum() <= 0.75 * cell * cell:
                continue
            med = np.median(local)
            for theta in np.deg2rad(np.arange(N_ROT // 2) * ROTATION_STEP_DEG):
                c, s = np.cos(theta), np.sin(theta)
                R = np.array([[c, -s], [s, c]])
                for width_m in np.arange(0.03, 0.111, 0.02):
                    half = width_m / pixel_m / 2
                    top = np.stack([gx.ravel(), (gy + half).ravel()])
                    bot = np.stack([gx.ravel(), (-gy - half).ravel()])
                    fingers = np.round(R @ np.concatenate([top, bot], axis=1) + [[cx], [cy]]).astype(int)
                    if fingers.min() < 0 or fingers[0].max() >= W or fingers[1].max() >= H:
                        continue
                    fh = height_m[fingers[1], fingers[0]]
                    f_med = np.median(fh)
                    if med > f_med + 0.02 and med > np.percentile(fh, 90) + 0.02:
                        mx, my = np.meshgrid(np.arange(fw) - fw / 2, np.arange(int(width_m / pixel_m)) - width_m / pixel_m / 2)
                        mid = np.round(R @ np.stack([mx.ravel(), my.ravel()]) + [[cx], [cy]]).astype(int)
                        ok = (mid[0] >= 0) & (mid[0] < W) & (mid[1] >= 0) & (mid[1] < H)
                        conf = float((height_m[mid[1, ok], mid[0, ok]] > f_med).mean()) if ok.any() else 0.0
                        # closing direction = local y rotated by theta, in image axes (y down) -> visual angle
                        dx, dy = -s, c
                        out.append((float(cx), float(cy), float(np.degrees(np.arctan2(-dy, dx))), conf))
                        break  # the smallest valid opening only
    return out


def grasp_maps(height_m: np.ndarray, grasps, radius: int = 4) -> np.ndarray:
    """16 x H x W affordance maps from grasp proposals, each in its rotation's frame."""
    import cv2

    H, W = height_m.shape
    maps = np.zeros((N_ROT, H, W), np.float32)
    for x, y, angle, conf in grasps:
        r = rotation_of(angle, N_ROT)
        for rr in (r, r + N_ROT // 2):
            u, v = rotate_point(x, y, rr, (H, W), N_ROT)
            disk = np.zeros((H, W), np.uint8)
            cv2.circle(disk, (int(round(u)), int(round(v))), radius, 1, -1)
            np.maximum(maps[rr], disk * np.float32(conf), out=maps[rr])
    return maps


class SuctionBaseline:
    """ARC 2017 suction baseline: low variance of surface normals (Table 3.1 'baseline')."""

    task = "suction"
    name = "suction-baseline"

    def predict(self, sample):
        return suction_affordance(sample["color"], sample["depth_m"], sample["bg_color"], sample["bg_depth_m"],
                                  sample["intrinsics"])


class GraspBaseline:
    """ARC 2017 parallel-jaw baseline: hill-like structures with a width check (Table 3.1 'baseline')."""

    task = "grasp"
    name = "grasp-baseline"

    def predict(self, sample):
        h = sample["height_m"]
        return grasp_maps(h, hill_grasps(h))
