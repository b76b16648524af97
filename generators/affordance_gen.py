"""The `affordance` generator: suction and parallel-jaw grasp labels from simulated trials, in the ARC 2017 layout.

Each scene is a tote with 1-8 products dropped by physics (the Shelf&Tote layout sampler), seen by two
RealSense-like cameras placed as the ARC 2017 system's over its bins (one each side along the long axis, 0.5 and
0.67 m up, tilted 30-45 degrees). Per scene:

- suction/: camera 0's color and depth (sensor model on) and the empty tote from the same camera, its
  intrinsics, and `label/NAME.png`: a disk of 5 px at each trial pixel, 128 where the trial succeeded and 0 where
  it failed, 255 elsewhere (sparse, like the original's brush strokes). Trials: `suction_trials` pixels, three
  quarters on objects and a quarter on the tote, each a seal check plus a lift-and-shake in physics
  (generators.affordance_trials).
- parallel-jaw/: the heightmap of both views (shelftote.heightmap, 2 mm pixels, 224x320 padded, the ARC
  layout), and `label/NAME-RR.png` for the 16 rotations: a trial at heightmap pixel (x, y) with rotation r
  (closing direction horizontal in the map turned by r x 22.5 degrees) is a 2 px disk at (x, y) turned into
  rotation r's frame, and into r + 8's (a parallel-jaw grasp is symmetric under a half turn).
- trials/NAME.json in each: every trial with its parameters and outcome (contact point, normal, seal reason,
  flatness, slip and tilt; grasp centre, angle, fingertip height, gap, lifted object), and the trial configs,
  so that labels can be re-derived with other brush sizes.

Scenes are numbered NAME = 6-digit index; `train-split.txt` and `test-split.txt` (every fifth scene is test)
are written in both folders at the end of a run, so readers see only complete scenes."""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

from shelftote import argtypes
from shelftote.protocol import Generator
from shelftote import images
from shelftote.catalog import Catalog
from shelftote.errors import InputError
from shelftote.heightmap import HeightmapSpec, heightmap, rotate_point, rotation_of

from . import executor
from .affordance_trials import (GripperConfig, SuctionConfig, World, grasp_physics, seal_check, suction_physics,
                                to_dict)
from .cameras import REALSENSE, look_at
from .sensor import SensorConfig, apply_depth_model, view_cosine

