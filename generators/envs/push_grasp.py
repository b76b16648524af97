"""`PushGrasp-v0`: the pushing-for-grasping tabletop of Zeng et al. (IROS 2018; thesis Chapter 4) in SAPIEN, with
ManiSkill's floating Panda gripper.

The world is the original simulator's frame (meters): a table whose top is z = 0 under the 0.448 m x 0.448 m
workspace x in [-0.724, -0.276], y in [-0.224, 0.224] (shelftote.vpg). A fixed 640x480 RGB-D camera looks straight
down at the workspace's centre from `camera_height_m` (intrinsics of the original's simulated camera, fx = fy =
618.62); no noise model by default (`sensor` switches shelftote's on). The observation is the 224 x 224 RGB-D
heightmap at 2 mm per pixel (`shelftote.heightmap`, the order-free rule: each cell's highest point; row = y,
column = x; heights above the table, 0 where nothing is seen): {"color": 224x224x3 uint8, "depth": 224x224
float32 m}.

Actions: (primitive, rotation, y, x): primitive 0 = push, 1 = grasp; rotation r in 0-15, the direction
(cos t, sin t) in the workspace's x, y with t = r x 22.5 degrees (in the heightmap, which rows y, the direction
appears turned by -t; `heightmap.rotate(img, r)` makes it horizontal); (y, x) a heightmap pixel.
- Push: the closed gripper's tip goes down beside the pixel's 3D point, to `push_clearance_m` above the highest
  point within the finger width around it (so that it does not start on top of an object: the original's
  "safe" height), and moves `push_length_m` straight along the direction (stopped at the workspace's edge).
- Grasp: the open gripper comes down centred on the pixel, the fingers closing along the direction, its
  fingertips `grasp_depth_m` below the surface there (never below `grasp_floor_m`, 1 cm above the table: our
  choice; the original's code goes 4 cm down with a floor at 2 cm for its tool point, which need not be the
  fingertips), in a guarded descent that stops on the first contact (generators.envs.gripper); it closes with
  `grip_force_n` per finger at the RG2's speed and lifts 10 cm. Success: the fingers stopped more than 2 mm apart
  (an object between them); the object that rose with the gripper is then taken out of the scene, as the original
  drops it.

After each action the scene settles and is observed again. Reward as the thesis: 1 for a successful grasp, 0.5 for
a push that changed the scene (`push_reward`), else 0. Change: more than `change_px` heightmap pixels whose height
changed by more than `change_min_m` (and less than 30 cm), or a successful grasp (the original's change
detection). A run ends (terminated) when the workspace is clear (fewer than `empty_px` pixels above 2 cm) or when
the pushes and grasps without change since their last change add up to more than `max_no_change` (the original's
no_change_count; about 10 consecutive actions without change).

Scenes: random drops of `n_objects` toy blocks (the 8 meshes of the original, shelftote.vpg.BLOCK_MESHES, from the
vpg2018 download, or where it is not there re-made from their dimensions, generators.envs.blocks; colors in the
original's palette's order) from 15 cm at random positions at least 10 cm inside the workspace's edges and random
orientations, a block that comes to rest outside the workspace (knocked out by those it fell on) dropped again
until every block lies inside (`info["redrops"]` after reset says how many drops were repeated); or a test case
file (`options={"case": path}`), its objects placed as the original placed them, each shifted in the table's plane
by up to `case_jitter_m` and turned about the vertical by up to `case_jitter_deg`, drawn from the reset seed (the
original's runs of a case varied because V-REP's physics did; ours is deterministic, so without the jitter a case's
runs would be copies of each other; 0 and 0 place the case exactly as written). Collision shapes: the blocks'
convex parts (CoACD; one part for the convex blocks, five for 1.obj's groove). Same seed, same scene, same physics
(a fresh SAPIEN scene per reset, CPU PhysX)."""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from shelftote import vpg
from shelftote.camera import Intrinsics
from shelftote.constants import N_ROTATIONS
from shelftote.errors import InputError

from . import tabletop
from .tabletop import Tabletop

try:
    import gymnasium
    _Env = gymnasium.Env
except ImportError:  # the environment needs the `sim` extra; the class stays importable for its docs
    gymnasium = None
    _Env = object


