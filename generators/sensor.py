"""A depth-sensor model and robot camera-pose error, switchable (pure numpy, seeded).

Depth: axial noise growing with distance, sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2 m (Nguyen, Izadi, Lovell,
"Modeling Kinect Sensor Noise", 3DIMPVT 2012); missing depth where the surface is seen at a grazing angle
(> 75 degrees from the viewing ray), along depth discontinuities (> 2 cm, each pixel dropped with p = 0.5),
as random speckle (0.5 %), and on objects whose material gives no depth (`no_depth`). Camera poses: the
recorded pose = true pose with a per-scene calibration error (rotation 0.3 degrees, translation 3 mm, standard
deviations) composed with a per-view jitter (0.1 degrees, 1 mm), as a robot arm's kinematic calibration errs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from shelftote.camera import Intrinsics


@dataclass(frozen=True)
class SensorConfig:
    depth_noise: bool = True
    missing_depth: bool = True
    no_depth_objects: bool = True
    lighting: bool = True
    pose_error: bool = True
    grazing_deg: float = 75.0
    edge_m: float = 0.02
    speckle: float = 0.005
    calib_rot_deg: float = 0.3
    calib_trans_m: float = 0.003
    view_rot_deg: float = 0.1
    view_trans_m: float = 0.001


def sigma_z(z: np.ndarray) -> np.ndarray:
    return 0.0012 + 0.0019 * (z - 0.4) ** 2


def surface_normals(points: np.ndarray) -> np.ndarray:
    """HxWx3 unit normals of an organised HxWx3 point image (central differences; zeros where undefined)."""
    dx = np.zeros_like(points)
    dy = np.zeros_like(points)
    dx[:, 1:-1] = points[:, 2:] - points[:, :-2]
    dy[1:-1] = points[2:] - points[:-2]
    n = np.cross(dx, dy)
    norm = np.linalg.norm(n, axis=2, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(norm > 0, n / norm, 0.0)


def _rays(intr: Intrinsics) -> np.ndarray:
    """HxWx3 unit viewing rays (camera frame, OpenCV axes)."""
    v, u = np.mgrid[0:intr.height, 0:intr.width].astype(np.float32)
    r = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=2)
    return r / np.linalg.norm(r, axis=2, keepdims=True)


_RAYS: dict = {}


def apply_depth_model(depth_m: np.ndarray, intr: Intrinsics, no_depth_mask: np.ndarray | None,
                      rng: np.random.Generator, cfg: SensorConfig, normals: np.ndarray | None = None) -> np.ndarray:
    """Clean HxW depth (meters, 0 = nothing) -> sensor depth. `normals`: HxWx3 camera-frame unit normals
    (OpenCV axes) where the renderer gives them; otherwise they are computed from the depth."""
    d = depth_m.astype(np.float32, copy=True)
    valid = d > 0
    if cfg.depth_noise:
        z = d[valid]
        d[valid] = z + rng.standard_normal(z.shape, dtype=np.float32) * sigma_z(z)
    if cfg.missing_depth:
        key = (intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy)
        if key not in _RAYS:
            _RAYS.clear()
            _RAYS[key] = _rays(intr)
        ray = _RAYS[key]
        if normals is None:
            pts = ray / ray[..., 2:3] * depth_m[..., None]
            normals = surface_normals(pts.astype(np.float64)).astype(np.float32)
        cos = np.abs(normals[..., 0] * ray[..., 0] + normals[..., 1] * ray[..., 1] + normals[..., 2] * ray[..., 2])
        # where a normal is undefined (all zeros), cos is 0: only pixels with depth count (the rest stay 0)
        drop = valid & (cos < np.float32(np.cos(np.deg2rad(cfg.grazing_deg))))
        gy, gx = np.gradient(depth_m)
        u = rng.random(d.shape, dtype=np.float32)
        drop |= ((np.abs(gx) + np.abs(gy)) > cfg.edge_m) & (u < 0.5)
        drop |= u > 1.0 - cfg.speckle
        d[drop] = 0.0
    if cfg.no_depth_objects and no_depth_mask is not None:
        d[no_depth_mask] = 0.0
    d[~valid] = 0.0
    np.maximum(d, 0.0, out=d)
    return d


def _perturb(rng, rot_deg, trans_m) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rng.normal(0, np.deg2rad(rot_deg), 3)).as_matrix()
    T[:3, 3] = rng.normal(0, trans_m, 3)
    return T


def recorded_poses(true_cam_to_world: list[np.ndarray], rng: np.random.Generator, cfg: SensorConfig) -> list[np.ndarray]:
    """The poses a robot would record for cameras truly at `true_cam_to_world`."""
    if not cfg.pose_error:
        return [T.copy() for T in true_cam_to_world]
    calib = _perturb(rng, cfg.calib_rot_deg, cfg.calib_trans_m)
    return [T @ calib @ _perturb(rng, cfg.view_rot_deg, cfg.view_trans_m) for T in true_cam_to_world]