VERSION = 3  # what each version changed: docs/generators.md, "Versions"
N_ROT = 16
# heightmap frame: x along the tote's long side (world y), y = -world x; origin 0.3 / 0.2 m off the floor centre
HM_FROM_WORLD = np.array([[0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=np.float64)
HM_SPEC = HeightmapSpec(origin=(-0.3, -0.2, 0.0))


@dataclasses.dataclass(frozen=True)
class AffordanceConfig:
    scenes: int = 10
    seed: int = 0
    suction_trials: int = 40
    grasp_trials: int = 40
    suction: SuctionConfig = dataclasses.field(default_factory=SuctionConfig)
    gripper: GripperConfig = dataclasses.field(default_factory=GripperConfig)
    sensor: SensorConfig = dataclasses.field(default_factory=SensorConfig)

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def camera_poses(index: int, seed: int) -> list[np.ndarray]:
    """The two ARC-like views of scene `index` (tote frame), jittered by up to 2 cm per scene."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, index, 21]))
    j = rng.uniform(-0.02, 0.02, size=(2, 3))
    return [look_at(np.array([0.0, 0.34, 0.67]) + j[0], [0.0, 0.02, 0.05]),
            look_at(np.array([0.0, -0.44, 0.50]) + j[1], [0.0, -0.02, 0.05])]


def _capture(sapien_scene, views) -> list[dict]:
    """Color, clean depth, actor segmentation and camera-frame normals (OpenCV axes) per view."""
    from .pictures import add_camera, convert_pictures, fetch_pictures, set_view

    cam = add_camera(sapien_scene, "arc", REALSENSE)
    out = []
    for T in views:
        set_view(cam, T)
        sapien_scene.update_render()
        cam.take_picture()
        out.append(convert_pictures(fetch_pictures(cam), normals=True))
    sapien_scene.remove_entity(cam.entity)
    return out


def _paint(label: np.ndarray, x: float, y: float, radius: int, value: int) -> None:
    cv2.circle(label, (int(round(x)), int(round(y))), radius, int(value), -1)


def hm_pixel_to_world(row: int, col: int, spec: HeightmapSpec = HM_SPEC) -> np.ndarray:
    """The world (x, y) of padded heightmap pixel (row, col): the inverse of shelftote.heightmap's grid."""
    r_u, c_u = row - spec.pad_rows, col - spec.pad_cols
    r_g = spec.ny - 1 - r_u  # the map is flipped up-down
    hm = np.array([spec.origin[0] + (c_u + 1) * spec.pixel_m, spec.origin[1] + (r_g + 1) * spec.pixel_m, 0.0, 1.0])
    return (np.linalg.inv(HM_FROM_WORLD) @ hm)[:2]


def rotation_angle_world(r: int) -> float:
    """World angle of the closing direction of rotation r (horizontal in the map turned by r x 22.5 degrees):
    visual angle a = -r x 22.5 in the map; the map's rows are flipped, so the heightmap-frame angle is a."""
    a = np.deg2rad(-r * 360.0 / N_ROT)
    d = np.linalg.inv(HM_FROM_WORLD)[:3, :3] @ np.array([np.cos(a), np.sin(a), 0.0])
    return float(np.arctan2(d[1], d[0]))


def narrow_rotation(mask: np.ndarray) -> int:
    """The rotation (0-7) whose closing direction is the minor principal axis of a heightmap blob."""
    rr, cc = np.nonzero(mask)
    if len(rr) < 3:
        return 0
    cov = np.cov(np.stack([cc, rr]).astype(np.float64))
    w, v = np.linalg.eigh(cov)
    dc, dr = v[:, 0]  # (col, row) of the smallest eigenvalue's axis
    return rotation_of(np.degrees(np.arctan2(-dr, dc)), N_ROT)  # visual angle: image y points down


def pad_footprint_height(height: np.ndarray, row: int, col: int, r: int, cfg: GripperConfig,
                         pixel_m: float = HM_SPEC.pixel_m) -> float:
    """The highest heightmap point under the two open finger pads of a grasp at (row, col), rotation r."""
    a = np.deg2rad(-r * 360.0 / N_ROT)
    d = np.array([np.cos(a), -np.sin(a)])  # closing direction in (col, row) pixels
    n = np.array([-d[1], d[0]])
    half_open = (cfg.max_opening_m / 2 + cfg.pad_thickness_m / 2) / pixel_m
    hi = 0.0
    for side in (-1, 1):
        s = np.arange(-cfg.pad_thickness_m / 2, cfg.pad_thickness_m / 2 + 1e-9, pixel_m) / pixel_m
        w = np.arange(-cfg.pad_width_m / 2, cfg.pad_width_m / 2 + 1e-9, pixel_m) / pixel_m
        S, Wd = np.meshgrid(s, w)
        pts = np.array([col, row]) + (side * half_open + S.ravel())[:, None] * d + Wd.ravel()[:, None] * n
        c, rr = np.round(pts[:, 0]).astype(int), np.round(pts[:, 1]).astype(int)
        ok = (c >= 0) & (c < height.shape[1]) & (rr >= 0) & (rr < height.shape[0])
        if ok.any():
            hi = max(hi, float(height[rr[ok], c[ok]].max()))
    return hi


def fingertip_height(height: np.ndarray, row: int, col: int, r: int, cfg: GripperConfig) -> float:
    """Where the fingertips stop: down to `depth_fraction` of the way to the floor from the surface at the grasp
    point (at most `max_depth_m`), never into what lies under the open pads, never into the floor."""
    surface = float(height[row, col])
    target = surface - min(cfg.depth_fraction * surface, cfg.max_depth_m)
    return max(target, pad_footprint_height(height, row, col, r, cfg) + 0.003, 0.005)


def _world_points(cap: dict, cam_to_world: np.ndarray):
    from shelftote.geometry import depth_to_points
    from shelftote.transforms import apply

    pts, uv = depth_to_points(cap["depth"], REALSENSE)
    return apply(cam_to_world, pts), uv


def make_scene(cfg: AffordanceConfig, index: int) -> dict:
    """Everything for scene `index`: images, heightmap, trials and labels (a pure function of cfg and index)."""
    from .pictures import instance_map
    from .shelf_scene import Layout, build_and_settle, load_assets, sample_layout
    from .warm import keep_warm

    keep_warm()
    catalog = Catalog()
    clutter = ("1-3", "4-5", "6+")[index % 3]
    layout = sample_layout(index, cfg.seed, "tote", clutter, catalog, duplicate_p=0.2, lean_p=0.0)
    views = camera_poses(index, cfg.seed)
    empty, _ = build_and_settle(Layout(index, "tote", "tote", (), layout.light, cfg.seed), {}, catalog, settle_s=0.0,
                                lighting=cfg.sensor.lighting)
    bg = _capture(empty, views)
    assets = load_assets([p.obj_id for p in layout.placements], catalog, False)
    scene, actors = build_and_settle(layout, assets, catalog, lighting=cfg.sensor.lighting)
    caps = _capture(scene, views)
    world = World(scene, actors)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, index, 23]))
    sensor_depth = [apply_depth_model(c["depth"], REALSENSE, None, rng, cfg.sensor, view_cosine(c["normals"], REALSENSE))
                    for c in caps]
    bg_depth = [apply_depth_model(b["depth"], REALSENSE, None, rng, cfg.sensor, view_cosine(b["normals"], REALSENSE))
                for b in bg]

    # --- suction, camera 0 -----------------------------------------------------------------------------------
    cap, T0 = caps[0], views[0]
    owner = instance_map(cap["seg"], [e.per_scene_id for e, _ in actors])
    owner[cap["depth"] == 0] = -1
    pts_w, uv = _world_points(cap, T0)
    owner_pts = owner[uv[:, 1], uv[:, 0]]
    pix_index = np.full(cap["depth"].shape, -1, np.int64)
    pix_index[uv[:, 1], uv[:, 0]] = np.arange(len(uv))
    normals_w = cap["normals"] @ T0[:3, :3].T
    obj_px = np.argwhere((owner >= 0) & (cap["depth"] > 0))
    bg_px = np.argwhere((owner < 0) & (cap["depth"] > 0))
    n_obj = int(round(cfg.suction_trials * 0.75)) if len(obj_px) else 0
    picks = [obj_px[i] for i in rng.integers(0, len(obj_px), n_obj)] if n_obj else []
    picks += [bg_px[i] for i in rng.integers(0, len(bg_px), cfg.suction_trials - n_obj)] if len(bg_px) else []
    s_label = np.full(cap["depth"].shape, 255, np.uint8)
    s_trials = []
    for (v, u) in picks:
        k = pix_index[v, u]
        target = int(owner[v, u])
        contact, normal = pts_w[k], normals_w[v, u] / max(np.linalg.norm(normals_w[v, u]), 1e-9)
        porous = target >= 0 and catalog.by_id(actors[target][1]).is_("porous")
        near = np.abs(pts_w - contact).max(axis=1) < 0.03
        sealed, reason, flat = seal_check(pts_w[near], owner_pts[near], contact, normal, target, porous, cfg.suction)
        trial = {"pixel": [int(u), int(v)], "contact": contact.round(5).tolist(), "normal": normal.round(5).tolist(),
                 "object": actors[target][1] if target >= 0 else 0, "seal": reason,
                 "flatness_m": None if np.isnan(flat) else round(flat, 5)}
        if sealed:
            trial.update(suction_physics(world, target, contact, normal, cfg.suction))
        else:
            trial["success"] = False
        s_trials.append(trial)
        _paint(s_label, u, v, 5, 128 if trial["success"] else 0)

    # --- parallel-jaw, heightmap of both views ------------------------------------------------------------------
    hviews = [{"color": c["color"], "depth_m": d, "bg_color": b["color"], "bg_depth_m": bd, "intrinsics": REALSENSE,
               "cam_to_world": HM_FROM_WORLD @ T} for c, d, b, bd, T in zip(caps, sensor_depth, bg, bg_depth, views)]
    hm_color, hm_height = heightmap(hviews, HM_SPEC, fill_missing=True)
    H, W = hm_height.shape
    on_obj = np.argwhere(hm_height > 0.01)
    n_obj = int(round(cfg.grasp_trials * 0.85)) if len(on_obj) else 0
    cand = [tuple(on_obj[i]) for i in rng.integers(0, len(on_obj), n_obj)] if n_obj else []
    inside = np.argwhere(np.ones((H, W), bool)[HM_SPEC.pad_rows:H - HM_SPEC.pad_rows, HM_SPEC.pad_cols:W - HM_SPEC.pad_cols])
    cand += [(int(a + HM_SPEC.pad_rows), int(b + HM_SPEC.pad_cols))
             for a, b in (inside[i] for i in rng.integers(0, len(inside), cfg.grasp_trials - n_obj))]
    # half the trials on objects go near the middle of the object's heightmap blob, closing across its narrow
    # side (what a person labelling grasps would try first); the others at random pixels and rotations
    rots = rng.integers(0, N_ROT, len(cand))
    blobs, _ = ndimage.label(hm_height > 0.01)
    for k, (row, col) in enumerate(cand[:n_obj]):
        if k % 2 == 0 and blobs[row, col] > 0:
            blob = blobs == blobs[row, col]
            rr, cc = np.nonzero(blob)  # near the blob's middle, across its narrow side
            cand[k] = (int(np.clip(round(rr.mean() + rng.normal(0, 3)), 0, H - 1)),
                       int(np.clip(round(cc.mean() + rng.normal(0, 3)), 0, W - 1)))
            rots[k] = (narrow_rotation(blob) + 8 * int(rng.integers(0, 2))) % N_ROT
    g_label = np.full((N_ROT, H, W), 255, np.uint8)
    g_trials = []
    for (row, col), r in zip(cand, rots):
        xy = hm_pixel_to_world(row, col)
        tip_z = fingertip_height(hm_height, row, col, int(r), cfg.gripper)
        angle = rotation_angle_world(int(r))
        res = grasp_physics(world, xy, angle, tip_z, cfg.gripper)
        g_trials.append({"pixel": [int(col), int(row)], "rotation": int(r), "center": xy.round(5).tolist(),
                         "angle_rad": round(angle, 6), "tip_z": round(tip_z, 5), **res})
        for rr in (int(r) % 8, int(r) % 8 + 8):
            u, v = rotate_point(col, row, rr, (H, W), N_ROT)
            _paint(g_label[rr], u, v, 2, 128 if res["success"] else 0)
    return {"color": cap["color"], "depth": sensor_depth[0], "bg_color": bg[0]["color"], "bg_depth": bg_depth[0],
            "suction_label": s_label, "suction_trials": s_trials, "hm_color": hm_color, "hm_height": hm_height,
            "grasp_label": g_label, "grasp_trials": g_trials}


