"""A depth-sensor model and robot camera-pose error, switchable (pure numpy, seeded).

Registered depth (`registered`, the default): as the APC 2016 system's RealSense made its depth images, the
depth is rendered from the sensor's own depth camera (`cameras.REALSENSE_DEPTH`, at `cameras.DEPTH_TO_COLOR`
from the color camera), the noise and dropout below are applied there, and the result is re-projected into the
color camera (`register_depth`: each depth pixel to its nearest color pixel, the nearest surface winning, no
hole filling). The coarser depth camera leaves a fine grid of color pixels no depth point lands on, and the
2.6 cm baseline between the cameras leaves occlusion shadows beside near objects, as in the real frames. The
sensor sees only to `max_range_m` (with `missing_depth`). Off, depth is the color camera's own (the earlier model).

Surfaces drop out by material (`register_depth`'s callers pass the masks): `no_depth` products and black foam
return nothing; specular metal (the shelf's floor and lips) returns the projector's light only when seen
within `metal_deg` of its normal.

Depth: axial noise growing with distance, sigma(z) = 0.0012 + 0.0019 (z - 0.4)^2 m (Nguyen, Izadi, Lovell,
"Modeling Kinect Sensor Noise", 3DIMPVT 2012); missing depth where the surface is seen at a grazing angle
(> 75 degrees from the viewing ray), along depth discontinuities (> 2 cm, each pixel dropped with p = 0.5),
as random speckle (0.5 %), and on objects whose material gives no depth (`no_depth`). Camera poses: the
recorded pose = true pose with a per-scene calibration error (rotation 0.3 degrees, translation 3 mm, standard
deviations) composed with a per-view jitter (0.1 degrees, 1 mm), as a robot arm's kinematic calibration errs.

Color exposure (`auto_exposure`, Shelf&Tote scenes): the color camera's exposure is set once per scene, as a
gain on linear (sRGB-decoded) radiance, so that the mean Rec. 601 luminance of all its views meets the scene's
target: `exposure_target` (the mean luminance of the APC 2016 sample scene's 15 real color frames; `python
benchmarks/realism.py` prints the real and generated values) times exp(N(0, `exposure_spread`)), one draw per
scene. Saturated pixels clip at 255 as a camera's do. The lights stay random (direction, ambient share), so the
shading varies while the exposure stays around the real frames'. Off: the renderer's output as lit."""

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
    registered: bool = True
    max_range_m: float = 1.5
    metal_deg: float = 10.0
    auto_exposure: bool = True
    exposure_target: float = 99.1  # mean luminance (0-255) of the sample scene's real frames, see the module doc
    exposure_spread: float = 0.1


LUMA = np.array([0.299, 0.587, 0.114])  # Rec. 601


def _srgb_to_linear(v: np.ndarray) -> np.ndarray:
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _linear_to_srgb(v: np.ndarray) -> np.ndarray:
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(np.maximum(v, 0.0031308), 1 / 2.4) - 0.055)


def exposure_lut(gain: float) -> np.ndarray:
    """256-entry uint8 table: an 8-bit sRGB value exposed by `gain` (linear radiance times gain, clipped)."""
    lin = _srgb_to_linear(np.arange(256) / 255.0)
    return np.round(np.clip(_linear_to_srgb(np.minimum(lin * gain, 1.0)), 0, 1) * 255).astype(np.uint8)


def exposure_gain(colors: list[np.ndarray], target: float, lo: float = 1 / 16, hi: float = 16.0) -> float:
    """The gain that brings the mean Rec. 601 luminance of `colors` (HxWx3 uint8 RGB images) after
    `exposure_lut` to `target` (bisection in log gain on the images' per-channel histograms, so exact for the
    table's rounding; clamped to [lo, hi])."""
    hist = np.zeros((3, 256))
    for c in colors:
        for k in range(3):
            hist[k] += np.bincount(c[..., k].ravel(), minlength=256)
    hist /= hist[0].sum()

    def luma(g):
        lut = exposure_lut(g).astype(np.float64)
        return float(LUMA @ (hist @ lut))

    a, b = np.log(lo), np.log(hi)
    for _ in range(40):
        m = (a + b) / 2
        if luma(np.exp(m)) < target:
            a = m
        else:
            b = m
    return float(np.exp((a + b) / 2))


