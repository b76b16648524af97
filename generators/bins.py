"""Shelf bins A-L and the tote as static box geometry (bin frame: x into the bin from its front opening,
y across, z up from the floor; tote frame: centred on its floor).

Inner dimensions (depth, width, height) in meters, measured as the 1st-99th percentile extents of the real bin
scans of the apc-vision-toolbox (models/bins/binX.ply, tote.ply)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

BIN_SIZE_M = {
    "A": (0.396, 0.299, 0.266), "B": (0.441, 0.330, 0.268), "C": (0.320, 0.299, 0.275),
    "D": (0.363, 0.302, 0.245), "E": (0.407, 0.336, 0.228), "F": (0.380, 0.300, 0.242),
    "G": (0.425, 0.310, 0.251), "H": (0.384, 0.338, 0.228), "I": (0.373, 0.307, 0.234),
    "J": (0.377, 0.309, 0.265), "K": (0.389, 0.346, 0.260), "L": (0.376, 0.313, 0.271),
}
TOTE_SIZE_M = (0.408, 0.657, 0.222)  # x, y, wall height
WALL_M = 0.01
SLAB_M = 0.06  # floor and walls extend this far outwards: thin static boxes let dropped objects tunnel through


@dataclass(frozen=True)
class Box:
    """A static box: centre (bin frame), half extents, colour (RGBA), name, and its surface as the depth
    sensor sees it ("metal": specular, returns depth only near its normal; "foam": black, returns none; see
    generators/sensor.py)."""

    center: tuple[float, float, float]
    half: tuple[float, float, float]
    color: tuple[float, float, float, float]
    name: str
    surface: str = "matte"
    # the inner face's texture from the colored scan (rows along the face's first in-plane axis, columns along
    # its second, see inner_face), or None: the face is one color
    texture: np.ndarray | None = field(default=None, compare=False, repr=False)


# the face of each wall, floor and ceiling box that looks into the bin (tote): (axis, sign), the face at
# center + sign * half along that axis
INNER_FACE = {"floor": (2, 1), "top": (2, -1), "back": (0, -1), "left": (1, 1), "right": (1, -1),
              "wall-x0": (0, 1), "wall-x1": (0, -1), "wall-y0": (1, 1), "wall-y1": (1, -1)}


def inner_face(box: Box) -> tuple[int, int, float, tuple[int, int], tuple[tuple[float, float], tuple[float, float]]]:
    """(axis, sign, plane coordinate, in-plane axes (a, b), their ranges) of the box's inner face."""
    axis, sign = INNER_FACE[box.name]
    a, b = [k for k in range(3) if k != axis]
    c, h = box.center, box.half
    return axis, sign, c[axis] + sign * h[axis], (a, b), ((c[a] - h[a], c[a] + h[a]), (c[b] - h[b], c[b] + h[b]))


def shelf_bin_boxes(bin_id: str) -> list[Box]:
    d, w, h = BIN_SIZE_M[bin_id]
    t = WALL_M
    card = (0.75, 0.6, 0.45, 1.0)  # cardboard-coloured divider walls
    metal = (0.55, 0.57, 0.6, 1.0)  # the shelf's metal floor
    foam = (0.08, 0.08, 0.09, 1.0)
    s = SLAB_M
    return [
        Box((d / 2, 0, -s / 2), (d / 2 + t, w / 2 + t, s / 2), metal, "floor", "metal"),
        Box((d + s / 2, 0, h / 2), (s / 2, w / 2 + s, h / 2 + t), card, "back"),
        Box((d / 2, -w / 2 - s / 2, h / 2), (d / 2 + t, s / 2, h / 2 + t), card, "left"),
        Box((d / 2, w / 2 + s / 2, h / 2), (d / 2 + t, s / 2, h / 2 + t), card, "right"),
        Box((d / 2, 0, h + s / 2), (d / 2 + t, w / 2 + s, s / 2), card, "top"),
        Box((-t / 2, 0, -0.02), (t / 2, w / 2 + t, 0.02), metal, "lip", "metal"),
        # as the sample scene's frames show the shelf: the lip of the bin above across the top of the opening
        # (metal), and black foam pads on the front edges of the dividers' upper half (they return no depth)
        Box((-t / 2, 0, h + 0.02), (t / 2, w / 2 + s, 0.02), metal, "top-lip", "metal"),
        Box((-t, -w / 2, 0.75 * h), (t, 0.06, 0.25 * h), foam, "pad-left", "foam"),
        Box((-t, w / 2, 0.75 * h), (t, 0.06, 0.25 * h), foam, "pad-right", "foam"),
    ]