@dataclass(frozen=True)
class PushGraspConfig:
    n_objects: int = 10
    push_length_m: float = 0.10
    push_clearance_m: float = 0.005
    push_speed_m_s: float = 0.25
    grasp_depth_m: float = 0.03
    grasp_floor_m: float = 0.01  # the fingertips never go lower than this above the table
    grip_force_n: float = 20.0  # per finger (generators.envs.gripper: the RG2's)
    max_opening_m: float = 0.085  # the original's RG2 gripper
    finger_speed_m_s: float = 0.11
    descent_force_n: float = 10.0
    lift_m: float = 0.10
    change_px: int = 300  # tau: the original's change threshold, in heightmap pixels
    change_min_m: float = 0.01
    empty_px: int = 10  # the original's test-time emptiness threshold (300 in training)
    empty_height_m: float = 0.02
    max_no_change: int = vpg.MAX_NO_CHANGE
    push_reward: float = 0.5
    density_kg_m3: float = 500.0
    camera_height_m: float = 0.7
    sensor: bool = False
    settle_s: float = 1.5
    case_jitter_m: float = 0.001  # a test case's blocks shifted in x and y by up to this much, per reset seed
    case_jitter_deg: float = 1.0  # ... and turned about the vertical by up to this much
    max_redrops: int = 100  # random scenes: blocks that came to rest outside the workspace, dropped again

    def to_json(self) -> dict:
        return {**asdict(self), "version": ENV_VERSION}


ENV_VERSION = 2  # what each version changed: docs/tasks/push-grasp.md, "Environment versions"
INTRINSICS = Intrinsics(618.62, 618.62, 319.5, 239.5, 640, 480)
TABLE_HALF_M = (0.5, 0.5, 0.05)


def heightmap_spec():
    return tabletop.heightmap_spec(vpg.WORKSPACE_M, vpg.PIXEL_M)


def pixel_to_world(y: float, x: float) -> tuple[float, float]:
    return tabletop.pixel_to_world(vpg.WORKSPACE_M, vpg.PIXEL_M, y, x)


def world_to_pixel(px: float, py: float) -> tuple[int, int]:
    return tabletop.world_to_pixel(vpg.WORKSPACE_M, vpg.PIXEL_M, px, py)


def doctor_check() -> tuple[str, str, str]:
    """`shelftote doctor`'s row on the blocks PushGrasp-v0 is made of (entry-point group shelftote.checks)."""
    d = PushGraspEnv._blocks_folder(None)
    if d is None:
        return ("vpg2018 blocks", "made", "not downloaded: PushGrasp-v0's random scenes use the blocks re-made from "
                                          "their dimensions; `shelftote download vpg2018` for the originals and the "
                                          "11 test cases")
    missing = [m for m in vpg.BLOCK_MESHES if not (d / m).is_file()]
    return ("vpg2018 blocks", "missing" if missing else "files",
            f"{d}" + (f": {', '.join(missing)} missing" if missing else ""))


