"""Visible surfaces from depth images, as the BOP toolkit estimates them (`bop_toolkit_lib/visibility.py`,
`misc.depth_im_to_dist_im_fast`): used by the VSD pose error (eval/pose.py) and by scene_gt_info (bop.gt_info).
Pure functions on HxW arrays; distances and depths in the same units (mm in BOP files)."""

from __future__ import annotations

import numpy as np


def depth_to_distance(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Distance from the camera centre of each pixel's point, from a depth image (bop_toolkit
    `misc.depth_im_to_dist_im_fast`: pixel (x, y) at integer coordinates, 0 stays 0)."""
    H, W = depth.shape
    xs = (np.arange(W, dtype=np.float64) - K[0, 2]) / np.float64(K[0, 0])
    ys = (np.arange(H, dtype=np.float64) - K[1, 2]) / np.float64(K[1, 1])
    d = depth.astype(np.float64)
    return np.sqrt((xs[None, :] * d) ** 2 + (ys[:, None] * d) ** 2 + d ** 2)


def visib_mask_gt(dist_test: np.ndarray, dist_gt: np.ndarray, delta: float) -> np.ndarray:
    """Visible surface of the model in the GT pose, mode "bop19" (bop_toolkit `visibility`): rendered and
    (not behind the test surface by more than delta, or no test depth there)."""
    diff = dist_gt.astype(np.float32) - dist_test.astype(np.float32)
    return ((diff <= delta) | (dist_test == 0)) & (dist_gt > 0)


def visib_mask_est(dist_test: np.ndarray, dist_est: np.ndarray, visib_gt: np.ndarray, delta: float) -> np.ndarray:
    """Visible surface of the model in the estimated pose (bop19): as for the GT, plus where it covers the GT's
    visible surface (Hodan et al. 2016, eq. 14)."""
    return visib_mask_gt(dist_test, dist_est, delta) | (visib_gt & (dist_est > 0))