def tote_boxes() -> list[Box]:
    x, y, h = TOTE_SIZE_M
    t = WALL_M
    red = (0.75, 0.22, 0.16, 1.0)  # the APC tote is red plastic
    s = SLAB_M
    return [
        Box((0, 0, -s / 2), (x / 2 + t, y / 2 + t, s / 2), red, "floor"),
        Box((-x / 2 - t / 2, 0, h / 2), (t / 2, y / 2 + t, h / 2), red, "wall-x0"),
        Box((x / 2 + t / 2, 0, h / 2), (t / 2, y / 2 + t, h / 2), red, "wall-x1"),
        Box((0, -y / 2 - t / 2, h / 2), (x / 2, t / 2, h / 2), red, "wall-y0"),
        Box((0, y / 2 + t / 2, h / 2), (x / 2, t / 2, h / 2), red, "wall-y1"),
    ]


def scan_colors(boxes: list[Box], points: np.ndarray, colors: np.ndarray, environment: str, bin_id: str,
                band_m: float = 0.015, min_points: int = 50, texel_m: float | None = 0.005) -> list[Box]:
    """`boxes` with each inner surface colored by the mean color of the bin's (or tote's) colored scan points
    nearest to it and within `band_m` of it (scan in the bin / tote frame, colors 0-255) and, with `texel_m`,
    textured by them (`face_texture`); surfaces the scan holds fewer than `min_points` of (a shelf bin's
    ceiling, the lips and pads) keep their colors."""
    (x0, x1), (y0, y1), h = interior(environment, bin_id)
    p = np.asarray(points, dtype=np.float64)
    inside = (p[:, 0] > x0 - band_m) & (p[:, 0] < x1 + band_m) & (p[:, 1] > y0 - band_m) & (p[:, 1] < y1 + band_m)
    dist = {"floor": np.abs(p[:, 2]), "top": np.abs(p[:, 2] - h), "back": np.abs(p[:, 0] - x1),
            "wall-x0": np.abs(p[:, 0] - x0), "wall-x1": np.abs(p[:, 0] - x1), "left": np.abs(p[:, 1] - y0),
            "right": np.abs(p[:, 1] - y1), "wall-y0": np.abs(p[:, 1] - y0), "wall-y1": np.abs(p[:, 1] - y1)}
    names = [bx.name for bx in boxes if bx.name in dist]
    if not names:
        return list(boxes)
    d = np.stack([dist[n] for n in names])
    nearest = np.argmin(d, axis=0)
    out = []
    for bx in boxes:
        if bx.name in names:
            k = names.index(bx.name)
            m = inside & (nearest == k) & (d[k] < band_m)
            if np.count_nonzero(m) >= min_points:
                rgb = np.asarray(colors, dtype=np.float64)[m, :3].mean(axis=0) / 255.0
                tex = face_texture(bx, p[m], np.asarray(colors)[m, :3], texel_m) if texel_m else None
                bx = replace(bx, color=(float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0), texture=tex)
        out.append(bx)
    return out


