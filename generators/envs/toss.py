"""`Toss-v0`: the throwing benchmark of TossingBot (Zeng et al., RSS 2019; thesis Chapter 5) in SAPIEN, with
ManiSkill's floating Panda gripper. The frame, boxes, objects and ballistics are `shelftote.tossing`'s.

Scene: the picking bin (0.9 m x 0.7 m, walls 12 cm) on a platform whose top is z = 0, the floor 30 cm below
it, 12 target boxes on the floor (`boxes`: "train" or "unseen" locations), a fixed 640x480 RGB-D camera 1.2 m
above the bin's centre looking straight down (no noise model by default). The bin holds 12 randomly colored
copies of the objects of `objects` (one of shelftote.tossing.OBJECT_SETS: a set of several draws each copy's
kind at random), dropped from 10-25 cm; when the bin is empty, or after `max_failed_grasps` failed grasps in a
row (objects caught in a corner), it is emptied and refilled the same way.

Observation: {"color": 140x180x3 uint8, "depth": 140x180 float32 heights (m) above the bin's floor} (the
heightmap at 5 mm, row = y, column = x), "target_box" (0-11, drawn uniformly before each step) and "target"
(its target point, m).

Action: (rotation 0-15, y, x, release_speed m/s).
- Grasp: top-down parallel-jaw at heightmap pixel (y, x), closing along the direction r x 22.5 degrees in the
  workspace's x-y plane, fingertips `grasp_depth_m` below the surface (at least 1 cm above the bin's floor),
  close, lift 10 cm; success when the fingers stop more than 2 mm apart with an object risen with them.
- Throw (after a successful grasp): the gripper carries the object to the release point (c_d = 0.7 m from the
  base towards the target, c_h = 0.04 m high), keeping the object's pose in the hand as the grasp left it, and
  releases it moving at `release_speed` at 45 degrees up towards the target. The throw is modelled as the
  hand's swing about a horizontal axis `swing_radius_m` (0.8 m, about a UR5's reach) up and behind the grasp
  point (our choice; the thesis gives no arm geometry): the object leaves with the hand's angular velocity, and its centre of mass with the
  velocity of its point on the swinging hand, so that an object grasped far from its centre of mass flies off
  the ballistic prediction, as in the thesis. The flight and the landing are simulated; optional quadratic drag
  (`drag=True`, shelftote.tossing.drag_params). The landing box is where the object comes to rest
  (shelftote.tossing.box_of); the landing point is where its centre of mass came down through the target
  plane (the boxes' top), which is what a throw's label is computed from. The thrown object leaves the scene.

Reward: 1 for a throw into the target box, else 0. The environment never terminates (training is a stream of
steps); same seed, same scenes, targets and physics."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from shelftote import tossing as T
from shelftote.camera import Intrinsics
from shelftote.constants import N_ROTATIONS, PHYSICS_STEP_S as DT
from shelftote.errors import InputError

from .tabletop import Tabletop

try:
    import gymnasium
    _Env = gymnasium.Env
except ImportError:
    gymnasium = None
    _Env = object

INTRINSICS = Intrinsics(618.62, 618.62, 319.5, 239.5, 640, 480)
BIN_WALL_HEIGHT_M = 0.12
BIN_WALL_M = 0.01
BIN_MARGIN_M = 0.006


@dataclass(frozen=True)
class TossConfig:
    objects: str = "seen"
    boxes: str = "train"
    drag: bool = False
    grasp_depth_m: float = 0.03
    grip_force_n: float = 20.0
    max_opening_m: float = 0.085
    lift_m: float = 0.10
    swing_radius_m: float = 0.8
    camera_height_m: float = 1.2
    sensor: bool = False
    max_flight_s: float = 3.0
    max_failed_grasps: int = 10  # in a row: the bin is dumped and refilled (objects stuck in corners)

    def to_json(self) -> dict:
        return asdict(self)


class TossEnv(Tabletop, _Env):
    """See the module doc. `reset(seed, options={"objects": SET, "boxes": "train"|"unseen"})`,
    `step((rotation, y, x, release_speed))`."""

    metadata = {"render_modes": []}
    workspace = T.WORKSPACE_M
    pixel_m = T.PIXEL_M
    intrinsics = INTRINSICS
    table_half = (0.48, 0.38, 0.15)
    collision_cache = "toss-collision"

    def __init__(self, config: TossConfig | None = None):
        self.cfg = config or TossConfig()
        self._check(self.cfg.objects, self.cfg.boxes)
        self.scene = None
        self.objects: list = []
        self.kinds: list = []
        self.physics_steps, self.physics_s = 0, 0.0
        if gymnasium is not None:
            from gymnasium import spaces

            H, W = T.HEIGHTMAP_SHAPE
            self.observation_space = spaces.Dict({"color": spaces.Box(0, 255, (H, W, 3), np.uint8),
                                                  "depth": spaces.Box(0.0, 0.3, (H, W), np.float32)})
            self.action_space = spaces.Box(np.array([0, 0, 0, 0], np.float32), np.array([15, H - 1, W - 1, 10], np.float32))

    @staticmethod
    def _check(objects: str, boxes: str) -> None:
        if objects not in T.OBJECT_SETS:
            raise InputError(None, f"objects must be one of {', '.join(T.OBJECT_SETS)}, got {objects!r}")
        if boxes not in T.BOXES:
            raise InputError(None, f"boxes must be one of {', '.join(T.BOXES)}, got {boxes!r}")

    # --- scene ------------------------------------------------------------------------------------------------

    def _static_box(self, half, center, color, name):
        import sapien

        b = self.scene.create_actor_builder()
        b.add_box_collision(half_size=half)
        b.add_box_visual(half_size=half, material=sapien.render.RenderMaterial(base_color=[*color, 1], roughness=0.9))
        b.build_static(name=name).set_pose(sapien.Pose(center))

    def _build(self) -> None:
        self._new_scene()  # the platform (the "table") and the camera
        (x0, x1), (y0, y1), _ = self.workspace
        m = BIN_MARGIN_M  # the walls' inner faces just outside the heightmap's outermost cells
        x0, x1, y0, y1 = x0 - m, x1 + m, y0 - m, y1 + m
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        h, w = BIN_WALL_HEIGHT_M / 2, BIN_WALL_M / 2
        wall = (0.55, 0.45, 0.35)
        for k, (half, c) in enumerate([((w, (y1 - y0) / 2 + 2 * w, h), (x0 - w, cy, h)),
                                       ((w, (y1 - y0) / 2 + 2 * w, h), (x1 + w, cy, h)),
                                       (((x1 - x0) / 2, w, h), (cx, y0 - w, h)),
                                       (((x1 - x0) / 2, w, h), (cx, y1 + w, h))]):
            self._static_box(half, c, wall, f"bin-wall-{k}")
        self._static_box((2.0, 2.0, 0.05), (1.0, 0.0, T.FLOOR_Z - 0.05), (0.5, 0.5, 0.5), "floor")
        bh, t = T.BOX_HEIGHT_M / 2, T.BOX_WALL_M / 2
        ox, oy = T.BOX_OPENING_M[0] / 2, T.BOX_OPENING_M[1] / 2
        z = T.FLOOR_Z + bh
        for k, (bx, by) in enumerate(T.BOXES[self.cfg_boxes]):
            col = (0.62, 0.48, 0.33)
            for j, (half, c) in enumerate([((t, oy + 2 * t, bh), (bx - ox - t, by, z)),
                                           ((t, oy + 2 * t, bh), (bx + ox + t, by, z)),
                                           ((ox, t, bh), (bx, by - oy - t, z)),
                                           ((ox, t, bh), (bx, by + oy + t, z))]):
                self._static_box(half, c, col, f"box-{k}-wall-{j}")

    def _object_builder(self, name: str, color):
        import sapien

        b = self.scene.create_actor_builder()
        mat = sapien.render.RenderMaterial(base_color=[*color, 1.0], roughness=0.6)
        for p in T.OBJECTS[name]:
            pose = sapien.Pose(list(p.offset))
            if p.kind == "sphere":
                b.add_sphere_collision(pose, p.size[0], density=p.density)
                b.add_sphere_visual(pose, p.size[0], material=mat)
            elif p.kind == "box":
                b.add_box_collision(pose, p.size, density=p.density)
                b.add_box_visual(pose, p.size, material=mat)
            else:
                b.add_cylinder_collision(pose, p.size[0], p.size[1], density=p.density)
                b.add_cylinder_visual(pose, p.size[0], p.size[1], material=mat)
        return b

    def _add_object(self, name: str, pose: np.ndarray, color) -> None:
        import sapien

        e = self._object_builder(name, color).build(name=f"obj-{len(self.objects)}-{name}")
        e.set_pose(sapien.Pose(np.asarray(pose, np.float64)))
        self.objects.append(e)
        self.kinds.append((name, tuple(float(c) for c in color)))

    def _fill(self) -> None:
        from scipy.spatial.transform import Rotation

        (x0, x1), (y0, y1), _ = self.workspace
        kinds = T.OBJECT_SETS[self.cfg_objects]
        for k in range(T.N_COPIES):
            name = kinds[int(self.rng.integers(len(kinds)))]
            P = np.eye(4)
            P[:3, :3] = Rotation.from_euler("xyz", self.rng.uniform(0, 2 * np.pi, 3)).as_matrix()
            P[:3, 3] = [self.rng.uniform(x0 + 0.12, x1 - 0.12), self.rng.uniform(y0 + 0.12, y1 - 0.12),
                        self.rng.uniform(0.10, 0.25)]
            self._add_object(name, P, self.rng.uniform(0.15, 0.95, 3))
            self._settle(0.25)
        self._settle(1.0)

    def _in_bin(self, e) -> bool:
        (x0, x1), (y0, y1), _ = self.workspace
        p = e.get_pose().p
        return x0 <= p[0] <= x1 and y0 <= p[1] <= y1 and p[2] > -0.05

    def _new_target(self) -> None:
        self.target_box = int(self.rng.integers(len(T.BOXES[self.cfg_boxes])))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if gymnasium is not None:
            super().reset(seed=seed)
        options = options or {}
        self.cfg_objects = options.get("objects", self.cfg.objects)
        self.cfg_boxes = options.get("boxes", self.cfg.boxes)
        self._check(self.cfg_objects, self.cfg_boxes)
        self.rng = np.random.default_rng(seed)
        self.objects, self.kinds = [], []
        self._build()
        self._fill()
        self.steps = self.failed = 0
        self._new_target()
        self.obs = self._observation()
        return self.obs, {}

    def _observation(self) -> dict:
        o = self._observe()
        o["target_box"] = self.target_box
        o["target"] = T.target_point(self.cfg_boxes, self.target_box)
        return o

    def snapshot(self) -> dict:
        """The scene between two steps as plain data (for resuming training): objects, target, random state."""
        return {"objects": [{"name": n, "color": list(c), "pose": e.get_pose().to_transformation_matrix().tolist()}
                            for e, (n, c) in zip(self.objects, self.kinds)], "target_box": self.target_box,
                "steps": self.steps, "failed": self.failed, "objects_set": self.cfg_objects, "boxes": self.cfg_boxes,
                "rng": self.rng.bit_generator.state}

    def restore(self, snap: dict):
        self.rng = np.random.default_rng()
        self.rng.bit_generator.state = snap["rng"]
        self.cfg_objects, self.cfg_boxes = snap["objects_set"], snap["boxes"]
        self.objects, self.kinds = [], []
        self._build()
        for o in snap["objects"]:
            self._add_object(o["name"], np.asarray(o["pose"]), o["color"])
        self.target_box, self.steps, self.failed = int(snap["target_box"]), int(snap["steps"]), int(snap["failed"])
        self.obs = self._observation()
        return self.obs, {}

    # --- flight -----------------------------------------------------------------------------------------------

    def _body(self, e):
        import sapien

        return e.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)

    def fly(self, e, name: str, target_z: float, drag: bool = False) -> dict:
        """Simulate `e` from its current pose and velocities until it rests (or `max_flight_s`): returns the
        landing point (where its centre of mass came down through z = target_z; None if it never did), its rest
        position and the box it rests in (-1: none)."""
        rb = self._body(e)
        cd, area = T.drag_params(name)
        k_drag = 0.5 * T.AIR_DENSITY * cd * area
        com = lambda: (e.get_pose() * rb.get_cmass_local_pose()).p  # noqa: E731
        prev = np.asarray(com(), np.float64)
        landing, still = None, 0
        for k in range(int(self.cfg.max_flight_s / DT)):
            if drag:
                v = np.asarray(rb.get_linear_velocity(), np.float64)
                rb.add_force_torque((-k_drag * np.linalg.norm(v) * v).astype(np.float32), np.zeros(3, np.float32))
            self._physics_step()
            cur = np.asarray(com(), np.float64)
            if landing is None and prev[2] >= target_z > cur[2]:
                f = (prev[2] - target_z) / (prev[2] - cur[2])
                landing = prev + f * (cur - prev)
            prev = cur
            if cur[2] < T.FLOOR_Z - 0.5:
                break
            slow = np.linalg.norm(rb.get_linear_velocity()) < 0.02 and np.linalg.norm(rb.get_angular_velocity()) < 0.3
            still = still + 1 if slow else 0
            if still > int(0.25 / DT):
                break
        return {"landing": None if landing is None else landing.tolist(), "rest": prev.tolist(),
                "landed_box": T.box_of(prev, self.cfg_boxes)}

    def _hand_tcp(self):
        """The grasp point's pose now: the panda_hand link moved along its z to the pads' centre."""
        from generators.affordance_trials import TIP_M

        robot, _ = self.gripper()
        hand = next(link for link in robot.get_links() if link.name == "panda_hand")
        H = hand.get_entity_pose().to_transformation_matrix().astype(np.float64)
        H[:3, 3] = H[:3, 3] + H[:3, 2] * (TIP_M - 0.0095)  # 0.1034: panda_hand_tcp, the pads' centre
        return H

    def launch(self, name: str, tcp_rotation: np.ndarray, rel: np.ndarray, speed: float, color=(0.8, 0.3, 0.2),
               drag: bool | None = None) -> dict:
        """Release a `name` object at the release point towards the target at `speed`: the grasp point (TCP) at
        the release point with orientation `tcp_rotation`, the object at `rel` in the TCP's frame, both moving
        as the swinging hand (module doc); then `fly`. The object leaves the scene afterwards."""
        import sapien

        target = T.target_point(self.cfg_boxes, self.target_box)
        r = T.release_point(target)
        H = np.eye(4)
        H[:3, :3] = tcp_rotation
        H[:3, 3] = r
        P = H @ rel
        e = self._object_builder(name, color).build(name=f"thrown-{name}")
        e.set_pose(sapien.Pose(P))
        v = T.release_velocity(r, target, speed)
        u = v / np.linalg.norm(v)
        n = np.array([-u[0] * u[2], -u[1] * u[2], u[0] ** 2 + u[1] ** 2])  # in the throwing plane, up, across v
        n /= np.linalg.norm(n)
        arm = -self.cfg.swing_radius_m * n  # from the swing's axis to the grasp point
        w = np.cross(arm, v) / float(arm @ arm)
        rb = self._body(e)
        c = np.asarray((sapien.Pose(P) * rb.get_cmass_local_pose()).p, np.float64)
        rb.set_linear_damping(0.0)
        rb.set_angular_damping(0.0)
        rb.set_linear_velocity((v + np.cross(w, c - r)).astype(np.float32))
        rb.set_angular_velocity(w.astype(np.float32))
        out = self.fly(e, name, float(target[2]), self.cfg.drag if drag is None else drag)
        self.scene.remove_entity(e)
        return out

    def throw(self, k: int, speed: float) -> dict:
        """Throw the held object k: its pose in the hand as the grasp left it, released by `launch`."""
        H = self._hand_tcp()
        e = self.objects[k]
        rel = np.linalg.inv(H) @ e.get_pose().to_transformation_matrix().astype(np.float64)
        name, color = self.kinds[k]
        self.scene.remove_entity(self.objects.pop(k))
        self.kinds.pop(k)
        self._park()
        out = self.launch(name, H[:3, :3], rel, speed, color)
        out["grasp_point"] = np.linalg.inv(rel)[:3, 3].tolist()  # the grasp point in the object's frame
        return out

    # --- step ---------------------------------------------------------------------------------------------------

    def step(self, action):
        try:
            rotation, y, x = (int(v) for v in action[:3])
            speed = float(action[3])
        except (TypeError, ValueError, IndexError):
            raise InputError(None, f"action must be (rotation, y, x, release_speed), got {action!r}") from None
        H, W = T.HEIGHTMAP_SHAPE
        if not 0 <= rotation < N_ROTATIONS or not (0 <= y < H and 0 <= x < W) or not np.isfinite(speed) \
                or not 0 < speed < 20:
            raise InputError(None, f"action must be (rotation 0-15, y 0-{H - 1}, x 0-{W - 1}, 0 < release_speed < 20 "
                                   f"m/s), got {action!r}")
        t = rotation * 2 * np.pi / N_ROTATIONS
        tip_z = max(self._surface(y, x) - self.cfg.grasp_depth_m, 0.01)
        gap_ok, k, rise = self._top_down_grasp(np.array(self.pixel_to_world(y, x)), np.array([np.cos(t), np.sin(t)]),
                                               tip_z)
        success = gap_ok and k is not None and rise > 0.5 * self.cfg.lift_m  # held, not pinched against something
        target = T.target_point(self.cfg_boxes, self.target_box)
        info = {"grasp_success": bool(success), "object": "", "target_box": self.target_box, "target": target.tolist(),
                "landed_box": -1, "grasp_point": None,
                "release_speed": float("nan"), "ballistic_speed": T.ballistic_speed(T.release_point(target), target),
                "landing": None, "rest": None, "refilled": False}
        if success and k is not None:
            info["object"] = self.kinds[k][0]
            info["release_speed"] = speed
            info.update(self.throw(k, speed))
        else:
            self._park()
        self._settle(0.3)
        gone = [i for i, e in enumerate(self.objects) if not self._in_bin(e)]
        for i in reversed(gone):  # what left the bin (pushed over a wall) does not come back
            self.scene.remove_entity(self.objects.pop(i))
            self.kinds.pop(i)
        self.failed = 0 if success else self.failed + 1
        if not self.objects or self.failed >= self.cfg.max_failed_grasps:
            for e in self.objects:
                self.scene.remove_entity(e)
            self.objects, self.kinds, self.failed = [], [], 0
            self._fill()
            info["refilled"] = True
        reward = 1.0 if info["grasp_success"] and info["landed_box"] == self.target_box else 0.0
        info["throw_success"] = bool(reward)
        self.steps += 1
        self._new_target()
        self.obs = self._observation()
        return self.obs, reward, False, False, info

    def close(self) -> None:
        self.scene = None