def _intrinsics_text(intr) -> str:
    return (f"{intr.fx:.8e}\t0.00000000e+00\t{intr.cx:.8e}\t\n0.00000000e+00\t{intr.fy:.8e}\t{intr.cy:.8e}\t\n"
            "0.00000000e+00\t0.00000000e+00\t1.00000000e+00\t\n")


def write_scene(cfg: AffordanceConfig, out: Path, index: int, r: dict) -> None:
    name = f"{index:06d}"
    meta = {"index": index, "seed": cfg.seed, "suction": to_dict(cfg.suction), "gripper": to_dict(cfg.gripper)}

    def js(obj):
        return lambda p: p.write_text(json.dumps(obj, indent=1, sort_keys=True) + "\n")

    files = {
        f"suction/color-input/{name}.png": lambda p: images.write_color(p, r["color"]),
        f"suction/depth-input/{name}.png": lambda p: images.write_png(p, images.encode_deci_mm(r["depth"])),
        f"suction/color-background/{name}.png": lambda p: images.write_color(p, r["bg_color"]),
        f"suction/depth-background/{name}.png": lambda p: images.write_png(p, images.encode_deci_mm(r["bg_depth"])),
        f"suction/camera-intrinsics/{name}.txt": lambda p: p.write_text(_intrinsics_text(REALSENSE)),
        f"suction/trials/{name}.json": js({**meta, "trials": r["suction_trials"]}),
        f"parallel-jaw/heightmap-color/{name}.png": lambda p: images.write_color(p, r["hm_color"]),
        f"parallel-jaw/heightmap-depth/{name}.png": lambda p: images.write_png(p, images.encode_deci_mm(r["hm_height"])),
        f"parallel-jaw/trials/{name}.json": js({**meta, "trials": r["grasp_trials"]}),
    }
    for k in range(N_ROT):
        files[f"parallel-jaw/label/{name}-{k:02d}.png"] = functools.partial(images.write_png, img=r["grasp_label"][k])
    files[f"suction/label/{name}.png"] = lambda p: images.write_png(p, r["suction_label"])
    executor.write_files_atomically(out, index, files)


