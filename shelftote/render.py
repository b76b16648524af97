"""Depth rendering of posed triangle meshes on the CPU, by ray casting (open3d's `RaycastingScene`, Embree).

One ray per pixel centre: pixel (u, v) (0-based, OpenCV's convention, integer coordinates at pixel centres)
looks along K^-1 [u, v, 1]; with that direction unnormalised (z = 1) the hit distance is the depth z directly.
Rays can be restricted to a box of the image (`roi`), so that a small object costs only its own pixels.

Used for what needs model depth rather than a silhouette: per-instance full and visible masks of real scenes
(`shelftote.apc2016` ground truth) and the VSD pose error (`eval.pose`), as BOP renders both with OpenGL.

`ModelRenderer(sampling="bop")` casts the ray of pixel (u, v) through (u + 1/2, v + 1/2) instead, as bop_toolkit's
renderers sample: its OpenGL projection maps x = fx X / Z + cx to the window coordinate x, and OpenGL rasterises
pixel i at the window coordinate i + 1/2 (bop_toolkit_lib/rendering/renderer_vispy.py, `_calc_calib_proj`). Both
then see the same silhouette pixel for pixel and depths equal to float32 precision (the depth shader interpolates
eye-space z perspective-correctly, which is the ray's hit depth).
"""

from __future__ import annotations

import numpy as np

from .camera import Intrinsics
from .transforms import apply


def projected_box(vertices_m: np.ndarray, obj_to_cam: np.ndarray, intr: Intrinsics,
                  margin: int = 2) -> tuple[int, int, int, int] | None:
    """(x0, y0, x1, y1), exclusive ends, of the pixels a posed mesh can cover, clipped to the image; None when
    it projects outside. A mesh that reaches behind the camera covers the whole image as far as this knows."""
    pts = apply(obj_to_cam, np.asarray(vertices_m, dtype=np.float64))
    if (pts[:, 2] <= 1e-6).any():
        return (0, 0, intr.width, intr.height) if (pts[:, 2] > 1e-6).any() else None
    u = intr.fx * pts[:, 0] / pts[:, 2] + intr.cx
    v = intr.fy * pts[:, 1] / pts[:, 2] + intr.cy
    x0, x1 = int(np.floor(u.min())) - margin, int(np.ceil(u.max())) + margin + 1
    y0, y1 = int(np.floor(v.min())) - margin, int(np.ceil(v.max())) + margin + 1
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, intr.width), min(y1, intr.height)
    if x0 >= x1 or y0 >= y1:
        return None
    return x0, y0, x1, y1


class DepthRenderer:
    """Meshes placed once (in any common frame), rendered from many cameras.

    `add(vertices_m, faces, obj_to_frame)` returns the mesh's index; `render(cam_to_frame, intr, roi, only)`
    returns (depth HxW float32 meters, 0 where nothing is hit; index HxW int32 of the nearest mesh, -1 where
    none), over the whole image or a box of it (`roi` = (x0, y0, x1, y1), the rest 0 / -1); `only` renders one
    mesh alone (its occlusion-free silhouette and depth)."""

    def __init__(self):
        import open3d as o3d

        self._o3d = o3d
        self._scenes: dict[int | None, object] = {}
        self._meshes: list[tuple[np.ndarray, np.ndarray]] = []

    def add(self, vertices_m: np.ndarray, faces: np.ndarray, obj_to_frame: np.ndarray | None = None) -> int:
        v = np.asarray(vertices_m, dtype=np.float64)
        if obj_to_frame is not None:
            v = apply(obj_to_frame, v)
        self._meshes.append((v.astype(np.float32), np.asarray(faces, dtype=np.uint32)))
        self._scenes.clear()
        return len(self._meshes) - 1

    def __len__(self) -> int:
        return len(self._meshes)

    def warm(self) -> None:
        """Build the ray-casting scenes of all meshes and of each alone now (rendering from several threads
        then only reads them)."""
        for only in (None, *range(len(self._meshes))):
            self._scene(only)

    def _scene(self, only: int | None):
        if only not in self._scenes:
            o3d = self._o3d
            sc = o3d.t.geometry.RaycastingScene()
            for k, (v, f) in enumerate(self._meshes):
                if only is None or k == only:
                    gid = sc.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(f))
                    assert gid == (k if only is None else 0)
            self._scenes[only] = sc
        return self._scenes[only]

    def render(self, cam_to_frame: np.ndarray, intr: Intrinsics, roi: tuple[int, int, int, int] | None = None,
               only: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        o3d = self._o3d
        H, W = intr.height, intr.width
        depth = np.zeros((H, W), np.float32)
        index = np.full((H, W), -1, np.int32)
        if not self._meshes:
            return depth, index
        x0, y0, x1, y1 = roi if roi is not None else (0, 0, W, H)
        if x0 >= x1 or y0 >= y1:
            return depth, index
        u, v = np.meshgrid(np.arange(x0, x1, dtype=np.float64), np.arange(y0, y1, dtype=np.float64))
        d_cam = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1)
        R, t = np.asarray(cam_to_frame, dtype=np.float64)[:3, :3], np.asarray(cam_to_frame)[:3, 3]
        rays = np.empty(d_cam.shape[:2] + (6,), np.float32)
        rays[..., :3] = t
        rays[..., 3:] = d_cam @ R.T  # still z = 1 along the camera's axis: t_hit is the depth
        ans = self._scene(only).cast_rays(o3d.core.Tensor(rays.reshape(-1, 6)))
        t_hit = ans["t_hit"].numpy().reshape(y1 - y0, x1 - x0)
        hit = np.isfinite(t_hit)
        depth[y0:y1, x0:x1] = np.where(hit, t_hit, 0)
        gid = ans["geometry_ids"].numpy().reshape(y1 - y0, x1 - x0).astype(np.int64)
        if only is not None:
            gid = np.where(hit, only, -1)
        index[y0:y1, x0:x1] = np.where(hit, gid, -1)
        return depth, index