def expose(color: np.ndarray, gain: float) -> np.ndarray:
    import cv2

    return cv2.LUT(color, exposure_lut(gain))


def sigma_z(z: np.ndarray) -> np.ndarray:
    return 0.0012 + 0.0019 * (z - 0.4) ** 2


def points_view_cosine(points: np.ndarray) -> np.ndarray:
    """HxW |cos| of the angle between each pixel's surface normal (central differences of the organised HxWx3
    camera-frame point image, any axes with the camera at the origin) and its viewing ray (the point itself);
    0 at the border and where the normal or the point is undefined. float32 passes, component by component."""
    p = np.asarray(points)
    h, w = p.shape[:2]
    X, Y, Z = (np.ascontiguousarray(p[..., k], dtype=np.float32) for k in range(3))
    ax, ay, az = (P[1:-1, 2:] - P[1:-1, :-2] for P in (X, Y, Z))  # d/dx
    bx, by, bz = (P[2:, 1:-1] - P[:-2, 1:-1] for P in (X, Y, Z))  # d/dy
    cx, cy, cz = X[1:-1, 1:-1], Y[1:-1, 1:-1], Z[1:-1, 1:-1]
    nx = ay * bz
    nx -= az * by
    ny = az * bx
    ny -= ax * bz
    nz = ax * by
    nz -= ay * bx
    dot = np.abs(nx * cx + ny * cy + nz * cz)
    norm = np.sqrt((nx * nx + ny * ny + nz * nz) * (cx * cx + cy * cy + cz * cz))
    out = np.zeros((h, w), np.float32)
    with np.errstate(invalid="ignore", divide="ignore"):
        out[1:-1, 1:-1] = np.where(norm > 0, dot / norm, np.float32(0))
    return out


def _rays(intr: Intrinsics) -> np.ndarray:
    """HxWx3 unit viewing rays (camera frame, OpenCV axes)."""
    v, u = np.mgrid[0:intr.height, 0:intr.width].astype(np.float32)
    r = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=2)
    return r / np.linalg.norm(r, axis=2, keepdims=True)


_RAYS: dict = {}


def _signed_rays(intr: Intrinsics, channels: int, opengl: bool) -> np.ndarray:
    """HxWxC viewing rays in the normals' axes (OpenGL: y and z flipped), zero past the third channel."""
    key = (intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy, channels, opengl)
    if key not in _RAYS:
        r = np.zeros((intr.height, intr.width, channels), np.float32)
        r[..., :3] = _rays(intr) * (np.array([1, -1, -1], np.float32) if opengl else 1)
        if len(_RAYS) > 8:
            _RAYS.clear()
        _RAYS[key] = r
    return _RAYS[key]


def view_cosine(normals: np.ndarray, intr: Intrinsics, opengl: bool = False) -> np.ndarray:
    """HxW |cos| of the angle between each pixel's surface normal and its viewing ray (0 where the normal is
    zero). `normals`: HxWx3 or HxWx4 (the 4th channel is ignored), camera frame, OpenCV axes or, with
    `opengl`, the renderer's OpenGL axes (y up, z backwards) as SAPIEN's Normal picture gives them."""
    # einsum's own loop: a BLAS product here would start threads that fight the renderer's for the cores
    return np.abs(np.einsum("ijk,ijk->ij", normals, _signed_rays(intr, normals.shape[2], opengl), dtype=np.float32))