def generate_one(cfg: AffordanceConfig, out: Path, index: int) -> None:
    write_scene(cfg, out, index, make_scene(cfg, index))


def write_splits(out: Path, scenes: int) -> None:
    from shelftote.atomic import atomic_file

    done = [i for i in range(scenes) if executor.files_done(out, i)]
    test = [i for i in done if i % 5 == 4]  # every fifth scene, as the original's split
    if not test and len(done) >= 2:  # a small run (under 5 scenes) still gets a test split: its last scene
        test = done[-1:]
    for sub in ("suction", "parallel-jaw"):
        for split, sel in (("train", [i for i in done if i not in test]), ("test", test)):
            with atomic_file(out / sub / f"{split}-split.txt") as f:
                f.write("".join(f"{i:06d}\n" for i in sel))


def generate(cfg: AffordanceConfig, out, workers: int = 1, backend: str = "local", ray_address=None,
             overwrite: bool = False) -> dict:
    from .shelftote_gen import init_worker

    out = Path(out)
    executor.prepare(out, {"generator": "affordance", "version": VERSION, "config": cfg.to_json()}, overwrite)
    todo = [i for i in range(cfg.scenes) if not executor.files_done(out, i)]
    wall = executor.run(functools.partial(generate_one, cfg, out), todo, workers, backend, ray_address,
                        initializer=init_worker, frames_per_scene=4)
    write_splits(out, cfg.scenes)
    return {"scenes": cfg.scenes, "generated": len(todo), "wall_s": wall, "out": str(out)}