def render_object_depth(vertices_m: np.ndarray, faces: np.ndarray, obj_to_cam: np.ndarray,
                        intr: Intrinsics) -> np.ndarray:
    """Depth (HxW float32 meters, 0 = background) of one posed mesh, over its projected box only."""
    r = DepthRenderer()
    r.add(vertices_m, faces, obj_to_cam)
    roi = projected_box(vertices_m, obj_to_cam, intr)
    if roi is None:
        return np.zeros((intr.height, intr.width), np.float32)
    return r.render(np.eye(4), intr, roi)[0]


# where the ray of pixel (u, v) passes, in OpenCV's image coordinates: (u + offset, v + offset)
SAMPLINGS = {"centres": 0.0, "bop": 0.5}


class ModelRenderer:
    """Depth images of object models at many poses: one ray-casting scene per model, built once in the model's
    own frame; a pose moves the rays, not the mesh. Units are the model's (mm for a dataset's models/), and t
    in the same units. `render(obj_id, R, t, K, width, height)` -> HxW float64 depth (0 = background), rays
    cast only over the projected box of the model's bounding box. `sampling`: "centres" (pixel centres, OpenCV's
    convention) or "bop" (as bop_toolkit's OpenGL renderers sample, half a pixel down and right)."""

    def __init__(self, sampling: str = "centres"):
        import open3d as o3d

        if sampling not in SAMPLINGS:
            raise ValueError(f"sampling {sampling!r}: one of {', '.join(SAMPLINGS)}")
        self.sampling = sampling
        self._offset = SAMPLINGS[sampling]
        self._o3d = o3d
        self._scenes: dict[int, object] = {}
        self._corners: dict[int, np.ndarray] = {}

    def add(self, obj_id: int, vertices: np.ndarray, faces: np.ndarray) -> None:
        o3d = self._o3d
        v = np.asarray(vertices, dtype=np.float32)
        sc = o3d.t.geometry.RaycastingScene()
        sc.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(np.asarray(faces, dtype=np.uint32)))
        self._scenes[obj_id] = sc
        lo, hi = v.min(axis=0).astype(np.float64), v.max(axis=0).astype(np.float64)
        self._corners[obj_id] = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                          for z in (lo[2], hi[2])])

    def __contains__(self, obj_id: int) -> bool:
        return obj_id in self._scenes

    def _directions(self, K, width: int, height: int) -> np.ndarray:
        """H x W x 3 float32 camera-frame ray directions (z = 1) of a camera, made once per camera."""
        key = (tuple(np.asarray(K, dtype=np.float64).ravel()), width, height)
        cache = self.__dict__.setdefault("_dirs", {})
        if key not in cache:
            u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
            u, v = u + self._offset, v + self._offset
            cache.clear()  # one camera at a time is the common case; keep memory flat
            cache[key] = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)],
                                  axis=-1).astype(np.float32)
        return cache[key]

    def box(self, obj_id: int, R, t, K, width: int, height: int) -> tuple[int, int, int, int] | None:
        """The image box (x0, y0, x1, y1), exclusive ends, the model can cover at pose (R, t); None if none."""
        R, t = np.asarray(R, dtype=np.float64).reshape(3, 3), np.asarray(t, dtype=np.float64).reshape(3)
        c = self._corners[obj_id] @ R.T + t
        if (c[:, 2] <= 0).all():
            return None
        if (c[:, 2] <= 0).any():
            return (0, 0, width, height)
        u = K[0, 0] * c[:, 0] / c[:, 2] + K[0, 2]
        v = K[1, 1] * c[:, 1] / c[:, 2] + K[1, 2]
        x0, x1 = max(int(np.floor(u.min())) - 1, 0), min(int(np.ceil(u.max())) + 2, width)
        y0, y1 = max(int(np.floor(v.min())) - 1, 0), min(int(np.ceil(v.max())) + 2, height)
        return None if x0 >= x1 or y0 >= y1 else (x0, y0, x1, y1)

    def render(self, obj_id: int, R, t, K, width: int, height: int) -> np.ndarray:
        depth = np.zeros((height, width), np.float64)
        b, patch = self.render_patch(obj_id, R, t, K, width, height)
        if b is not None:
            depth[b[1]:b[3], b[0]:b[2]] = patch
        return depth

    def render_patch(self, obj_id: int, R, t, K, width: int, height: int):
        """(box (x0, y0, x1, y1), depth over the box) of `render`; (None, None) where the model is not seen."""
        b = self.box(obj_id, R, t, K, width, height)
        if b is None:
            return None, None
        x0, y0, x1, y1 = b
        R, t = np.asarray(R, dtype=np.float64).reshape(3, 3), np.asarray(t, dtype=np.float64).reshape(3)
        d_cam = self._directions(K, width, height)[y0:y1, x0:x1]
        rays = np.empty(d_cam.shape[:2] + (6,), np.float32)
        rays[..., :3] = -R.T @ t  # the camera centre in the model's frame
        np.matmul(d_cam, R.astype(np.float32), out=rays[..., 3:])  # R^T d per ray: z = 1 in the camera -> depth
        t_hit = self._scenes[obj_id].cast_rays(self._o3d.core.Tensor(rays.reshape(-1, 6)))["t_hit"].numpy()
        t_hit = t_hit.reshape(y1 - y0, x1 - x0)
        return b, np.where(np.isfinite(t_hit), t_hit, 0.0).astype(np.float64)
