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
  fingertips `grasp_depth_m` below the surface there (never below 2 cm above the table); it closes with
  `grip_force_n` per finger and lifts 10 cm. Success: the fingers stopped more than 2 mm apart (an object
  between them); the object that rose with the gripper is then taken out of the scene, as the original drops it.

After each action the scene settles and is observed again. Reward as the thesis: 1 for a successful grasp, 0.5 for
a push that changed the scene (`push_reward`), else 0. Change: more than `change_px` heightmap pixels whose height
changed by more than `change_min_m` (and less than 30 cm), or a successful grasp (the original's change
detection). A run ends (terminated) when the workspace is clear (fewer than `empty_px` pixels above 2 cm) or when
the pushes and grasps without change since their last change add up to more than `max_no_change` (the original's
no_change_count; about 10 consecutive actions without change).

Scenes: random drops of `n_objects` toy blocks (the 8 meshes of the original, shelftote.vpg.BLOCK_MESHES, colors
in the original's palette's order) from 15 cm at random positions at least 10 cm inside the workspace's edges and random
orientations; or a test case file (`options={"case": path}`), its objects placed as the original placed them.
Collision shapes: the blocks' convex parts (CoACD; one part for the convex blocks, five for 1.obj's groove). Same seed, same scene, same physics (a fresh SAPIEN scene per
reset, CPU PhysX)."""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from shelftote import vpg
from shelftote.camera import Intrinsics
from shelftote.constants import N_ROTATIONS, PHYSICS_STEP_S as DT
from shelftote.errors import InputError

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
    grip_force_n: float = 20.0
    max_opening_m: float = 0.085  # the original's RG2 gripper
    lift_m: float = 0.10
    change_px: int = 300  # tau: the original's change threshold, in heightmap pixels
    change_min_m: float = 0.01
    empty_px: int = 10  # the original's test-time emptiness threshold (300 in training)
    empty_height_m: float = 0.02
    max_no_change: int = 10
    push_reward: float = 0.5
    density_kg_m3: float = 500.0
    camera_height_m: float = 0.7
    sensor: bool = False
    settle_s: float = 1.5

    def to_json(self) -> dict:
        return asdict(self)


INTRINSICS = Intrinsics(618.62, 618.62, 319.5, 239.5, 640, 480)
TABLE_HALF_M = (0.5, 0.5, 0.05)


def data_dir() -> Path:
    """The blocks and test cases: $SHELFTOTE_VPG_DATA, else the downloaded `vpg2018` dataset."""
    env = os.environ.get("SHELFTOTE_VPG_DATA")
    if env:
        return Path(env)
    from shelftote.paths import data_dir as root

    return root() / "vpg2018" / "raw"


def heightmap_spec():
    from shelftote.heightmap import HeightmapSpec

    (x0, _), (y0, _), (z0, _) = vpg.WORKSPACE_M
    return HeightmapSpec(origin=(x0, y0, z0), nx=vpg.HEIGHTMAP_SIZE, ny=vpg.HEIGHTMAP_SIZE, pixel_m=vpg.PIXEL_M,
                         max_height_m=0.3, pad_rows=0, pad_cols=0, min_component_px=0, flip=False)


def pixel_to_world(y: float, x: float) -> tuple[float, float]:
    """The workspace point at the centre of heightmap pixel (y, x) (the heightmap's cell j spans x0 + j * 2 mm
    +- 1 mm, shelftote.heightmap's round rule)."""
    (x0, _), (y0, _), _ = vpg.WORKSPACE_M
    return x0 + (x + 1) * vpg.PIXEL_M, y0 + (y + 1) * vpg.PIXEL_M


def world_to_pixel(px: float, py: float) -> tuple[int, int]:
    (x0, _), (y0, _), _ = vpg.WORKSPACE_M
    return int(round((py - y0) / vpg.PIXEL_M)) - 1, int(round((px - x0) / vpg.PIXEL_M)) - 1


class PushGraspEnv(_Env):
    """See the module doc. `reset(seed, options={"case": path} | {"n_objects": N} | {"objects": [{"mesh", "pose",
    "color"}]})`, `step((primitive, rotation, y, x))`."""

    metadata = {"render_modes": []}

    def __init__(self, config: PushGraspConfig | None = None, blocks_dir: str | Path | None = None):
        self.cfg = config or PushGraspConfig()
        self.blocks_dir = Path(blocks_dir) if blocks_dir else data_dir() / "blocks"
        self._meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.scene = None
        self.objects: list = []
        self.case = None
        self.physics_steps = 0  # counted over the environment's life (benchmarks/push_grasp_speed.py)
        if gymnasium is not None:
            from gymnasium import spaces

            S = vpg.HEIGHTMAP_SIZE
            self.observation_space = spaces.Dict({"color": spaces.Box(0, 255, (S, S, 3), np.uint8),
                                                  "depth": spaces.Box(0.0, 0.4, (S, S), np.float32)})
            self.action_space = spaces.MultiDiscrete([2, N_ROTATIONS, S, S])

    # --- scene ------------------------------------------------------------------------------------------------

    def _mesh(self, name: str):
        if name not in self._meshes:
            import trimesh

            p = self.blocks_dir / name
            if not p.is_file():
                raise InputError(p, "block mesh not found (shelftote download vpg2018, or set SHELFTOTE_VPG_DATA)")
            m = trimesh.load(p, process=False, force="mesh")
            self._meshes[name] = (np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64))
        return self._meshes[name]

    def _build(self):
        import sapien

        from generators.pictures import add_camera, set_view
        from generators.warm import keep_warm

        keep_warm()
        scene = sapien.Scene()
        scene.set_timestep(DT)
        scene.set_ambient_light([0.45] * 3)
        scene.add_directional_light([0.2, 0.3, -1.0], [0.7] * 3)
        b = scene.create_actor_builder()
        b.add_box_collision(half_size=TABLE_HALF_M)
        b.add_box_visual(half_size=TABLE_HALF_M, material=sapien.render.RenderMaterial(base_color=[0.35, 0.35, 0.38, 1],
                                                                                        roughness=0.9))
        (x0, x1), (y0, y1), _ = vpg.WORKSPACE_M
        b.build_static(name="table").set_pose(sapien.Pose([(x0 + x1) / 2, (y0 + y1) / 2, -TABLE_HALF_M[2]]))
        cam = add_camera(scene, "top", INTRINSICS)
        T = np.eye(4)
        T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking down: camera z = world -z
        T[:3, 3] = [(x0 + x1) / 2, (y0 + y1) / 2, self.cfg.camera_height_m]
        set_view(cam, T)
        self.scene, self.camera, self.cam_to_world = scene, cam, T
        self._gripper = None

    def _add_block(self, mesh: str, pose: np.ndarray, color) -> None:
        import sapien

        from generators.collision import convex_part_files
        from shelftote.paths import cache_dir

        v, f = self._mesh(mesh)
        b = self.scene.create_actor_builder()
        mat = sapien.render.RenderMaterial(base_color=[*color, 1.0], roughness=0.6)
        for part in convex_part_files(v, f, cache_dir() / "vpg-collision"):
            b.add_convex_collision_from_file(str(part), density=self.cfg.density_kg_m3)
        b.add_visual_from_file(str(self.blocks_dir / mesh), material=mat)
        e = b.build(name=f"block-{len(self.objects)}-{mesh}")
        e.set_pose(sapien.Pose(pose))
        self.objects.append(e)
        self.kinds.append((mesh, tuple(float(c) for c in color)))
        self.placed.append(np.asarray(pose, dtype=np.float64))

    def _physics_step(self) -> None:
        self.scene.step()
        self.physics_steps += 1

    def _settle(self, seconds: float) -> None:
        import sapien

        for k in range(int(seconds / DT)):
            self._physics_step()
            if k % 24 == 23 and k > 120:
                still = True
                for e in self.objects:
                    rb = e.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
                    if np.linalg.norm(rb.linear_velocity) > 2e-3 or np.linalg.norm(rb.angular_velocity) > 2e-2:
                        still = False
                        break
                if still:
                    return

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if gymnasium is not None:
            super().reset(seed=seed)
        options = options or {}
        self.rng = np.random.default_rng(seed)
        self._build()
        self.objects, self.kinds, self.placed = [], [], []
        self.case = options.get("case")
        if options.get("objects") is not None:  # placed as given: [{"mesh", "pose" 4x4, "color"}] (as `snapshot`)
            for o in options["objects"]:
                self._add_block(o["mesh"], np.asarray(o["pose"], np.float64), o.get("color", (0.5, 0.5, 0.5)))
            self._settle(0.5)
        elif self.case is not None:
            for k, obj in enumerate(vpg.read_test_case(self.case)):
                self._add_block(obj.mesh, vpg.mesh_to_world(obj), obj.color)
            self._settle(0.5)
        else:
            n = int(options.get("n_objects", self.cfg.n_objects))
            (x0, x1), (y0, y1), _ = vpg.WORKSPACE_M
            from scipy.spatial.transform import Rotation

            for k in range(n):
                mesh = vpg.BLOCK_MESHES[int(self.rng.integers(len(vpg.BLOCK_MESHES)))]
                T = np.eye(4)
                T[:3, :3] = Rotation.from_euler("xyz", self.rng.uniform(0, 2 * np.pi, 3)).as_matrix()
                T[:3, 3] = [self.rng.uniform(x0 + 0.1, x1 - 0.1), self.rng.uniform(y0 + 0.1, y1 - 0.1), 0.15]
                self._add_block(mesh, T, np.array(vpg.PALETTE[k % len(vpg.PALETTE)]) / 255.0)
                self._settle(0.4)
        self._settle(self.cfg.settle_s)
        self.no_change = [0, 0]
        self.steps = 0
        self.obs = self._observe()
        return self.obs, self._info()

    def snapshot(self) -> dict:
        """The scene between two actions, as plain data: the objects left (mesh, color, pose), the no-change
        counters and the random state (`restore` rebuilds it; for resuming a training run)."""
        return {"objects": [{"mesh": m, "color": list(c), "pose": e.get_pose().to_transformation_matrix().tolist()}
                            for e, (m, c) in zip(self.objects, self.kinds)],
                "no_change": list(self.no_change), "steps": self.steps, "case": None if self.case is None else str(self.case),
                "rng": self.rng.bit_generator.state}

    def restore(self, snap: dict):
        """The scene of `snapshot` (the objects at their poses, at rest); returns (obs, info)."""
        self.rng = np.random.default_rng()
        self.rng.bit_generator.state = snap["rng"]
        self._build()
        self.objects, self.kinds, self.placed = [], [], []
        self.case = snap.get("case")
        for o in snap["objects"]:
            self._add_block(o["mesh"], np.asarray(o["pose"], np.float64), o["color"])
        self.no_change, self.steps = list(snap["no_change"]), int(snap["steps"])
        self.obs = self._observe()
        return self.obs, self._info()

    def _info(self) -> dict:
        return {"objects_left": len(self.objects), "object_poses": [e.get_pose().to_transformation_matrix().tolist()
                                                                    for e in self.objects]}

    # --- observation ------------------------------------------------------------------------------------------

    def _observe(self) -> dict:
        from shelftote.heightmap import heightmap

        from generators.pictures import convert_pictures, fetch_pictures

        self.scene.update_render()
        self.camera.take_picture()
        pic = convert_pictures(fetch_pictures(self.camera))
        depth = pic["depth"]
        if self.cfg.sensor:
            from generators.sensor import SensorConfig, apply_depth_model

            depth = apply_depth_model(depth, INTRINSICS, None, self.rng, SensorConfig(), None)
        view = {"color": pic["color"], "depth_m": depth, "intrinsics": INTRINSICS, "cam_to_world": self.cam_to_world}
        color, height = heightmap([view], heightmap_spec(), rule="highest")
        return {"color": color, "depth": height}

    # --- the gripper ------------------------------------------------------------------------------------------

    def gripper(self):
        if self._gripper is None:
            import importlib.util

            from generators.affordance_trials import GRIPPER_URDF

            # the asset's place in the mani_skill wheel, without importing mani_skill (and torch with it)
            pkg = os.path.dirname(importlib.util.find_spec("mani_skill").origin)
            loader = self.scene.create_urdf_loader()
            loader.fix_root_link = True
            robot = loader.load(os.path.join(pkg, GRIPPER_URDF))
            joints = robot.get_active_joints()
            for j in joints[:6]:
                j.set_drive_properties(2e4, 2e3, 300.0)
            for j in joints[6:]:
                j.set_limits(np.array([[0.0, self.cfg.max_opening_m / 2]]))
                j.set_drive_properties(1e3, 1e2, self.cfg.grip_force_n)
            self._gripper = (robot, joints)
        return self._gripper

    def _place_gripper(self, center_xy, direction, tip_z: float, opening: float):
        """The hand above (center, tip_z) with fingers closing along `direction`, `opening` apart."""
        import sapien

        from generators.affordance_trials import TIP_M

        robot, joints = self.gripper()
        d = np.array([direction[0], direction[1], 0.0])
        T = np.eye(4)  # panda_hand: z down towards the fingertips, y the closing direction
        T[:3, 1], T[:3, 2] = d, [0, 0, -1]
        T[:3, 0] = np.cross(T[:3, 1], T[:3, 2])
        T[:3, 3] = [center_xy[0], center_xy[1], tip_z + TIP_M]
        robot.set_root_pose(sapien.Pose(T))
        q = np.zeros(len(joints))
        q[6:] = opening / 2
        robot.set_qpos(q)
        robot.set_qvel(np.zeros(len(joints)))
        for j, v in zip(joints, q):
            j.set_drive_target(float(v))
        return robot, joints, T

    def _park(self) -> None:
        import sapien

        if self._gripper is not None:
            self._gripper[0].set_root_pose(sapien.Pose([0.0, 2.0, 2.0]))
            self._gripper[0].set_qvel(np.zeros(len(self._gripper[1])))

    def _move(self, robot, joints, targets: np.ndarray, seconds: float, wait_s: float = 0.3) -> None:
        """Drive the root's x, y, z (in the hand frame) linearly to `targets` over `seconds`, then until the hand
        is within 1 mm of them (at most `wait_s` more: an obstacle may stop it)."""
        start = np.array([float(np.asarray(joints[i].get_drive_target()).reshape(-1)[0]) for i in range(3)])
        n = max(1, int(seconds / DT))
        for k in range(n):
            q = start + (targets - start) * (k + 1) / n
            for i in range(3):
                joints[i].set_drive_target(float(q[i]))
            self._physics_step()
        for _ in range(int(wait_s / DT)):
            if np.abs(robot.get_qpos()[:3] - targets).max() < 0.001:
                break
            self._physics_step()

    def _surface(self, y: int, x: int, half_px: int = 0) -> float:
        d = self.obs["depth"]
        r0, r1 = max(y - half_px, 0), min(y + half_px + 1, d.shape[0])
        c0, c1 = max(x - half_px, 0), min(x + half_px + 1, d.shape[1])
        return float(d[r0:r1, c0:c1].max()) + vpg.WORKSPACE_M[2][0]

    def push(self, rotation: int, y: int, x: int) -> None:
        cfg = self.cfg
        t = rotation * 2 * np.pi / N_ROTATIONS
        d = np.array([np.cos(t), np.sin(t)])
        p = np.array(pixel_to_world(y, x))
        half = int(round(0.01 / vpg.PIXEL_M))  # the finger width: 2 cm
        tip_z = max(self._surface(y, x, half) + cfg.push_clearance_m, cfg.push_clearance_m)
        (x0, x1), (y0, y1), _ = vpg.WORKSPACE_M
        end = np.array([np.clip(p[0] + d[0] * cfg.push_length_m, x0, x1), np.clip(p[1] + d[1] * cfg.push_length_m, y0, y1)])
        side = np.array([-d[1], d[0]])  # the closed pads' broad side faces the push
        robot, joints, T = self._place_gripper(p, side, tip_z + 0.1, 0.0)
        self._move(robot, joints, np.array([0.0, 0.0, 0.1]), 0.3)  # down (the root's z points down)
        delta = end - p
        local = np.array([delta @ T[:2, 0], delta @ T[:2, 1]])
        length = float(np.linalg.norm(delta))
        self._move(robot, joints, np.array([local[0], local[1], 0.1]), max(length / cfg.push_speed_m_s, DT))
        self._move(robot, joints, np.array([local[0], local[1], 0.0]), 0.2)
        self._park()

    def grasp(self, rotation: int, y: int, x: int) -> bool:
        cfg = self.cfg
        t = rotation * 2 * np.pi / N_ROTATIONS
        d = np.array([np.cos(t), np.sin(t)])
        p = np.array(pixel_to_world(y, x))
        tip_z = max(self._surface(y, x) - cfg.grasp_depth_m, 0.02)
        z_before = [e.get_pose().p[2] for e in self.objects]
        robot, joints, T = self._place_gripper(p, d, tip_z + 0.15, cfg.max_opening_m)
        self._move(robot, joints, np.array([0.0, 0.0, 0.15]), 0.4)
        for j in joints[6:]:
            j.set_drive_target(0.0)
        for _ in range(int(0.4 / DT)):
            self._physics_step()
        self._move(robot, joints, np.array([0.0, 0.0, 0.15 - cfg.lift_m - 0.15]), 0.5)
        for _ in range(int(0.15 / DT)):
            self._physics_step()
        gap = float(robot.get_qpos()[6:].sum())
        rose = [(e.get_pose().p[2] - z0, k) for k, (e, z0) in enumerate(zip(self.objects, z_before))]
        success = gap > 0.002
        if success:  # take out the object between the fingers (the one that rose most)
            k = max(rose)[1]
            self.scene.remove_entity(self.objects.pop(k))
            self.kinds.pop(k)
        self._park()
        return success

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
        self.obs = self._observe()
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
                "stuck": stuck, **self._info()}
        return self.obs, reward, bool(clear or stuck), False, info

    def close(self) -> None:
        self.scene = None
