"""Procedural stand-in meshes for catalogue objects, from their shape class and size (meters, centred).

Used where no scan exists (15 of the 39 APC 2016 products were never published) and by the generators.
"""

from __future__ import annotations

import numpy as np
import trimesh

from .catalog import CatalogObject


def object_mesh(obj: CatalogObject) -> trimesh.Trimesh:
    """A watertight mesh with the object's extents along x, y, z."""
    sx, sy, sz = obj.size_m
    if obj.shape in ("box", "flat", "bag"):
        mesh = trimesh.creation.box(extents=(sx, sy, sz))
        if obj.shape == "bag":
            # a pillow: the box's top and bottom bulge a little, as a filled bag does
            mesh = mesh.subdivide().subdivide()
            v = mesh.vertices.copy()
            r = np.clip(1.0 - (2 * v[:, 0] / sx) ** 2, 0, 1) * np.clip(1.0 - (2 * v[:, 1] / sy) ** 2, 0, 1)
            v[:, 2] *= 0.5 + 0.5 * r
            mesh = trimesh.Trimesh(v, mesh.faces, process=True)
    elif obj.shape == "cylinder":
        mesh = trimesh.creation.cylinder(radius=max(sx, sy) / 2, height=sz, sections=48)
    elif obj.shape == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=max(sx, sy, sz) / 2)
    else:  # irregular: a rounded box (capsule-like hull)
        mesh = trimesh.creation.capsule(height=max(sx - min(sy, sz), 1e-3), radius=min(sy, sz) / 2, count=[24, 24])
        mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        ext = mesh.extents
        mesh.apply_scale(np.array([sx, sy, sz]) / ext)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh
