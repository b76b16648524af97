"""The pushing-for-grasping toy blocks re-made from their dimensions, for random scenes without the vpg2018
download.

The original's 8 block meshes (shelftote.vpg.BLOCK_MESHES, objects/blocks/ of visual-pushing-grasping) are
simple shapes with every edge chamfered by 2 mm, saved as decimated triangle meshes. Each is re-made here from
its shape and dimensions, in the original file's own frame (the same origin and axes, so that a test case's
poses place a re-made block where they place the original): the solid is written down, not copied. The shapes
are the original's (andyzeng/visual-pushing-grasping, BSD-2-Clause); the mesh files stay in the vpg2018 download.

- 0.obj: a triangular prism 0.05 long along y; the triangle right-angled and isosceles, its hypotenuse 0.1 down
  at z = -0.0246, its apex 0.05 above it, the two acute tips cut off square 3.3 mm in (as the original's are);
- 1.obj: a cuboid 0.1 x 0.05 x 0.05 with a half-round groove of radius 0.025 along y, cut up into its base;
- 2.obj: a square plate 0.05 x 0.05, 0.025 thick along x, turned 15 degrees about x;
- 3.obj, 4.obj, 6.obj: cuboids 0.1 x 0.05 x 0.025, 0.05 x 0.05 x 0.05 and 0.05 x 0.05 x 0.1;
- 7.obj: a half cylinder of radius 0.025, 0.05 long along y, flat side down at z = -0.0125;
- 8.obj: a cylinder of radius 0.0224, 0.05 long along z.

Round parts are polygons of 24 sides to the full circle, their corners on the circle, as the original files'
are. The solids are convex hulls of their chamfered outlines (exact for the convex blocks); 1.obj's groove is
cut with manifold3d. `tests/test_blocks.py` holds each re-made block to the original file where ../shared has
it (volume, extents, centre of mass, and the surfaces' distance both ways); `python benchmarks/made_blocks.py`
measures the same and the gripper's ideal grasps on them beside the originals."""

from __future__ import annotations

import numpy as np

CHAMFER_M = 0.002
SEGMENTS = 24  # sides of a full circle


def _chamfer_corners(profile: np.ndarray, c: float, sharp: np.ndarray) -> np.ndarray:
    """The outline with each sharp corner cut by `c` along both its edges (the bevel seen end-on), in the ring's
    order: a cut corner's point toward the previous corner first."""
    out = []
    n = len(profile)
    for i in range(n):
        p = profile[i]
        if not sharp[i]:
            out.append(p)
            continue
        for q in (profile[i - 1], profile[(i + 1) % n]):
            d = q - p
            out.append(p + c * d / np.linalg.norm(d))
    return np.asarray(out)


def _inset(profile: np.ndarray, c: float) -> np.ndarray:
    """A convex counter-clockwise outline moved inward by `c`: the intersection of its edges' half-planes, each
    shifted by `c` (an edge shorter than its corners' mitres drops out)."""
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    d = np.roll(profile, -1, axis=0) - profile
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    normal = np.column_stack([-d[:, 1], d[:, 0]])  # inward for a counter-clockwise ring
    # half-planes  -normal . p + (normal . a + c) <= 0
    halfspaces = np.column_stack([-normal, np.einsum("ij,ij->i", normal, profile) + c])
    pts = HalfspaceIntersection(halfspaces, profile.mean(axis=0)).intersections
    return pts[ConvexHull(pts).vertices]


def _prism(profile: np.ndarray, length: float, sharp: np.ndarray, c: float = CHAMFER_M):
    """(vertices, faces) of a convex outline (counter-clockwise, in the plane's (u, v)) extruded `length` along w,
    every edge chamfered by `c`; w centred on 0."""
    import trimesh

    side = _chamfer_corners(profile, c, sharp)
    face = _inset(side, c)
    h = length / 2
    pts = np.concatenate([np.column_stack([face, np.full(len(face), s * h)]) for s in (-1, 1)]
                         + [np.column_stack([side, np.full(len(side), s * (h - c))]) for s in (-1, 1)])
    hull = trimesh.convex.convex_hull(pts)
    return np.asarray(hull.vertices), np.asarray(hull.faces)


def _arc(cx: float, cy: float, r: float, a0: float, a1: float, steps: int) -> np.ndarray:
    a = np.linspace(a0, a1, steps + 1)
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])


def _rect(w: float, h: float) -> np.ndarray:
    return np.array([[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2], [-w / 2, h / 2]])


def _frame(v: np.ndarray, f: np.ndarray, axes: str):
    """(u, v, w) coordinates to the mesh's (x, y, z): `axes` names the mesh axis of u, v and w; the faces turned
    round where the permutation mirrors, so that they still face outward."""
    out = np.empty_like(v)
    for k, name in enumerate(axes):
        out[:, "xyz".index(name)] = v[:, k]
    mirrored = np.linalg.det(np.eye(3)[["xyz".index(a) for a in axes]]) < 0
    return out, (f[:, ::-1].copy() if mirrored else f)