def standard_normal(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """float32 standard normal samples by the Box-Muller transform of `rng`'s uniforms: a third of the time
    of Generator.standard_normal here; tails are cut at 5.8 sigma (float32 uniforms)."""
    n = int(np.prod(shape))
    u = rng.random((2, (n + 1) // 2), dtype=np.float32)
    r = np.sqrt(np.float32(-2) * np.log1p(-u[0]))
    a = np.float32(2 * np.pi) * u[1]
    out = np.empty(2 * r.size, np.float32)
    np.multiply(r, np.cos(a), out=out[:r.size])
    np.multiply(r, np.sin(a), out=out[r.size:])
    return out[:n].reshape(shape)


def apply_depth_model(depth_m: np.ndarray, intr: Intrinsics, no_depth_mask: np.ndarray | None,
                      rng: np.random.Generator, cfg: SensorConfig, view_cos: np.ndarray | None = None,
                      metal_mask: np.ndarray | None = None) -> np.ndarray:
    """Clean HxW depth (meters, 0 = nothing) -> sensor depth. `view_cos`: HxW `view_cosine` of the renderer's
    normals where it gives them; otherwise it is computed from normals estimated on the depth. `metal_mask`:
    HxW pixels of specular metal, kept only within `cfg.metal_deg` of their normal (with `missing_depth`).
    Whole-image float32 passes: one normal and one uniform draw per pixel, no gathers."""
    import cv2

    clean = np.asarray(depth_m, dtype=np.float32)
    if cfg.depth_noise:
        d = sigma_z(clean)
        d *= standard_normal(rng, d.shape)
        d += clean
    else:
        d = clean.copy()
    keep = clean > 0
    if cfg.missing_depth:
        if view_cos is None:
            ray = _signed_rays(intr, 3, False)  # the cached viewing rays
            pts = ray / ray[..., 2:3] * clean[..., None]
            view_cos = points_view_cosine(pts)
        # where a normal is undefined (all zeros), cos is 0: only pixels with depth count (the rest stay 0)
        keep &= view_cos >= np.float32(np.cos(np.deg2rad(cfg.grazing_deg)))
        # depth discontinuities: |d/dx| + |d/dy| by central differences, the border replicated
        g = np.abs(cv2.Sobel(clean, cv2.CV_32F, 1, 0, ksize=1, scale=0.5, borderType=cv2.BORDER_REPLICATE))
        g += np.abs(cv2.Sobel(clean, cv2.CV_32F, 0, 1, ksize=1, scale=0.5, borderType=cv2.BORDER_REPLICATE))
        u = rng.random(d.shape, dtype=np.float32)
        edge = g > cfg.edge_m
        edge &= u < 0.5
        keep &= ~edge
        keep &= u <= 1.0 - cfg.speckle
        keep &= clean <= np.float32(cfg.max_range_m)
        if metal_mask is not None:
            keep &= ~metal_mask | (view_cos >= np.float32(np.cos(np.deg2rad(cfg.metal_deg))))
    if cfg.no_depth_objects and no_depth_mask is not None:
        keep &= ~no_depth_mask
    d *= keep
    np.maximum(d, 0.0, out=d)
    return d


def register_depth(depth_d: np.ndarray, intr_d: Intrinsics, depth_to_color: np.ndarray,
                   intr_c: Intrinsics) -> np.ndarray:
    """The depth camera's HxW depth (m, 0 = none) as the color camera sees it (`intr_c`'s size): every valid
    depth pixel back-projected, moved into the color frame by `depth_to_color` (4x4, depth-camera points to
    color-camera points), projected to its nearest color pixel; where several land on one pixel the nearest
    wins; pixels no point lands on stay 0 (no hole filling)."""
    flat = np.flatnonzero(depth_d > 0)
    v, u = np.divmod(flat, depth_d.shape[1])
    z = depth_d.ravel()[flat].astype(np.float32)
    x = (u.astype(np.float32) - np.float32(intr_d.cx)) * (z / np.float32(intr_d.fx))
    y = (v.astype(np.float32) - np.float32(intr_d.cy)) * (z / np.float32(intr_d.fy))
    # component by component in float32 (sub-micrometre here): a BLAS product would start threads that
    # fight the renderer's for the cores
    T = np.asarray(depth_to_color, dtype=np.float32)
    qx, qy, qz = (T[i, 0] * x + T[i, 1] * y + T[i, 2] * z + T[i, 3] for i in range(3))
    front = qz > np.float32(1e-6)
    qx, qy, qz = qx[front], qy[front], qz[front]
    uc = np.rint(np.float32(intr_c.fx) * qx / qz + np.float32(intr_c.cx)).astype(np.int64)
    vc = np.rint(np.float32(intr_c.fy) * qy / qz + np.float32(intr_c.cy)).astype(np.int64)
    inside = (uc >= 0) & (uc < intr_c.width) & (vc >= 0) & (vc < intr_c.height)
    out = np.full(intr_c.height * intr_c.width, np.inf, np.float32)
    np.minimum.at(out, vc[inside] * intr_c.width + uc[inside], qz[inside])
    out[np.isinf(out)] = 0.0
    return out.reshape(intr_c.height, intr_c.width)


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
