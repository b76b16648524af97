"""SAPIEN cameras for the generators: the renderer's picture formats, OpenCV-convention camera poses, and the
pictures a camera takes turned into color, clean depth, actor segmentation and normals.

Picture formats. SAPIEN's default camera pipeline stores every render target as 32-bit floats or integers per
channel (16 bytes a pixel). On Mesa's lavapipe the renderer is memory-bound, so the generators narrow the
targets that do not need the range: 8-bit color and material targets, 16-bit float lighting, one float
channel of linear depth, 16-bit actor ids (normals stay 32-bit: converting half floats on the CPU costs more
than it saves); benchmarks/generator_throughput.py times the bare render loop with both sets of formats. The
pictures the labels are made from keep their meaning: color is the
8-bit value of the float target within 3 levels (mean difference 0.1 level, from the half-float lighting),
depth the same float32 camera-frame z. A camera
takes the formats set when its first picture is taken, so `configure()` must run before that (`add_camera`
and `warm.keep_warm` call it)."""

from __future__ import annotations

import numpy as np

# cv camera axes -> SAPIEN camera entity axes (entity x forward, y left, z up)
CV_TO_ENTITY = np.array([[0, -1, 0, 0], [0, 0, -1, 0], [1, 0, 0, 0], [0, 0, 0, 1]], dtype=np.float64)

PICTURE_FORMATS = {
    "Color": "r8g8b8a8unorm", "Albedo": "r8g8b8a8unorm", "Specular": "r8g8b8a8unorm",
    "Emission": "r8g8b8a8unorm", "Custom": "r8g8b8a8unorm",
    "SegmentationView0": "r8g8b8a8unorm", "SegmentationView1": "r8g8b8a8unorm",
    "Lighting": "r16g16b16a16sfloat",
    "DepthLinear": "r32sfloat", "Segmentation": "r16g16b16a16uint",
}
FETCHED = ("Color", "DepthLinear", "Segmentation", "Normal")
_CONFIGURED = False


def configure() -> None:
    """Set the generators' picture formats for cameras created from now on (once per process)."""
    global _CONFIGURED
    if _CONFIGURED:
        return
    import sapien

    for name, fmt in PICTURE_FORMATS.items():
        sapien.render.set_picture_format(name, fmt)
    _CONFIGURED = True


def sapien_pose(T):
    import sapien

    return sapien.Pose(np.asarray(T, dtype=np.float64))


def add_camera(scene, name: str, intr, near: float = 0.02, far: float = 5.0, shader: str = "default"):
    """A SAPIEN camera with these pinhole intrinsics (OpenCV convention). `shader`: SAPIEN's shader pack for
    it ("trivial": positions and actor ids only, for a depth-only camera; see fetch_depth_picture)."""
    import sapien

    configure()
    if shader != "default":
        sapien.render.set_camera_shader_dir(shader)
    try:
        cam = scene.add_camera(name, intr.width, intr.height, 1.0, near, far)
    finally:
        if shader != "default":
            sapien.render.set_camera_shader_dir("default")
    cam.set_focal_lengths(intr.fx, intr.fy)
    cam.set_principal_point(intr.cx + 0.5, intr.cy + 0.5)  # SAPIEN's pixel centres sit at +0.5
    return cam


def set_view(cam, cam_to_world: np.ndarray) -> None:
    """Place `cam` at this OpenCV-convention camera-to-world pose."""
    cam.set_entity_pose(sapien_pose(np.asarray(cam_to_world) @ CV_TO_ENTITY))


def fetch_pictures(cam, names: tuple[str, ...] = FETCHED) -> dict:
    """The renderer's pictures `names` of the camera's last take_picture (waits for them)."""
    return {k: cam.get_picture(k) for k in names}


def fetch_depth_picture(cam) -> dict:
    """A "trivial"-shader camera's last picture: depth (HxW float32 m, camera-frame z, 0 where nothing was
    hit), points (HxWx3 float32, OpenGL camera axes) and seg (actor per_scene_id per pixel)."""
    pos = cam.get_picture("Position")
    return {"depth": np.subtract(np.float32(0), pos[..., 2]), "points": pos[..., :3],
            "seg": cam.get_picture("Segmentation")[..., 1]}


_FLIP = np.array([[1, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 0]], np.float32)  # OpenGL camera axes -> OpenCV


def convert_pictures(raw: dict, normals: bool = False) -> dict:
    """color (HxWx3 uint8 RGB), depth (clean, float32 m, 0 = nothing), seg (actor per_scene_id per pixel)
    and, if asked for, normals (HxWx3 float32, camera frame, OpenCV axes; the sensor model takes
    `sensor.view_cosine(raw["Normal"], intr, opengl=True)` straight from the picture instead)."""
    import cv2

    out = {"color": cv2.cvtColor(raw["Color"], cv2.COLOR_RGBA2RGB),
           # linear depth is the camera-frame z (negative there, OpenGL axes), 0 where nothing was hit
           "depth": np.subtract(np.float32(0), raw["DepthLinear"]),
           "seg": raw["Segmentation"][..., 1]}
    if normals:
        out["normals"] = cv2.transform(raw["Normal"], _FLIP)
    return out


def instance_map(seg: np.ndarray, per_scene_ids: list[int]) -> np.ndarray:
    """Per pixel, the index into `per_scene_ids` of the actor seen there, -1 for anything else."""
    lut = np.full(max(per_scene_ids, default=0) + 2, -1, np.int16)
    lut[np.asarray(per_scene_ids, dtype=np.int64)] = np.arange(len(per_scene_ids))
    return np.take(lut, np.minimum(seg, len(lut) - 1))