def _box(sx: float, sy: float, sz: float):
    return _prism(_rect(sx, sy), sz, np.ones(4, bool))


def _triangular_prism():
    # (u, v) = (x, z): hypotenuse 0.1 on the base at z = -0.0246, apex 0.05 above it, the two acute tips cut
    # off square 3.3 mm in (as the original's are); extruded along y
    base, tip = -0.0246, 0.0033
    outline = np.array([[-0.05 + tip, base], [0.05 - tip, base], [0.05 - tip, base + tip], [0.0, base + 0.05],
                        [-0.05 + tip, base + tip]])
    v, f = _prism(outline, 0.05, np.array([True, True, False, True, False]))  # the cuts' 3.3 mm edges: too short
    return _frame(v, f, "xzy")


def _plate_turned():
    v, f = _prism(_rect(0.05, 0.05), 0.025, np.ones(4, bool))  # (u, v) = (y, z), w = x
    t = np.radians(15.0)
    rot = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    v = np.column_stack([v[:, :2] @ rot.T, v[:, 2]])
    return _frame(v, f, "yzx")


def _half_cylinder():
    r = 0.025
    outline = _arc(0.0, -0.0125, r, 0.0, np.pi, SEGMENTS // 2)  # (u, v) = (x, z), flat side at z = -0.0125
    sharp = np.zeros(len(outline), bool)
    sharp[[0, -1]] = True
    v, f = _prism(outline, 0.05, sharp)
    return _frame(v, f, "xzy")


def _cylinder():
    outline = _arc(0.0, 0.0, 0.0224, 0.0, 2 * np.pi, SEGMENTS)[:-1]
    v, f = _prism(outline, 0.05, np.zeros(len(outline), bool))
    return _frame(v, f, "xyz")


def _grooved_cuboid():
    """The cuboid 0.1 x 0.05 x 0.05 less a half-round groove along y at the base's centre (radius 0.025), its
    edges at the two end faces chamfered like the rest: the groove widens by the chamfer at each face."""
    import manifold3d as m3

    c, r = CHAMFER_M, 0.025
    v, f = _box(0.1, 0.05, 0.05)
    box = m3.Manifold(m3.Mesh(vert_properties=np.asarray(v, np.float32), tri_verts=np.asarray(f, np.uint32)))
    n = SEGMENTS
    groove = m3.Manifold.cylinder(0.05 + 0.02, r, r, n, True)  # along z, centred
    for s in (-1, 1):  # the flare at each end face: radius r at depth c, r + c at the face, and beyond it
        flare = m3.Manifold.cylinder(c + 0.01, r, r + c + 0.01, n, False)
        flare = flare.translate((0.0, 0.0, -c)) if s > 0 else flare.mirror((0.0, 0.0, 1.0)).translate((0.0, 0.0, c))
        groove = groove + flare.translate((0.0, 0.0, s * 0.025))
    # the groove's axis along y at (x, z) = (0, -0.025), a polygon corner on the cut's apex
    groove = groove.rotate((90.0, 0.0, 0.0)).translate((0.0, 0.0, -0.025))
    solid = (box - groove).to_mesh()
    return np.asarray(solid.vert_properties[:, :3], np.float64), np.asarray(solid.tri_verts, np.int64)


SHAPES = {
    "0.obj": _triangular_prism,
    "1.obj": _grooved_cuboid,
    "2.obj": _plate_turned,
    "3.obj": lambda: _box(0.1, 0.05, 0.025),
    "4.obj": lambda: _box(0.05, 0.05, 0.05),
    "6.obj": lambda: _box(0.05, 0.05, 0.1),
    "7.obj": _half_cylinder,
    "8.obj": _cylinder,
}


def block_mesh(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (N, 3) float64 m, faces (M, 3) int64) of the re-made block `name` (one of vpg.BLOCK_MESHES)."""
    return SHAPES[name]()


def compare(name: str, original: str) -> dict:
    """The re-made block `name` against the original mesh file `original`: volumes (cm^3), extents (m), centres
    of mass (their distance, mm) and the surfaces' distance both ways (mm: mean and largest over 20,000 points
    sampled on each surface, seed 0, to the other surface). Needs rtree (trimesh's proximity queries)."""
    import trimesh

    made = trimesh.Trimesh(*block_mesh(name), process=False)
    orig = trimesh.load(original, force="mesh", process=False)
    out = {"volume_cm3": [float(made.volume * 1e6), float(orig.volume * 1e6)],
           "extents_m": [made.extents.tolist(), orig.extents.tolist()],
           "centre_of_mass_mm": float(np.linalg.norm(made.center_mass - orig.center_mass) * 1e3)}
    for key, a, b in (("made_to_original_mm", made, orig), ("original_to_made_mm", orig, made)):
        pts, _ = trimesh.sample.sample_surface(a, 20000, seed=0)
        d = np.abs(trimesh.proximity.signed_distance(b, pts)) * 1e3
        out[key] = {"mean": float(d.mean()), "max": float(d.max())}
    return out
