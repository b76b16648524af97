"""Pictures of a frame: segmentation labels or instance masks, projected model outlines and axes."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .geometry import project
from .scene import Frame, Scene
from .transforms import apply


def palette(n: int) -> np.ndarray:
    """n distinct RGB colors (golden-angle hues), deterministic."""
    hues = (np.arange(n) * 137.508) % 360
    hsv = np.stack([hues / 2, np.full(n, 200), np.full(n, 255)], axis=1).astype(np.uint8)[None]
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0]


def silhouette(vertices_m: np.ndarray, faces: np.ndarray, obj_to_cam: np.ndarray, frame: Frame,
               convex: bool = False, closed: bool = False) -> np.ndarray:
    """Boolean HxW silhouette of a posed mesh, ignoring occlusion: the union of its projected triangles, each
    filled on its own (one even-odd fill of all of them would cancel where front and back faces overlap).
    Triangles with a vertex behind the camera are skipped. `closed`: the mesh is watertight, so the triangles
    facing one way (in the image) already cover the silhouette and the others are skipped. `convex`: where
    the mesh lies wholly in front of the camera, its silhouette is the convex hull of its projected vertices,
    filled at once with a renderer's rule (pixel centres inside); the triangle fills include their outlines, a
    band of about half a pixel."""
    intr = frame.intrinsics
    uv, z = project(apply(obj_to_cam, vertices_m), intr)
    mask = np.zeros((intr.height, intr.width), np.uint8)
    px = np.round(uv * 4).astype(np.int32)  # 2 fractional bits
    if convex and (z > 1e-3).all():
        cv2.fillConvexPoly(mask, cv2.convexHull(px), 1, lineType=cv2.LINE_8, shift=2)
        # the fill includes its outline; keep, as a renderer does, only the pixels whose centres lie inside
        hull = cv2.convexHull(uv.astype(np.float32))[:, 0].astype(np.float64)
        ys, xs = np.nonzero(mask & ~cv2.erode(mask, np.ones((3, 3), np.uint8)))
        edge = np.roll(hull, -1, axis=0) - hull
        side = edge[None, :, 0] * (ys[:, None] - hull[None, :, 1]) - edge[None, :, 1] * (xs[:, None] - hull[None, :, 0])
        outside = ~((side >= 0).all(axis=1) | (side <= 0).all(axis=1))
        mask[ys[outside], xs[outside]] = 0
        return mask.view(bool)
    tris = px[faces[(z[faces] > 1e-3).all(axis=1)]]
    if closed:
        e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
        tris = tris[e1[:, 0].astype(np.int64) * e2[:, 1] - e1[:, 1].astype(np.int64) * e2[:, 0] <= 0]
    for tri in tris:
        cv2.fillConvexPoly(mask, tri, 1, lineType=cv2.LINE_8, shift=2)
    return mask.view(bool)


def object_colors(scene: Scene) -> dict[int, np.ndarray]:
    """{obj_id: RGB} for the scene's objects, by object id: the same object has the same color in every picture
    (ground truth and predictions alike), in the scene's object order."""
    from .constants import N_OBJECTS

    colors = palette(N_OBJECTS + 1)
    return {inst.obj_id: colors[inst.obj_id % len(colors)] for inst in scene.objects}


def draw_frame(scene: Scene, frame: Frame, models: dict[int, tuple[np.ndarray, np.ndarray]] | None = None,
               alpha: float = 0.45) -> np.ndarray:
    """HxWx3 RGB picture: the color image, labels or visible masks tinted, model outlines, object axes, legend."""
    img = frame.color.copy()
    label = frame.label
    tint = np.zeros_like(img)
    covered = np.zeros(img.shape[:2], bool)
    obj_color = object_colors(scene)
    if label is not None:
        for oid, c in obj_color.items():
            m = label == oid
            tint[m], covered = c, covered | m
    for gt_index, inst in scene.posed_objects():
        m = frame.mask(gt_index, visible=True)
        if m is not None:
            tint[m], covered = obj_color[inst.obj_id], covered | m
    img[covered] = ((1 - alpha) * img[covered] + alpha * tint[covered]).astype(np.uint8)
    w2c = frame.world_to_cam
    for gt_index, inst in scene.posed_objects():
        o2c = w2c @ inst.obj_to_world
        c = tuple(int(x) for x in obj_color[inst.obj_id])
        if models and inst.obj_id in models:
            verts, faces = models[inst.obj_id]
            sil = silhouette(verts, faces, o2c, frame).astype(np.uint8)
            contours, _ = cv2.findContours(sil, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(img, contours, -1, c, 2, lineType=cv2.LINE_AA)
        axes = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0, 0, 0.05]])
        uv, z = project(apply(o2c, axes), frame.intrinsics)
        if (z > 0).all():
            p = [tuple(int(round(x)) for x in q) for q in uv]
            for end, col in zip(p[1:], [(255, 0, 0), (0, 255, 0), (0, 0, 255)]):
                cv2.line(img, p[0], end, col, 2, lineType=cv2.LINE_AA)
    lines = []
    for oid, c in obj_color.items():
        names = [o.name for o in scene.objects if o.obj_id == oid]
        lines.append((f"{oid:2d} {names[0]}" + (f" x{len(names)}" if len(names) > 1 else ""), c))
    if lines:
        width = max(cv2.getTextSize(t, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)[0][0] for t, _ in lines)
        x1, y1 = min(img.shape[1], 16 + width), min(img.shape[0], 10 + 18 * len(lines))
        img[4:y1, 4:x1] = (img[4:y1, 4:x1] * 0.35).astype(np.uint8)  # a dark panel under the legend
        for k, (text, c) in enumerate(lines):
            cv2.putText(img, text, (10, 20 + 18 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                        tuple(min(255, 60 + int(x)) for x in c), 1, cv2.LINE_AA)
    return img


def load_models(dataset, obj_ids) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """{obj_id: (vertices in meters, faces)} for the dataset's model files that exist."""
    from .meshing import read_mesh

    out = {}
    for oid in set(obj_ids):
        p = Path(dataset.model_path(oid))
        if p.is_file():
            m = read_mesh(p)
            out[oid] = (np.asarray(m.vertices) / 1000.0, np.asarray(m.faces))
    return out


def heat_overlay(rgb: np.ndarray, heat: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    """An affordance heat map (values in [0, 1], jet colours) blended over an RGB image."""
    import cv2

    h = cv2.applyColorMap((np.clip(heat, 0, 1) * 255).astype(np.uint8), cv2.COLORMAP_JET)[..., ::-1]
    return (rgb * (1 - alpha) + h * alpha).astype(np.uint8)