def face_texture(box: Box, points: np.ndarray, colors: np.ndarray, texel_m: float = 0.005) -> np.ndarray:
    """The texture of `box`'s inner face from the scan `points` on it (N x 3, bin frame) and their `colors`
    (0-255): each texel the mean color of the points projected into it; a texel without a point takes the
    Gaussian-weighted mean of its neighbours' points at the smallest scale (1, 2, 4, ... texels) that has
    any, so that the scan's gaps fill smoothly (uint8, rows along the face's first in-plane axis; see
    inner_face)."""
    import cv2

    _, _, _, (a, b), ((a0, a1), (b0, b1)) = inner_face(box)
    rows, cols = max(1, int(np.ceil((a1 - a0) / texel_m))), max(1, int(np.ceil((b1 - b0) / texel_m)))
    i = np.clip(((points[:, a] - a0) / texel_m).astype(np.int64), 0, rows - 1)
    j = np.clip(((points[:, b] - b0) / texel_m).astype(np.int64), 0, cols - 1)
    k = i * cols + j
    n = np.bincount(k, minlength=rows * cols).reshape(rows, cols).astype(np.float32)
    total = np.stack([np.bincount(k, weights=np.asarray(colors, np.float64)[:, c], minlength=rows * cols)
                      for c in range(3)], axis=1).reshape(rows, cols, 3).astype(np.float32)
    tex = total / np.maximum(n, 1)[..., None]
    todo = n == 0
    sigma = 1.0
    while todo.any() and sigma <= 2 * max(rows, cols):
        w = cv2.GaussianBlur(n, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
        s = cv2.GaussianBlur(total, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
        ok = todo & (w > 1e-3)
        tex[ok] = s[ok] / w[ok][:, None]
        todo &= ~ok
        sigma *= 2
    if todo.any():
        tex[todo] = np.asarray(colors, np.float64).mean(axis=0)
    return np.clip(np.round(tex), 0, 255).astype(np.uint8)


def face_quad(box: Box, offset_m: float = 0.0005) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices 4 x 3, faces, uv 4 x 2) of a rectangle on `box`'s inner face, `offset_m` into the bin, its
    UVs placing `box.texture` as face_texture made it (v up from the image's bottom row, trimesh's convention);
    the faces face both ways."""
    axis, sign, plane, (a, b), ((a0, a1), (b0, b1)) = inner_face(box)
    v = np.zeros((4, 3))
    v[:, axis] = plane + sign * offset_m
    v[:, a] = [a0, a0, a1, a1]
    v[:, b] = [b0, b1, b1, b0]
    uv = np.stack([(v[:, b] - b0) / (b1 - b0), 1.0 - (v[:, a] - a0) / (a1 - a0)], axis=1)
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]])
    return v, faces, uv


def interior(environment: str, bin_id: str) -> tuple[tuple[float, float], tuple[float, float], float]:
    """((x0, x1), (y0, y1), height) of the free interior, in the bin/tote frame."""
    if environment == "tote":
        x, y, h = TOTE_SIZE_M
        return (-x / 2, x / 2), (-y / 2, y / 2), h
    d, w, h = BIN_SIZE_M[bin_id]
    return (0.0, d), (-w / 2, w / 2), h


def background_points(environment: str, bin_id: str, step_m: float = 0.005) -> np.ndarray:
    """N x 3 points (bin / tote frame, meters) on the inner surfaces of the empty bin or tote, every `step_m`:
    the generator's counterpart of the original system's pre-scanned background (floor, walls and, in a shelf
    bin, back wall and ceiling; the front stays open)."""
    (x0, x1), (y0, y1), h = interior(environment, bin_id)

    def grid(a0, a1, b0, b1):
        a, b = np.meshgrid(np.arange(a0, a1 + 1e-9, step_m), np.arange(b0, b1 + 1e-9, step_m), indexing="ij")
        return a.ravel(), b.ravel()

    faces = []
    x, y = grid(x0, x1, y0, y1)
    faces.append(np.stack([x, y, np.zeros_like(x)], 1))  # floor
    if environment == "shelf":
        faces.append(np.stack([x, y, np.full_like(x, h)], 1))  # ceiling
        yy, z = grid(y0, y1, 0.0, h)
        faces.append(np.stack([np.full_like(yy, x1), yy, z], 1))  # back
    else:
        yy, z = grid(y0, y1, 0.0, h)
        faces += [np.stack([np.full_like(yy, xv), yy, z], 1) for xv in (x0, x1)]
    xx, z = grid(x0, x1, 0.0, h)
    faces += [np.stack([xx, np.full_like(xx, yv), z], 1) for yv in (y0, y1)]
    return np.round(np.concatenate(faces), 6)


def background_name(environment: str, bin_id: str) -> str:
    return "tote.ply" if environment == "tote" else f"bin{bin_id}.ply"