class PushGraspEnv(Tabletop, _Env):
    """See the module doc. `reset(seed, options={"case": path} | {"n_objects": N} | {"objects": [{"mesh", "pose",
    "color"}]})`, `step((primitive, rotation, y, x))`. The block meshes: those in `blocks_dir`, else in
    $SHELFTOTE_VPG_DATA or the vpg2018 download; where neither is there, or with `made_blocks`, the blocks re-made
    in code (generators.envs.blocks); `blocks()` says which."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}
    Config = PushGraspConfig
    workspace = vpg.WORKSPACE_M
    pixel_m = vpg.PIXEL_M
    intrinsics = INTRINSICS
    table_half = TABLE_HALF_M
    collision_cache = "vpg-collision"

    def __init__(self, config: PushGraspConfig | None = None, blocks_dir: str | Path | None = None,
                 render_mode: str | None = None, made_blocks: bool = False):
        self.cfg = config or PushGraspConfig()
        self.render_mode = self._check_render_mode(render_mode)
        self.rng = None
        if made_blocks and blocks_dir:
            raise InputError(None, "made_blocks and blocks_dir name two block sets; give one")
        self.blocks_dir = None if made_blocks else self._blocks_folder(blocks_dir)
        self._meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.scene = None
        self.objects: list = []
        self.case = None
        # counted over the environment's life (benchmarks/push_grasp_speed.py)
        self.physics_steps, self.physics_s = 0, 0.0
        if gymnasium is not None:
            from gymnasium import spaces

            S = vpg.HEIGHTMAP_SIZE
            self.observation_space = spaces.Dict({"color": spaces.Box(0, 255, (S, S, 3), np.uint8),
                                                  "depth": spaces.Box(0.0, 0.4, (S, S), np.float32)})
            self.action_space = spaces.MultiDiscrete([2, N_ROTATIONS, S, S])

    # --- scene ------------------------------------------------------------------------------------------------

    @staticmethod
    def _blocks_folder(blocks_dir) -> Path | None:
        """The folder of the block meshes: `blocks_dir`, else $SHELFTOTE_VPG_DATA's or the vpg2018 download's;
        None (the blocks re-made in code, generators.envs.blocks) where no folder was named and nothing is
        downloaded."""
        if blocks_dir:
            return Path(blocks_dir)
        d = vpg.data_dir() / "blocks"
        if os.environ.get("SHELFTOTE_VPG_DATA") or any(d.glob("*.obj")):
            return d
        return None

    def _mesh(self, name: str):
        if name not in self._meshes:
            if self.blocks_dir is None:
                from .blocks import block_mesh

                self._meshes[name] = block_mesh(name)
                return self._meshes[name]
            import trimesh

            p = self.blocks_dir / name
            if not p.is_file():
                raise InputError(p, "block mesh not found (shelftote download vpg2018, or set SHELFTOTE_VPG_DATA)")
            m = trimesh.load(p, process=False, force="mesh")
            self._meshes[name] = (np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64))
        return self._meshes[name]

    def blocks(self) -> dict:
        """Which block meshes the scenes are made of: {"source": "files" (the meshes in `blocks_dir`) or "made"
        (generators.envs.blocks), "sha256": over the 8 meshes' vertices and faces as loaded}."""
        import hashlib

        h = hashlib.sha256()
        for name in vpg.BLOCK_MESHES:
            v, f = self._mesh(name)
            h.update(name.encode() + np.ascontiguousarray(v, "<f8").tobytes()
                     + np.ascontiguousarray(f, "<i8").tobytes())
        return {"source": "made" if self.blocks_dir is None else "files", "sha256": h.hexdigest()}

    def environment(self) -> dict:
        """What a log or a trained policy records of the environment: its configuration, version and blocks."""
        return {**self.cfg.to_json(), "blocks": self.blocks()}

    def _add_block(self, mesh: str, pose: np.ndarray, color) -> None:
        v, f = self._mesh(mesh)
        visual = None if self.blocks_dir is None else str(self.blocks_dir / mesh)
        e = self._build_object(f"block-{len(self.objects)}-{mesh}", v, f, visual, pose, color,
                               self.cfg.density_kg_m3)
        self.objects.append(e)
        self.kinds.append((mesh, tuple(float(c) for c in color)))
        self.placed.append(np.asarray(pose, dtype=np.float64))

    def _initialize_episode(self, options: dict) -> dict:
        """The blocks: placed as given, as a hand-made case, or dropped at random (every one inside the workspace,
        re-dropped until so); the no-change counters reset."""
        self.objects, self.kinds, self.placed = [], [], []
        self.redrops = 0
        self.case = options.get("case")
        if options.get("objects") is not None:  # placed as given: [{"mesh", "pose" 4x4, "color"}] (as `snapshot`)
            for o in options["objects"]:
                self._add_block(o["mesh"], np.asarray(o["pose"], np.float64), o.get("color", (0.5, 0.5, 0.5)))
            self._settle(0.5)
            self._settle(self.cfg.settle_s)
        elif self.case is not None:
            for obj in vpg.read_test_case(self.case):
                self._add_block(obj.mesh, self._jitter(vpg.mesh_to_world(obj)), obj.color)
            self._settle(0.5)
            self._settle(self.cfg.settle_s)
        else:
            n = int(options.get("n_objects", self.cfg.n_objects))
            if n < 1:
                raise InputError(None, f"n_objects must be at least 1, got {n}")
            self.redrops = self._drop_random(n)  # settled, and every block inside
        self.no_change = [0, 0]
        self.steps = 0
        return {**self._info(), "redrops": self.redrops}

    def _drop_random(self, n: int) -> int:
        """Drop `n` random blocks (module doc); a block that comes to rest outside the workspace (thrown out by
        the blocks it fell on) is taken out and dropped again from a new random pose, until every block lies
        inside (at most `max_redrops` in all, then an error). Returns how many drops were repeated."""
        from scipy.spatial.transform import Rotation

        (x0, x1), (y0, y1), _ = vpg.WORKSPACE_M
        queue = []
        for k in range(n):
            queue.append((vpg.BLOCK_MESHES[int(self.rng.integers(len(vpg.BLOCK_MESHES)))],
                          np.array(vpg.PALETTE[k % len(vpg.PALETTE)]) / 255.0))
        redrops = 0
        while queue:
            mesh, color = queue.pop(0)
            T = np.eye(4)
            T[:3, :3] = Rotation.from_euler("xyz", self.rng.uniform(0, 2 * np.pi, 3)).as_matrix()
            T[:3, 3] = [self.rng.uniform(x0 + 0.1, x1 - 0.1), self.rng.uniform(y0 + 0.1, y1 - 0.1), 0.15]
            self._add_block(mesh, T, color)
            self._settle(0.4)
            out = self._take_out_outside()  # the block just dropped, or ones it knocked out: dropped again
            queue[:0] = out
            redrops += len(out)
            if redrops > self.cfg.max_redrops:
                raise InputError(None, f"{n} blocks do not fit the workspace: {redrops} drops repeated")
            if not queue:  # all dropped: at rest, every one still inside?
                self._settle(self.cfg.settle_s)
                queue = self._take_out_outside()[::-1]  # the last in the scene dropped first
                redrops += len(queue)
        return redrops

    def _take_out_outside(self) -> list:
        """Remove the blocks that lie outside the workspace; returns their (mesh, color), in scene order."""
        out = []
        for i in reversed([i for i, e in enumerate(self.objects) if not self._inside(e)]):
            self.scene.remove_entity(self.objects.pop(i))
            m, c = self.kinds.pop(i)
            self.placed.pop(i)
            out.insert(0, (m, np.asarray(c)))
        return out

    def _inside(self, e) -> bool:
        """Whether a block's whole footprint lies inside the workspace (its centre at least, and its vertices)."""
        (x0, x1), (y0, y1), _ = vpg.WORKSPACE_M
        name = e.get_name().split("-", 2)[-1]
        v, _ = self._mesh(name)
        T = e.get_pose().to_transformation_matrix()
        w = v @ T[:3, :3].T + T[:3, 3]
        return bool(w[:, 0].min() >= x0 and w[:, 0].max() <= x1 and w[:, 1].min() >= y0 and w[:, 1].max() <= y1
                    and w[:, 2].min() > -0.01)

    def _jitter(self, pose: np.ndarray) -> np.ndarray:
        """`pose` moved in the table's plane by uniform draws of up to `case_jitter_m` in x and y and turned about
        the vertical through its origin by up to `case_jitter_deg` (drawn from the reset seed's generator, 0 = the
        case as written)."""
        j, a = self.cfg.case_jitter_m, np.deg2rad(self.cfg.case_jitter_deg)
        dx, dy, t = self.rng.uniform(-j, j), self.rng.uniform(-j, j), self.rng.uniform(-a, a)
        R = np.array([[np.cos(t), -np.sin(t), 0.0], [np.sin(t), np.cos(t), 0.0], [0.0, 0.0, 1.0]])
        out = pose.copy()
        out[:3, :3] = R @ pose[:3, :3]
        out[:3, 3] += [dx, dy, 0.0]
        return out

    def snapshot(self) -> dict:
        """The scene between two actions, as plain data: the objects left (mesh, color, pose), the no-change
        counters and the random state (`restore` rebuilds it; for resuming a training run)."""
        return {"objects": [{"mesh": m, "color": list(c), "pose": e.get_pose().to_transformation_matrix().tolist()}
                            for e, (m, c) in zip(self.objects, self.kinds)],
                "no_change": list(self.no_change), "steps": self.steps,
                "case": None if self.case is None else str(self.case),
                "rng": self.rng.bit_generator.state}

    def restore(self, snap: dict):
        """The scene of `snapshot` (the objects at their poses, at rest); returns (obs, info)."""
        self.rng = np.random.default_rng()
        self.rng.bit_generator.state = snap["rng"]
        self._load_scene()
        self.objects, self.kinds, self.placed = [], [], []
        self.case = snap.get("case")
        for o in snap["objects"]:
            self._add_block(o["mesh"], np.asarray(o["pose"], np.float64), o["color"])
        self.no_change, self.steps = list(snap["no_change"]), int(snap["steps"])
        self.obs = self._get_obs()
        return self.obs, self._info()

    def _info(self) -> dict:
        """The objects left, their poses, and how many of them no longer lie wholly inside the workspace (pushed
        or knocked out of it: a grasp cannot reach what the heightmap does not show)."""
        return {"objects_left": len(self.objects), "object_poses": [e.get_pose().to_transformation_matrix().tolist()
                                                                    for e in self.objects],
                "objects_outside": self.objects_outside()}

    def objects_outside(self) -> int:
        """How many of the objects left no longer lie wholly inside the workspace (`_inside`)."""
        return sum(not self._inside(e) for e in self.objects)

    # --- observation ------------------------------------------------------------------------------------------

    def push(self, rotation: int, y: int, x: int) -> None:
        cfg = self.cfg
        t = rotation * 2 * np.pi / N_ROTATIONS
        d = np.array([np.cos(t), np.sin(t)])
        p = np.array(pixel_to_world(y, x))
        half = int(round(0.01 / vpg.PIXEL_M))  # the finger width: 2 cm
        tip_z = max(self._surface(y, x, half) + cfg.push_clearance_m, cfg.push_clearance_m)
        (x0, x1), (y0, y1), _ = vpg.WORKSPACE_M
        end = np.array([np.clip(p[0] + d[0] * cfg.push_length_m, x0, x1),
                        np.clip(p[1] + d[1] * cfg.push_length_m, y0, y1)])
        length = float(np.linalg.norm(end - p))
        if length > 0:
            self.gripper().push(p, (end - p) / length, tip_z, length, cfg.push_speed_m_s)
        self._park()

    def grasp(self, rotation: int, y: int, x: int) -> bool:
        t = rotation * 2 * np.pi / N_ROTATIONS
        tip_z = max(self._surface(y, x) - self.cfg.grasp_depth_m, self.cfg.grasp_floor_m)
        success, k, _ = self._top_down_grasp(np.array(pixel_to_world(y, x)), np.array([np.cos(t), np.sin(t)]), tip_z)
        if k is not None:  # take out the object between the fingers (the one that rose most)
            self.scene.remove_entity(self.objects.pop(k))
            self.kinds.pop(k)
        self._park()
        return success

    def ideal_grasp(self, k: int) -> tuple[int, int, int, int]:
        """A hand-placed grasp action of block k: at the centre of its footprint's smallest enclosing rectangle
        (the block's vertices seen from above), closing along whichever of the rectangle's two sides that fits
        the opening meets the taller faces at its two ends (the least of the two heights of the vertices within
        3 mm of each end; the narrower side on a tie), at the nearest of the 16 rotations: across the narrow side
        of a cuboid, along the flat ends of the dome-topped 7.obj. The calibration's grasp
        (benchmarks/calibration.py)."""
        import cv2

        v, _ = self._mesh(self.kinds[k][0])
        T = self.objects[k].get_pose().to_transformation_matrix()
        w = v @ T[:3, :3].T + T[:3, 3]
        (cx, cy), _, ang = cv2.minAreaRect(w[:, :2].astype(np.float32))
        u = np.array([np.cos(np.deg2rad(ang)), np.sin(np.deg2rad(ang))])
        best = None
        for d in (u, np.array([-u[1], u[0]])):
            along = (w[:, :2] - [cx, cy]) @ d
            width = float(along.max() - along.min())
            ends = [w[along > along.max() - 0.003, 2], w[along < along.min() + 0.003, 2]]
            face = min(float(e.max() - e.min()) for e in ends)
            key = (width <= self.cfg.max_opening_m - 0.005, round(face, 3), -width)
            if best is None or key > best[0]:
                best = (key, d)
        d = best[1]
        t = np.arctan2(d[1], d[0]) % np.pi
        return (1, int(round(t / (np.pi / 8))) % 8, *world_to_pixel(cx, cy))

    # --- step ---------------------------------------------------------------------------------------------------

    def step(self, action):
        primitive, rotation, y, x = (int(v) for v in action)
        S = vpg.HEIGHTMAP_SIZE
        if primitive not in (0, 1) or not 0 <= rotation < N_ROTATIONS or not (0 <= y < S and 0 <= x < S):
            raise InputError(None, f"action must be (0 push | 1 grasp, rotation 0-15, y 0-223, x 0-223), got {action}")
        before = self.obs["depth"]
        success = False
        if primitive == 0:
            self.push(rotation, y, x)
        else:
            success = self.grasp(rotation, y, x)
        self._settle(0.6)
        self.obs = self._get_obs()
        diff = np.abs(self.obs["depth"] - before)
        change_value = int(((diff > self.cfg.change_min_m) & (diff < 0.3)).sum())
        changed = change_value > self.cfg.change_px or success
        if changed:
            self.no_change[primitive] = 0
        else:
            self.no_change[primitive] += 1
        reward = 1.0 if success else (self.cfg.push_reward if primitive == 0 and changed else 0.0)
        self.steps += 1
        clear = int((self.obs["depth"] > self.cfg.empty_height_m).sum()) < self.cfg.empty_px
        stuck = sum(self.no_change) > self.cfg.max_no_change
        info = {"grasp_success": success, "changed": changed, "change_value": change_value, "clear": clear,
                "descent_stopped_on": self._gripper.stopped_on if self._gripper is not None else None,
                "stuck": stuck, **self._info()}
        return self.obs, reward, bool(clear or stuck), False, info

    def close(self) -> None:
        self.scene = None
