"""Grasp-planning utilities of the ARC 2017 system (pure functions over affordance maps).

- `best_action`: primitive-scaled argmax: each primitive's affordances are multiplied by its scale (a prior
  preference, e.g. suction first), and the highest scaled value over all primitives, pixels and rotations wins.
- `suppress_near`: affordances of points within `radius_m` (2 cm) of failed attempts are set to 0, so that
  the robot does not retry where it just failed.
- `proposals`: up to k proposals in decreasing affordance, each at least `min_dist_m` (3 cm) from those kept,
  for fast retries without re-planning.

Locations are given per pixel as 3D points (HxWx3, meters): camera or world points for suction maps; for
heightmaps, `heightmap_points` gives (x, y, height) of each pixel."""

from __future__ import annotations

import numpy as np


def heightmap_points(height_m: np.ndarray, pixel_m: float = 0.002) -> np.ndarray:
    """HxWx3 (x = column, y = row, z = height), meters, for a heightmap (or a stack of rotated ones)."""
    H, W = height_m.shape[-2:]
    cols, rows = np.meshgrid(np.arange(W) * pixel_m, np.arange(H) * pixel_m)
    return np.stack(np.broadcast_arrays(cols, rows, height_m), axis=-1)


def best_action(maps: dict[str, np.ndarray], scales: dict[str, float] | None = None) -> tuple[str, tuple, float]:
    """(primitive, index into its map, scaled value). `maps`: name -> HxW or RxHxW affordances."""
    best = (None, None, -np.inf)
    for name in sorted(maps):
        m = np.asarray(maps[name], dtype=np.float64) * (scales or {}).get(name, 1.0)
        i = np.unravel_index(int(np.argmax(m)), m.shape)
        if m[i] > best[2]:
            best = (name, tuple(int(x) for x in i), float(m[i]))
    if best[0] is None:
        raise ValueError("no affordance maps")
    return best


def suppress_near(affordance: np.ndarray, points_m: np.ndarray, failures_m, radius_m: float = 0.02) -> np.ndarray:
    """A copy of `affordance` (HxW, or RxHxW with one HxWx3 `points_m` for all) with 0 within `radius_m` of
    any failed attempt (3D points)."""
    out = np.array(affordance, dtype=np.float64, copy=True)
    f = np.asarray(failures_m, dtype=np.float64).reshape(-1, 3)
    if not len(f):
        return out
    from scipy.spatial import cKDTree

    d, _ = cKDTree(f).query(points_m.reshape(-1, 3), k=1)
    near = (d <= radius_m).reshape(points_m.shape[:-1])
    out[..., near] = 0.0
    return out


def proposals(affordance: np.ndarray, points_m: np.ndarray, k: int = 5, min_dist_m: float = 0.03,
              valid: np.ndarray | None = None) -> list[tuple[tuple, float]]:
    """Up to `k` (index, value) in decreasing value, each >= `min_dist_m` in 3D from the ones before.
    `affordance`: HxW or RxHxW (then one HxWx3 `points_m` serves every rotation)."""
    a = np.asarray(affordance, dtype=np.float64)
    pts = points_m.reshape(-1, 3)
    order = np.argsort(-a, axis=None, kind="stable")
    keep, kept_pts = [], []
    hw = int(np.prod(points_m.shape[:-1]))
    for flat in order:
        if len(keep) == k:
            break
        v = a.flat[flat]
        if not np.isfinite(v) or v <= 0:
            break
        p = pts[flat % hw]
        if valid is not None and not valid.reshape(-1)[flat % hw]:
            continue
        if kept_pts and np.min(np.linalg.norm(np.asarray(kept_pts) - p, axis=1)) < min_dist_m:
            continue
        keep.append((tuple(int(x) for x in np.unravel_index(int(flat), a.shape)), float(v)))
        kept_pts.append(p)
    return keep
