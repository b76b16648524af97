"""How much a generated frame's depth and color look like a real APC 2016 frame (pure numpy; the comparison
itself is benchmarks/realism.py).

- missing fraction: pixels without depth, over all pixels;
- valid runs: lengths of the runs of consecutive pixels with depth along each row (the registered RealSense
  depth has a fine grid of holes, so its runs are short);
- depth-edge dropout: of the pixels in a band around depth discontinuities (the valid depths within a
  `window` x `window` neighbourhood spanning more than `jump_m`), the fraction without depth;
- bin-region color distance: the earth mover's (1-D Wasserstein) distance between two frames' pixel values in
  the bin's opening, per RGB channel, in 8-bit levels, averaged over the channels.
"""

from __future__ import annotations

import numpy as np

from shelftote.camera import Intrinsics

from .sensor import LUMA


def missing_fraction(depth: np.ndarray) -> float:
    return float(np.mean(~(np.asarray(depth) > 0)))


def valid_runs(depth: np.ndarray) -> np.ndarray:
    """Lengths of the runs of valid depth along every row, all rows together."""
    v = (np.asarray(depth) > 0).astype(np.int8)
    pad = np.zeros((v.shape[0], 1), np.int8)
    dv = np.diff(np.hstack([pad, v, pad]), axis=1)
    starts, ends = np.nonzero(dv == 1), np.nonzero(dv == -1)
    # both come row by row, left to right, so the k-th start pairs with the k-th end
    return ends[1] - starts[1]


def edge_dropout(depth: np.ndarray, jump_m: float = 0.02, window: int = 7) -> float:
    """Missing fraction in the band around depth edges (see the module docstring); nan without edges."""
    import cv2

    d = np.asarray(depth, dtype=np.float32)
    valid = d > 0
    kernel = np.ones((window, window), np.uint8)
    hi = cv2.dilate(np.where(valid, d, 0).astype(np.float32), kernel)
    lo = -cv2.dilate(np.where(valid, -d, -np.float32(1e6)).astype(np.float32), kernel)
    band = (hi - lo > jump_m) & (hi > 0)
    if not band.any():
        return float("nan")
    return float(np.mean(~valid[band]))


def bin_opening_mask(intr: Intrinsics, cam_to_bin: np.ndarray, width_m: float, height_m: float) -> np.ndarray:
    """HxW mask of a shelf bin's front opening (bin frame: x into the bin, y across, z up, origin at the
    opening's bottom centre) as the camera at `cam_to_bin` (OpenCV axes) sees it."""
    import cv2

    w, h = width_m / 2, height_m
    corners = np.array([[0, -w, 0, 1], [0, w, 0, 1], [0, w, h, 1], [0, -w, h, 1]], np.float64)
    c = (np.linalg.inv(cam_to_bin) @ corners.T)[:3]
    uv = (intr.K @ c)[:2] / c[2]
    mask = np.zeros((intr.height, intr.width), np.uint8)
    cv2.fillPoly(mask, [np.round(uv.T).astype(np.int32)], 1)
    return mask.astype(bool)


def color_distance(a: np.ndarray, mask_a: np.ndarray, b: np.ndarray, mask_b: np.ndarray) -> float:
    """Mean over RGB of the earth mover's distance between the masked pixel values of two HxWx3 uint8
    images, in levels (the distance between two 256-bin histograms, computed from their cumulative sums)."""
    out = []
    for ch in range(3):
        ha = np.bincount(a[..., ch][mask_a].ravel(), minlength=256).astype(np.float64)
        hb = np.bincount(b[..., ch][mask_b].ravel(), minlength=256).astype(np.float64)
        out.append(float(np.abs(np.cumsum(ha / ha.sum()) - np.cumsum(hb / hb.sum())).sum()))
    return float(np.mean(out))


def luminance(color: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Mean Rec. 601 luminance (0-255) of an HxWx3 uint8 RGB image, or of its `mask`ed pixels."""
    px = color.reshape(-1, 3) if mask is None else color[mask]
    return float(px.astype(np.float64).mean(axis=0) @ LUMA) if len(px) else float("nan")


def summary(depths: list[np.ndarray]) -> dict:
    """Per-frame-set statistics: missing fraction (mean, min, max), median valid run, run quartiles,
    depth-edge dropout (mean over frames with edges)."""
    miss = [missing_fraction(d) for d in depths]
    runs = np.concatenate([valid_runs(d) for d in depths]) if depths else np.zeros(0)
    edges = [e for e in (edge_dropout(d) for d in depths) if np.isfinite(e)]
    return {"frames": len(depths), "missing": float(np.mean(miss)), "missing_min": float(np.min(miss)),
            "missing_max": float(np.max(miss)), "run_median": float(np.median(runs)) if runs.size else 0.0,
            "run_q1": float(np.quantile(runs, 0.25)) if runs.size else 0.0,
            "run_q3": float(np.quantile(runs, 0.75)) if runs.size else 0.0,
            "edge_dropout": float(np.mean(edges)) if edges else float("nan")}
