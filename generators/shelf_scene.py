"""One Shelf&Tote scene in SAPIEN: sample a layout (pure, seeded), drop the objects and let physics settle them,
render the APC 2016 viewpoints, label every view, apply the sensor model; returns a `shelftote.scene.Scene`.

Labels per view: color, depth (sensor model) and clean depth, per-instance visible masks (the renderer's actor
segmentation) and full masks (the instance's mesh rasterised alone), ground-truth poses; per object its
occlusion (1 - visible / full pixels, averaged over the views whose full mask is not empty)."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from shelftote.catalog import Catalog
from shelftote.constants import PHYSICS_STEP_S
from shelftote.scene import Frame, ObjectInstance, Scene
from shelftote.show import silhouette
from shelftote.transforms import inv

from . import bins
from .assets import ObjectAsset, face_asset, object_asset
from .cameras import DEPTH_TO_COLOR, REALSENSE, REALSENSE_DEPTH, shelf_views, tote_views
from .pictures import (FETCHED, add_camera, convert_pictures, fetch_depth_picture, fetch_pictures, instance_map,
                       sapien_pose, set_view)
from .sensor import (SensorConfig, apply_depth_model, expose, exposure_gain, points_view_cosine, recorded_poses,
                     register_depth, view_cosine)

CLUTTER_LEVELS = {"1-3": (1, 3), "4-5": (4, 5), "6+": (6, 8)}


@dataclass(frozen=True)
class Placement:
    obj_id: int
    pose: np.ndarray  # initial 4x4 pose in the bin frame
    leaning: bool = False


@dataclass(frozen=True)
class Layout:
    index: int
    environment: str
    bin_id: str
    placements: tuple[Placement, ...]
    light: dict = field(default_factory=dict)
    seed: int = 0


def _face_down_rotation(rng, shape: str) -> np.ndarray:
    """A resting orientation: a random face down (boxes mostly on their largest face), then a random yaw."""
    yaw = Rotation.from_euler("z", rng.uniform(0, 360), degrees=True)
    if shape in ("box", "flat", "bag", "irregular"):
        r = rng.random()
        base = Rotation.identity() if r < 0.6 else Rotation.from_euler("x", 90, degrees=True) if r < 0.8 \
            else Rotation.from_euler("y", 90, degrees=True)
        if rng.random() < 0.5:
            base = Rotation.from_euler("x", 180, degrees=True) * base
    elif shape == "cylinder":
        base = Rotation.identity() if rng.random() < 0.5 else Rotation.from_euler("x", 90, degrees=True)
    else:
        base = Rotation.from_rotvec(rng.normal(size=3))
    return (yaw * base).as_matrix()


def sample_layout(index: int, seed: int, environment: str, clutter: str, catalog: Catalog,
                  duplicate_p: float = 0.25, lean_p: float = 0.5, bin_id: str | None = None,
                  obj_ids: tuple[int, ...] | None = None) -> Layout:
    """Objects, their drop poses and the lighting of scene `index` (a pure function of its arguments).
    `bin_id` and `obj_ids` fix the bin and the products (a real scene's, say) instead of drawing them."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, index, 7]))
    drawn_bin = "tote" if environment == "tote" else str(rng.choice(list(bins.BIN_SIZE_M)))
    bin_id = bin_id or drawn_bin
    lo, hi = CLUTTER_LEVELS[clutter]
    n = int(rng.integers(lo, hi + 1))
    (x0, x1), (y0, y1), h = bins.interior(environment, bin_id)
    ids = [int(i) for i in rng.choice(np.arange(1, len(catalog) + 1), size=n, replace=False)]
    if n >= 2 and rng.random() < duplicate_p:
        ids[-1] = ids[0]  # two of the same product
    if obj_ids is not None:
        ids = [int(i) for i in obj_ids]
    placements = []
    for k, oid in enumerate(ids):
        obj = catalog.by_id(oid)
        sx, sy, sz = obj.size_m
        T = np.eye(4)
        book_like = obj.shape in ("box",) and "thin" in obj.flags
        if book_like and environment == "shelf" and rng.random() < lean_p:
            # a book standing on its edge against a side wall, leaning in by 8-20 degrees
            side = rng.choice([-1.0, 1.0])
            tilt = np.deg2rad(rng.uniform(8, 20))
            R = Rotation.from_euler("x", side * (90 - np.rad2deg(tilt)), degrees=True).as_matrix()
            T[:3, :3] = R
            x = rng.uniform(x0 + sx / 2 + 0.02, max(x0 + sx / 2 + 0.03, x1 - sx / 2 - 0.02))
            y = side * ((y1 - y0) / 2 - sz / 2 - 0.006 - np.sin(tilt) * sy / 2)
            T[:3, 3] = (x, y, sy / 2 * np.cos(tilt) + 0.005)
            placements.append(Placement(oid, T, leaning=True))
            continue
        T[:3, :3] = _face_down_rotation(rng, obj.shape)
        ext = np.abs(T[:3, :3]) @ np.array([sx, sy, sz])
        mx, my = max(ext[0] / 2 + 0.01, 0), max(ext[1] / 2 + 0.01, 0)
        x = rng.uniform(x0 + mx, max(x0 + mx, x1 - mx)) if x1 - x0 > 2 * mx else (x0 + x1) / 2
        y = rng.uniform(y0 + my, max(y0 + my, y1 - my)) if y1 - y0 > 2 * my else (y0 + y1) / 2
        # objects are dropped one at a time (see build_and_settle): from just under the shelf bin's ceiling,
        # or from above the tote's walls
        top = h - ext[2] / 2 - 0.01 if environment == "shelf" else h + ext[2] / 2 + 0.02
        T[:3, 3] = (x, y, max(top, ext[2] / 2 + 0.002))
        placements.append(Placement(oid, T))
    light = {"ambient": float(rng.uniform(0.25, 0.5)), "dir": rng.normal(size=3).tolist(),
             "intensity": float(rng.uniform(0.5, 1.1)), "point": [float(rng.uniform(-0.3, 0.1)), float(rng.uniform(-0.2, 0.2)),
                                                                  float(h + rng.uniform(0.1, 0.3))]}
    light["dir"][2] = -abs(light["dir"][2]) - 0.5
    return Layout(index, environment, bin_id, tuple(placements), light, seed)


def _collision_file(asset: ObjectAsset):
    """A convex-hull .obj beside the visual asset, for convex collision."""
    from generators.collision import hull_file

    return hull_file(asset.vertices, asset.faces, asset.visual_path.with_suffix(".hull.obj"))


def scene_boxes(layout: Layout, catalog: Catalog) -> list:
    """The bin's or tote's static boxes, colored from its colored scan where the catalogue's models folder
    holds one (bins.scan_colors)."""
    boxes = bins.tote_boxes() if layout.environment == "tote" else bins.shelf_bin_boxes(layout.bin_id)
    scan = catalog.bin_model_path(layout.bin_id if layout.environment == "shelf" else "tote")
    if scan is None or not Path(scan).is_file():
        return boxes
    points, colors = _bin_scan(str(scan))
    return bins.scan_colors(boxes, points, colors, layout.environment, layout.bin_id)


@functools.lru_cache(maxsize=16)
def _bin_scan(path: str):
    from shelftote.meshing import read_scan

    points, colors = read_scan(path)
    return np.asarray(points), np.asarray(colors)


def build_and_settle(layout: Layout, assets: dict[int, ObjectAsset], catalog: Catalog, settle_s: float = 2.5,
                     lighting: bool = True, boxes: list | None = None):
    """Build the SAPIEN scene, drop the objects, step until still. Returns (sapien scene, [(entity, obj_id)]).
    `boxes`: the bin's static boxes, if the caller has them already (else scene_boxes)."""
    import sapien
    import trimesh

    scene = sapien.Scene()
    scene.set_timestep(PHYSICS_STEP_S)
    L = layout.light if lighting else {"ambient": 0.4, "dir": [0.3, 0.2, -1.0], "intensity": 0.8,
                                       "point": [-0.1, 0.0, 0.5]}
    scene.set_ambient_light([L["ambient"]] * 3)
    scene.add_directional_light(L["dir"], [L["intensity"]] * 3)
    scene.add_point_light(L["point"], [0.6, 0.6, 0.6])
    if boxes is None:
        boxes = scene_boxes(layout, catalog)
    for bx in boxes:
        b = scene.create_actor_builder()
        b.add_box_collision(half_size=bx.half)
        b.add_box_visual(half_size=bx.half, material=sapien.render.RenderMaterial(base_color=bx.color, roughness=0.8))
        if bx.texture is not None:  # the scan's texture on a rectangle just inside the inner face
            b.add_visual_from_file(str(face_asset(bx)), pose=sapien.Pose(-np.asarray(bx.center, np.float64)))
        b.build_static(name=f"bin-{bx.name}").set_pose(sapien.Pose(bx.center))
    if layout.environment == "shelf":
        # a collision-only pane across the open front (no visual: the cameras see through it), so that dropped
        # objects settle in the bin instead of bouncing out towards the robot
        d, w, h = bins.BIN_SIZE_M[layout.bin_id]
        b = scene.create_actor_builder()
        b.add_box_collision(half_size=(bins.SLAB_M / 2, w / 2 + bins.WALL_M, h / 2))
        b.build_static(name="bin-front-pane").set_pose(sapien.Pose([-bins.SLAB_M / 2, 0, h / 2]))
    actors = []
    redrop = np.random.default_rng(np.random.SeedSequence([layout.seed, layout.index, 13]))
    # leaning books first (they are placed, not dropped), then one drop at a time, each settling 0.4 s
    order = sorted(range(len(layout.placements)), key=lambda k: not layout.placements[k].leaning)
    for k in order:
        pl = layout.placements[k]
        a, obj = assets[pl.obj_id], catalog.by_id(pl.obj_id)
        vol = trimesh.Trimesh(a.vertices, a.faces, process=False).convex_hull.volume
        density = obj.mass_kg / max(vol, 1e-6)
        b = scene.create_actor_builder()
        if a.collision == "box":
            b.add_box_collision(half_size=a.half_size, density=density)
        elif a.collision == "sphere":
            b.add_sphere_collision(radius=max(a.half_size), density=density)
        else:
            b.add_convex_collision_from_file(str(_collision_file(a)), density=density)
        b.add_visual_from_file(str(a.visual_path))
        e = b.build(name=f"obj-{k}-{a.name}")
        e.set_pose(sapien_pose(pl.pose))
        actors.append((e, pl.obj_id))
        for attempt in range(4):
            for _ in range(96):
                scene.step()
            if attempt == 3 or _inside(e.get_pose().to_transformation_matrix(), layout.environment, layout.bin_id):
                break
            # it bounced out (the shelf bin's front is open): drop it again from a new spot
            T = np.array(pl.pose, dtype=np.float64)
            (x0, x1), (y0, y1), _ = bins.interior(layout.environment, layout.bin_id)
            T[0, 3] = redrop.uniform(x0 + 0.25 * (x1 - x0), x0 + 0.75 * (x1 - x0))
            T[1, 3] = redrop.uniform(y0 + 0.25 * (y1 - y0), y0 + 0.75 * (y1 - y0))
            e.set_pose(sapien_pose(T))
            rb = e.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
            rb.set_linear_velocity([0, 0, 0])
            rb.set_angular_velocity([0, 0, 0])
    actors = [actors[order.index(k)] for k in range(len(order))]  # back in placement order
    steps = int(settle_s * 240)
    for i in range(0, steps, 24):
        for _ in range(24):
            scene.step()
        if i >= 240 and all(_still(e) for e, _ in actors):
            break
    return scene, actors


def _still(entity) -> bool:
    import sapien

    rb = entity.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
    return float(np.linalg.norm(rb.linear_velocity)) < 2e-3 and float(np.linalg.norm(rb.angular_velocity)) < 2e-2


def _inside(T: np.ndarray, environment: str, bin_id: str) -> bool:
    (x0, x1), (y0, y1), h = bins.interior(environment, bin_id)
    x, y, z = T[:3, 3]
    return x0 - 0.01 <= x <= x1 + 0.01 and y0 - 0.01 <= y <= y1 + 0.01 and -0.01 <= z <= h


def render_scene(layout: Layout, scene_id: int, seed: int, catalog: Catalog, assets: dict[int, ObjectAsset],
                 sensor: SensorConfig, venue: str = "synthetic", split: str = "test",
                 views: list[np.ndarray] | None = None, exposure_gain_fixed: float | None = None) -> Scene:
    """Everything for one scene: physics, rendering, labels, sensor model. `views`: true camera-to-bin poses
    (OpenCV axes) instead of the system's grid (cameras.shelf_views / tote_views). `exposure_gain_fixed`: with
    `sensor.auto_exposure`, the color camera's exposure locked at this gain (another scene's
    `extra["color_exposure"]["gain"]`) instead of metered on this scene."""
    from .warm import keep_warm

    keep_warm()
    boxes = scene_boxes(layout, catalog)
    scene, actors = build_and_settle(layout, assets, catalog, lighting=sensor.lighting, boxes=boxes)
    kept, dropped = [], []
    for e, oid in actors:
        T = e.get_pose().to_transformation_matrix().astype(np.float64)
        if _inside(T, layout.environment, layout.bin_id):
            kept.append((e, oid, T))
        else:
            dropped.append(oid)
            scene.remove_entity(e)
    intr = REALSENSE
    # two cameras, so that view k+1 renders (take_picture only submits) while view k is labelled
    cams = []
    for c in range(2):
        cams.append(add_camera(scene, f"cam{c}", intr))
    # and, for registered depth, the sensor's own depth camera beside each: geometry only (SAPIEN's "trivial"
    # shader: positions and actor ids, no lighting), a small fraction of a color render
    dcams = [add_camera(scene, f"depthcam{c}", REALSENSE_DEPTH, shader="trivial") for c in range(2)] \
        if sensor.registered else []
    if views is None:
        views = tote_views() if layout.environment == "tote" else shelf_views()

    def submit(k: int) -> None:
        set_view(cams[k % 2], views[k])
        if dcams:
            set_view(dcams[k % 2], views[k] @ DEPTH_TO_COLOR)
        scene.update_render()
        cams[k % 2].take_picture()
        if dcams:
            dcams[k % 2].take_picture()

    submit(0)
    rng = np.random.default_rng(np.random.SeedSequence([seed, layout.index, 11]))
    recorded = recorded_poses(views, rng, sensor)
    kept_ids = [e.per_scene_id for e, _, _ in kept]
    # instance index (-1 = none) + 1 -> object id, for the label image in one lookup
    label_of = np.array([0] + [oid for _, oid, _ in kept], np.uint8)
    no_depth = np.array([catalog.by_id(oid).is_("no_depth") for _, oid, _ in kept], bool)
    surface = {f"bin-{bx.name}": bx.surface for bx in boxes}
    # per_scene_id -> 1 no depth (a no_depth product, black foam), 2 specular metal, 0 anything else
    surface_of = np.zeros(max([e.per_scene_id for e in scene.entities], default=0) + 1, np.uint8)
    surface_of[[e.per_scene_id for (e, _, _), nd_ in zip(kept, no_depth) if nd_]] = 1
    for e in scene.entities:
        surface_of[e.per_scene_id] = {"foam": 1, "metal": 2}.get(surface.get(e.name), surface_of[e.per_scene_id])
    frames = []
    full_px = np.zeros((len(views), len(kept)))
    vis_px = np.zeros((len(views), len(kept)))
    for k, (T_true, T_rec) in enumerate(zip(views, recorded)):
        cam = cams[k % 2]
        # with registered depth the color camera's normals are not needed (the depth camera's points give them)
        raw = fetch_pictures(cam, ("Color", "DepthLinear", "Segmentation") if dcams else FETCHED)
        dpic = fetch_depth_picture(dcams[k % 2]) if dcams else None
        if k + 1 < len(views):
            submit(k + 1)  # converting view k overlaps rendering view k + 1
        pic = convert_pictures(raw)
        color, depth_clean = pic["color"], pic["depth"]
        inst = instance_map(pic["seg"], kept_ids)
        w2c, view = inv(T_true), Frame(k, intr, T_true)
        masks = {}
        for i, (_, oid, T_obj) in enumerate(kept):
            vis = inst == i
            a = assets[oid]
            full = silhouette(a.vertices, a.faces, w2c @ T_obj, view, a.convex, a.closed) | vis
            masks[i] = (full, vis)
            full_px[k, i], vis_px[k, i] = np.count_nonzero(full), np.count_nonzero(vis)
        label = np.take(label_of, inst + 1)
        if dpic is not None:
            depth = sensor_depth(dpic, surface_of, rng, sensor)
        else:
            nd = np.isin(inst, np.flatnonzero(no_depth)) if no_depth.any() else None
            depth = apply_depth_model(depth_clean, intr, nd, rng, sensor, view_cosine(raw["Normal"], intr, opengl=True))
        frames.append(Frame(k, intr, T_rec, color, depth, label, masks, cam_to_world_true=T_true,
                            depth_clean_source=depth_clean))
    exposure = None
    if sensor.auto_exposure and frames:  # one exposure for the scene's views (sensor.py)
        erng = np.random.default_rng(np.random.SeedSequence([seed, layout.index, 17]))
        target = sensor.exposure_target * float(np.exp(erng.normal(0.0, sensor.exposure_spread)))
        metered = exposure_gain_fixed is None
        gain = exposure_gain([fr.color for fr in frames], target) if metered else exposure_gain_fixed
        for fr in frames:
            fr.color_source = expose(fr.color, gain)
        # a locked gain was metered on another scene: this one's target does not describe it
        exposure = {"target_luminance": round(target, 3) if metered else None, "gain": round(gain, 5)}
    with np.errstate(invalid="ignore", divide="ignore"):
        occ_views = 1.0 - vis_px / full_px
    objects, visibility = [], []
    for i, (_, oid, T_obj) in enumerate(kept):
        seen = full_px[:, i] > 0
        occ = float(np.nanmean(occ_views[seen, i])) if seen.any() else 1.0
        objects.append(ObjectInstance(oid, catalog.by_id(oid).name, T_obj, occ))
        n_vis = int((vis_px[:, i] > 0).sum())
        visibility.append({"visible_views": n_vis, "fully_occluded": n_vis == 0})
    (x0, x1), (y0, y1), h = bins.interior(layout.environment, layout.bin_id)
    extra = {"source": {"generator": "shelftote", "seed": seed, "index": layout.index},
             "bin_to_world": np.eye(4).tolist(),
             # the free inside of the bin or tote, world frame: what a robot knows from its calibration
             "workspace": {"min": [x0, y0, 0.0], "max": [x1, y1, h]}, "object_visibility": visibility,
             # the empty bin's inner surfaces, written once per dataset by the generator (bins.background_points)
             "background_model": f"models/bins/{bins.background_name(layout.environment, layout.bin_id)}",
             "leaning": [pl.leaning for pl, (e, _) in zip(layout.placements, actors) if any(e is k[0] for k in kept)],
             "dropped_out_of_bin": dropped, "camera_poses": "recorded (perturbed)" if sensor.pose_error else "true",
             "color_exposure": exposure}
    return Scene(scene_id, layout.environment, layout.bin_id if layout.environment == "shelf" else "tote", venue,
                 objects, frames, name=f"synthetic/{layout.environment}/scene-{scene_id:06d}", split=split, extra=extra)


def sensor_depth(pic: dict, surface_of: np.ndarray, rng: np.random.Generator, sensor: SensorConfig) -> np.ndarray:
    """Registered sensor depth (color camera, m) from the depth camera's picture (`fetch_depth_picture`):
    the depth model applied in the depth camera, surfaces dropping out by material (`surface_of`: per actor
    id, 1 no depth, 2 specular metal), then re-projected into the color camera."""
    surf = np.take(surface_of, np.minimum(pic["seg"], len(surface_of) - 1))
    nd, metal = surf == 1, surf == 2
    cos = points_view_cosine(pic["points"])
    d = apply_depth_model(pic["depth"], REALSENSE_DEPTH, nd if nd.any() else None, rng, sensor, cos,
                          metal if metal.any() else None)
    return register_depth(d, REALSENSE_DEPTH, DEPTH_TO_COLOR, REALSENSE)


def load_assets(obj_ids, catalog: Catalog, use_scans: bool) -> dict[int, ObjectAsset]:
    return {oid: object_asset(catalog.by_id(oid), use_scan=use_scans) for oid in sorted(set(obj_ids))}
