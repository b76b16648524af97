"""Camera viewpoints of the APC 2016 system and RealSense-like intrinsics (pure geometry).

Shelf: 15 views in a 3x5 grid, in the order of the real captures (serpentine rows): rows at 0.12 / 0.18 /
0.24 m above the bin floor pitched 0 / -10 / -20 degrees, columns yawed +-25 / +-12.5 / 0 degrees, each
0.33 m in front of the bin's opening and looking through its centre line (fitted to the sample scene's
camera poses). Tote: 18 views in a 3x6 grid 0.75 m above the tote floor, looking down and converging on the
tote's centre. Poses are camera-to-bin in the OpenCV convention (x right, y down, z forward)."""

from __future__ import annotations

import numpy as np

from shelftote.camera import Intrinsics

REALSENSE = Intrinsics(615.0, 615.0, 319.5, 239.5, 640, 480)

# The RealSense's own depth camera as the APC 2016 system recorded it (the sample scene's cam.info.txt, "Depth
# camera intrinsic matrix" and "Depth-to-color camera extrinsic matrix"): the APC depth PNGs are this camera's
# image re-projected into the color camera (sensor.register_depth). DEPTH_TO_COLOR maps depth-camera points
# (m, OpenCV axes) into the color camera's frame, so the depth camera sits at cam_to_world @ DEPTH_TO_COLOR.
REALSENSE_DEPTH = Intrinsics(477.584259, 477.584167, 314.188080, 245.884354, 640, 480)
DEPTH_TO_COLOR = np.array([
    [9.99997556e-01, 1.12038769e-03, -1.88242714e-03, 2.57000010e-02],
    [-1.10958668e-03, 9.99982953e-01, 5.72911976e-03, -7.33263500e-04],
    [1.88881392e-03, -5.72701730e-03, 9.99981821e-01, 4.27287677e-03],
    [0.0, 0.0, 0.0, 1.0]])


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """4x4 camera-to-frame pose (OpenCV axes) at `eye` looking at `target`."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def shelf_views(radius: float = 0.33) -> list[np.ndarray]:
    heights, pitches = (0.12, 0.18, 0.24), (0.0, -10.0, -20.0)
    yaws = (25.0, 12.5, 0.0, -12.5, -25.0)
    out = []
    for row, (h, pitch) in enumerate(zip(heights, pitches)):
        for yaw in (yaws if row % 2 == 0 else yaws[::-1]):
            a, p = np.deg2rad(yaw), np.deg2rad(pitch)
            fwd = np.array([np.cos(a) * np.cos(p), np.sin(a) * np.cos(p), np.sin(p)])
            eye = np.array([-radius * np.cos(a), -radius * np.sin(a), h])
            out.append(look_at(eye, eye + fwd))
    return out


def tote_views(height: float = 0.75) -> list[np.ndarray]:
    out = []
    xs, ys = (-0.10, 0.0, 0.10), np.linspace(-0.20, 0.20, 6)
    for row, x in enumerate(xs):
        for y in (ys if row % 2 == 0 else ys[::-1]):
            eye = np.array([x, y, height])
            out.append(look_at(eye, [0.4 * x, 0.4 * y, 0.0], up=(1.0, 0.0, 0.0)))
    return out