def config_from(path: str | None, overrides: dict) -> AffordanceConfig:
    raw = executor.read_config(path, overrides)
    sub = {"suction": SuctionConfig, "gripper": GripperConfig, "sensor": SensorConfig}
    known = {f.name for f in dataclasses.fields(AffordanceConfig)}
    for k in sorted(raw):
        if k not in known:
            raise InputError(path, f"unknown config key {k!r} (known: {', '.join(sorted(known))})")
    executor.check_types(path, AffordanceConfig(), {k: v for k, v in raw.items() if k not in sub})
    for k, cls in sub.items():
        val = raw.get(k) or {}
        names = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(val, dict) or set(val) - names:
            raise InputError(path, f"{k}: unknown keys {sorted(set(val) - names)} (known: {', '.join(sorted(names))})")
        executor.check_types(path, cls(), val, f"{k}.")
        raw[k] = cls(**val)
    cfg = AffordanceConfig(**raw)
    if not cfg.sensor.registered:  # the ARC layout's depth is in the color camera's frame, as the original's
        raise InputError(path, "sensor.registered: false is not supported by the affordance generator (its depth "
                               "images are registered to color, as the ARC 2017 sets' are)")
    if cfg.scenes < 0 or cfg.suction_trials < 0 or cfg.grasp_trials < 0:
        raise InputError(path, "scenes and trial counts must be >= 0")
    return cfg


class AffordanceGenerator(Generator):
    """Suction and parallel-jaw labels from physics trials, in the ARC 2017 layout."""

    summary = "suction and parallel-jaw grasp labels from simulated trials (ARC 2017 layout, heightmaps)"
    needs_render = True

    @staticmethod
    def describe() -> str:
        return (__doc__ or "").strip() + ("\n\nOptions: --scenes N --seed S --out DIR [--suction-trials N] "
                                          "[--grasp-trials N] [--workers K] [--backend local|ray] [--config FILE.yaml]"
                                          "\n\nThe config (YAML for --config; these are the defaults):\n\n"
                                          + executor.config_yaml(AffordanceConfig()))

    @staticmethod
    def parse(argv: list[str]):
        """The arguments and config checked; returns the generation to run (nothing rendered yet)."""
        p = argparse.ArgumentParser(prog="generators run affordance")
        p.add_argument("--scenes", type=argtypes.count, help="bin scenes to generate (default: the config's)")
        p.add_argument("--seed", type=argtypes.seed, help="same seed, same bytes (default: the config's)")
        executor.add_run_options(p)
        p.add_argument("--suction-trials", type=argtypes.nonneg,
                       help="physics trials of suction per scene (labelled pixels)")
        p.add_argument("--grasp-trials", type=argtypes.nonneg, help="physics trials of parallel-jaw grasps per scene")
        p.add_argument("--config", help="YAML file with config keys (see `generators describe affordance`)")
        a = p.parse_args(argv)
        cfg = config_from(a.config, {"scenes": a.scenes, "seed": a.seed, "suction_trials": a.suction_trials,
                                     "grasp_trials": a.grasp_trials})
        return functools.partial(generate, cfg, a.out, a.workers, a.backend, a.ray_address, a.overwrite)
