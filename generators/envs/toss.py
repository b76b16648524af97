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
  workspace's x-y plane, fingertips `grasp_depth_m` below the surface (at least 1 cm above the bin's floor), in a
  guarded descent that stops on the first contact, closing at the RG2's speed and force, lift 10 cm
  (generators.envs.gripper); success when the fingers stop more than 2 mm apart with an object risen with them.
- Throw (after a successful grasp), `release="fingers"` (the default): the held object is carried to the start
  of the swing with its pose in the fingers kept (the arm's transport is placed, not simulated), then swung in
  the fingers from rest about a horizontal axis `swing_radius_m` (0.8 m, about a UR5's reach; our choice, the
  thesis gives no arm geometry) up and behind the grasp point over `swing_s`, so that the grasp point passes the
  release point (c_d = 0.7 m from the base towards the target, c_h = 0.04 m high) moving at `release_speed`
  45 degrees up towards the target; there the fingers open at their speed while the hand follows through
  straight on (`follow_through="turning"`: it keeps turning, as an arm's swing does), and the object flies from
  when it no longer touches them (`Gripper.throw`). The grasp's offset
  from the centre of mass, the object's turn and slip in the fingers and the opening fingers all shape the
  flight, as in the original's simulation ("grasping offsets from CoM can significantly change projectile
  trajectories"); info["release_velocity"] is the velocity it had when it left the fingers,
  info["separated_after_s"] how long after the release point that was. `release="ideal"` instead launches the
  object at the release point with the swinging hand's velocities at that instant, no fingers touching it
  (the calibration's reference: benchmarks/calibration.py). The flight and the landing are simulated; optional
  quadratic drag (`drag=True`, shelftote.tossing.drag_params). The landing box is where the object comes to rest
  (shelftote.tossing.box_of); the landing point (info["landing"]) is where its centre of mass came down
  through the target plane (the boxes' top), and the free flight's landing point (info["free_flight_landing"])
  where it would have come down through it had nothing been in its way: its flight continued
  (shelftote.tossing.free_flight_crossing) from its last state before it first touched anything, a rim or a
  wall (a velocity change in one physics step beyond gravity's and drag's by `FREE_FLIGHT_TOL_M_S`). The two are
  the same for a throw that comes down into a box untouched; a throw's hindsight label is computed from one of
  them (baselines.tossing). The thrown object leaves the scene.
- Objects in the bin roll against an angular damping (generators.envs.tabletop.ROLLING_DAMPING: PhysX has no
  rolling resistance, and a lone ball or rod would roll on for ever); in flight they are undamped.

Reward: 1 for a throw into the target box, else 0. The environment never terminates (training is a stream of
steps); same seed, same scenes, targets and physics."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from shelftote import tossing as T
from shelftote.camera import Intrinsics
from shelftote.constants import N_ROTATIONS, PHYSICS_STEP_S as DT
from shelftote.errors import InputError

from .gripper import swing_axis
from .tabletop import ROLLING_DAMPING, Tabletop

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
RELEASES = ("fingers", "ideal")
# a velocity change in one physics step beyond what gravity (and drag) make: the thrown object touched something
FREE_FLIGHT_TOL_M_S = 0.02
ENV_VERSION = 2  # what each version changed: docs/tasks/throw.md, "Environment versions"


@dataclass(frozen=True)
class TossConfig:
    objects: str = "seen"
    boxes: str = "train"
    drag: bool = False
    grasp_depth_m: float = 0.03
    grip_force_n: float = 20.0  # per finger (generators.envs.gripper: the RG2's)
    max_opening_m: float = 0.085
    finger_speed_m_s: float = 0.11
    descent_force_n: float = 10.0
    lift_m: float = 0.10
    release: str = "fingers"  # "fingers": swung in the hand and let go by opening; "ideal": launched as commanded
    follow_through: str = "straight"  # the hand while the fingers open (`Gripper.throw`): "straight" or "turning"
    swing_radius_m: float = 0.8
    swing_s: float = 0.25
    camera_height_m: float = 1.2
    sensor: bool = False
    max_flight_s: float = 3.0
    max_failed_grasps: int = 10  # in a row: the bin is dumped and refilled (objects stuck in corners)

    def to_json(self) -> dict:
        return {**asdict(self), "version": ENV_VERSION}


class TossEnv(Tabletop, _Env):
    """See the module doc. `reset(seed, options={"objects": SET, "boxes": "train"|"unseen", "n_copies": 12})`,
    `step((rotation, y, x, release_speed))`."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}
    Config = TossConfig
    workspace = T.WORKSPACE_M
    pixel_m = T.PIXEL_M
    intrinsics = INTRINSICS
    table_half = (0.48, 0.38, 0.15)
    collision_cache = "toss-collision"

    def __init__(self, config: TossConfig | None = None, render_mode: str | None = None):
        self.cfg = config or TossConfig()
        self.render_mode = self._check_render_mode(render_mode)
        self.rng = None
        self._check(self.cfg.objects, self.cfg.boxes, self.cfg.release, self.cfg.follow_through)
        self.scene = None
        self.objects: list = []
        self.kinds: list = []
        self.physics_steps, self.physics_s = 0, 0.0
        if gymnasium is not None:
            from gymnasium import spaces

            H, W = T.HEIGHTMAP_SHAPE
            self.observation_space = spaces.Dict({"color": spaces.Box(0, 255, (H, W, 3), np.uint8),
                                                  "depth": spaces.Box(0.0, 0.3, (H, W), np.float32),
                                                  "target_box": spaces.Discrete(len(T.BOXES["train"])),
                                                  "target": spaces.Box(-5.0, 5.0, (3,), np.float64)})
            self.action_space = spaces.Box(np.array([0, 0, 0, 0], np.float32), np.array([15, H - 1, W - 1, 10], np.float32))

    @staticmethod
    def _check(objects: str, boxes: str, release: str = "fingers", follow_through: str = "straight") -> None:
        if release not in RELEASES:
            raise InputError(None, f"release must be one of {', '.join(RELEASES)}, got {release!r}")
        if follow_through not in T.FOLLOW_THROUGH:
            raise InputError(None, f"follow_through must be one of {', '.join(T.FOLLOW_THROUGH)}, "
                                   f"got {follow_through!r}")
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

    def _load_scene(self) -> None:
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
        self._body(e).set_angular_damping(ROLLING_DAMPING)  # generators.envs.tabletop
        self.objects.append(e)
        self.kinds.append((name, tuple(float(c) for c in color)))

    def _fill(self) -> None:
        from scipy.spatial.transform import Rotation

        (x0, x1), (y0, y1), _ = self.workspace
        kinds = T.OBJECT_SETS[self.cfg_objects]
        for k in range(self.n_copies):
            name = kinds[int(self.rng.integers(len(kinds)))]
            P = np.eye(4)
            P[:3, :3] = Rotation.from_euler("xyz", self.rng.uniform(0, 2 * np.pi, 3)).as_matrix()
            P[:3, 3] = [self.rng.uniform(x0 + 0.12, x1 - 0.12), self.rng.uniform(y0 + 0.12, y1 - 0.12),
                        self.rng.uniform(0.10, 0.25)]
            self._add_object(name, P, self.rng.uniform(0.15, 0.95, 3))
            self._settle(0.25)
        self._settle(3.0)  # stops early once everything is still

    def _in_bin(self, e) -> bool:
        (x0, x1), (y0, y1), _ = self.workspace
        p = e.get_pose().p
        return x0 <= p[0] <= x1 and y0 <= p[1] <= y1 and p[2] > -0.05

    def _new_target(self) -> None:
        self.target_box = int(self.rng.integers(len(T.BOXES[self.cfg_boxes])))

    def _configure_episode(self, options: dict) -> None:
        """The object set, the boxes and the number of objects in the bin, checked."""
        self.cfg_objects = options.get("objects", self.cfg.objects)
        self.cfg_boxes = options.get("boxes", self.cfg.boxes)
        self.n_copies = int(options.get("n_copies", T.N_COPIES))
        self._check(self.cfg_objects, self.cfg_boxes)
        if self.n_copies < 1:
            raise InputError(None, f"n_copies must be at least 1, got {self.n_copies}")

    def _initialize_episode(self, options: dict) -> dict:
        """The bin filled (objects dropped and settled), the counters reset, the first target drawn."""
        self.objects, self.kinds = [], []
        self._fill()
        self.steps = self.failed = 0
        self._new_target()
        return {}

    def _get_obs(self) -> dict:
        o = super()._get_obs()
        o["target_box"] = self.target_box
        o["target"] = T.target_point(self.cfg_boxes, self.target_box)
        return o

    def snapshot(self) -> dict:
        """The scene between two steps as plain data (for resuming training): objects, target, random state."""
        return {"objects": [{"name": n, "color": list(c), "pose": e.get_pose().to_transformation_matrix().tolist()}
                            for e, (n, c) in zip(self.objects, self.kinds)], "target_box": self.target_box,
                "steps": self.steps, "failed": self.failed, "objects_set": self.cfg_objects, "boxes": self.cfg_boxes,
                "n_copies": self.n_copies,
                "rng": self.rng.bit_generator.state}

    def restore(self, snap: dict):
        self.rng = np.random.default_rng()
        self.rng.bit_generator.state = snap["rng"]
        self.cfg_objects, self.cfg_boxes = snap["objects_set"], snap["boxes"]
        self.n_copies = int(snap.get("n_copies", T.N_COPIES))
        self.objects, self.kinds = [], []
        self._load_scene()
        for o in snap["objects"]:
            self._add_object(o["name"], np.asarray(o["pose"]), o["color"])
        self.target_box, self.steps, self.failed = int(snap["target_box"]), int(snap["steps"]), int(snap["failed"])
        self.obs = self._get_obs()
        return self.obs, {}

    # --- flight -----------------------------------------------------------------------------------------------

    def _body(self, e):
        import sapien

        return e.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)

    def fly(self, e, name: str, target_z: float, drag: bool = False) -> dict:
        """Simulate `e` from its current pose and velocities until it rests (or `max_flight_s`): returns the
        landing point (where its centre of mass came down through z = target_z; None if it never did), the free
        flight's landing point (`free_flight_landing`: where it would have come down through z = target_z had
        nothing been in its way, from its centre of mass's last state before it first touched something, as
        shelftote.tossing.free_flight_crossing continues it; the same as the landing point when it came down
        through the plane untouched), its rest position and the box it rests in (-1: none)."""
        rb = self._body(e)
        cd, area = T.drag_params(name)
        k_drag = 0.5 * T.AIR_DENSITY * cd * area
        per_mass = k_drag / float(rb.get_mass()) if drag else 0.0  # the drag's deceleration per (m/s)^2
        com = lambda: (e.get_pose() * rb.get_cmass_local_pose()).p  # noqa: E731
        prev = np.asarray(com(), np.float64)
        vel = np.asarray(rb.get_linear_velocity(), np.float64)
        landing, free_landing, free, still = None, None, True, 0
        for k in range(int(self.cfg.max_flight_s / DT)):
            f = -k_drag * np.linalg.norm(vel) * vel if drag else np.zeros(3)
            if drag:
                rb.add_force_torque(f.astype(np.float32), np.zeros(3, np.float32))
            self._physics_step()
            cur = np.asarray(com(), np.float64)
            nvel = np.asarray(rb.get_linear_velocity(), np.float64)
            expected = vel + (-per_mass * np.linalg.norm(vel) * vel + [0.0, 0.0, -T.GRAVITY]) * DT
            if free and np.linalg.norm(nvel - expected) > FREE_FLIGHT_TOL_M_S:
                free = False  # something pushed it: the free flight ended at prev, vel
                if free_landing is None:
                    free_landing = T.free_flight_crossing(prev, vel, target_z, per_mass)
            if landing is None and prev[2] >= target_z > cur[2]:
                s = (prev[2] - target_z) / (prev[2] - cur[2])
                landing = prev + s * (cur - prev)
                if free and free_landing is None:
                    free_landing = landing
            prev, vel = cur, nvel
            if cur[2] < T.FLOOR_Z - 0.5:
                break
            slow = np.linalg.norm(vel) < 0.02 and np.linalg.norm(rb.get_angular_velocity()) < 0.3
            still = still + 1 if slow else 0
            if still > int(0.25 / DT):
                break
        if free and free_landing is None:  # never touched anything nor came down through the plane in time
            free_landing = T.free_flight_crossing(prev, vel, target_z, per_mass)
        return {"landing": None if landing is None else landing.tolist(),
                "free_flight_landing": None if free_landing is None else free_landing.tolist(),
                "rest": prev.tolist(), "landed_box": T.box_of(prev, self.cfg_boxes)}

    def _release(self, target: np.ndarray, speed: float) -> tuple[np.ndarray, np.ndarray]:
        """The release point and the commanded release velocity (45 degrees up towards the target)."""
        r = T.release_point(target)
        return r, T.release_velocity(r, target, speed)

    def launch(self, name: str, tcp_rotation: np.ndarray, rel: np.ndarray, speed: float, color=(0.8, 0.3, 0.2),
               drag: bool | None = None) -> dict:
        """The ideal release (`release="ideal"`): a `name` object is put at the release point with the grasp point
        (TCP) there, orientation `tcp_rotation`, the object at `rel` in the TCP's frame, and given the velocities
        of the swinging hand at that instant (the grasp point moving at `speed` 45 degrees up towards the target,
        the hand turning about the swing's axis); then `fly`. No fingers touch it. The object leaves the scene
        afterwards."""
        import sapien

        target = T.target_point(self.cfg_boxes, self.target_box)
        r, v = self._release(target, speed)
        H = np.eye(4)
        H[:3, :3] = tcp_rotation
        H[:3, 3] = r
        P = H @ rel
        e = self._object_builder(name, color).build(name=f"thrown-{name}")
        e.set_pose(sapien.Pose(P))
        _, axis, omega = swing_axis(v, self.cfg.swing_radius_m)
        w = omega * axis  # the swinging hand's angular velocity
        rb = self._body(e)
        c = np.asarray((sapien.Pose(P) * rb.get_cmass_local_pose()).p, np.float64)
        v_com = v + np.cross(w, c - r)
        rb.set_linear_damping(0.0)
        rb.set_angular_damping(0.0)
        rb.set_linear_velocity(v_com.astype(np.float32))
        rb.set_angular_velocity(w.astype(np.float32))
        out = self.fly(e, name, float(target[2]), self.cfg.drag if drag is None else drag)
        out["release_velocity"] = v_com.tolist()
        self.scene.remove_entity(e)
        return out

    def swing(self, e, name: str, rel: np.ndarray, speed: float, drag: bool | None = None) -> dict:
        """The simulated release (`release="fingers"`): the held object `e` (a `name`, its pose `rel` in the grasp
        point's frame) carried by the gripper through the swing and let go by opening at the release point
        (`Gripper.throw`), then `fly`. The object leaves the scene afterwards."""
        target = T.target_point(self.cfg_boxes, self.target_box)
        r, v = self._release(target, speed)
        H = self.gripper().tcp()
        H[:3, 3] = r
        out = self.gripper().throw(e, rel, H, v, self.cfg.swing_radius_m, self.cfg.swing_s,
                                   follow_through=self.cfg.follow_through)
        out.update(self.fly(e, name, float(target[2]), self.cfg.drag if drag is None else drag))
        self.scene.remove_entity(e)
        return out

    def throw(self, k: int, speed: float) -> dict:
        """Throw the held object k, its pose in the hand as the grasp left it: swung and let go by the fingers
        (`swing`), or released ideally (`launch`), as `release` says."""
        H = self.gripper().tcp()
        e = self.objects[k]
        rel = np.linalg.inv(H) @ e.get_pose().to_transformation_matrix().astype(np.float64)
        name, color = self.kinds[k]
        self.objects.pop(k)
        self.kinds.pop(k)
        if self.cfg.release == "ideal":
            self.scene.remove_entity(e)
            self._park()
            out = self.launch(name, H[:3, :3], rel, speed, color)
        else:
            out = self.swing(e, name, rel, speed)
        out["grasp_point"] = np.linalg.inv(rel)[:3, 3].tolist()  # the grasp point in the object's frame
        v = out.get("release_velocity")
        out["actual_release_speed"] = float(np.linalg.norm(v)) if v is not None else None  # None: never let go
        return out

    def ideal_grasp(self, k: int | None = None, along_m: float = 0.0) -> tuple[int, int, int]:
        """A hand-placed grasp (rotation, y, x) of object k (default: the one whose centre of mass is highest):
        top-down at its centre of mass (for a handle with a head, the hammer's and the mallet's, on the handle
        nearest the centre of mass and 3 cm clear of the head), closing along whichever of its two thin axes
        (local y, z: across a rod's or a handle's axis) lies most horizontal; `along_m` moves the grasp point that
        far along the object's length (its local x). The calibration's grasp (benchmarks/calibration.py)."""
        if k is None:
            k = int(np.argmax([self._com(e)[2] for e in self.objects]))
        e = self.objects[k]
        P = e.get_pose().to_transformation_matrix()
        R = P[:3, :3]
        axis = min((R[:, 1], R[:, 2]), key=lambda a: abs(a[2]))
        t = np.arctan2(axis[1], axis[0]) % np.pi
        local = np.linalg.inv(P) @ np.append(self._com(e), 1.0)
        parts = T.OBJECTS[self.kinds[k][0]]
        handle = parts[0]
        heads = [p for p in parts[1:] if handle.kind == "cylinder" and min(p.size[:2]) > handle.size[0]]
        if heads:
            start = min(p.offset[0] - (p.size[0] if p.kind == "box" else p.size[1]) for p in heads)
            local[:3] = [min(local[0], start - 0.03), 0.0, 0.0]
        local[0] += along_m
        c = P @ local
        return (int(round(t / (np.pi / 8))) % 8, *self.world_to_pixel(c[0], c[1]))

    def _com(self, e) -> np.ndarray:
        return np.asarray((e.get_pose() * self._body(e).get_cmass_local_pose()).p, np.float64)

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
                "descent_stopped_on": self.gripper().stopped_on,
                "landed_box": -1, "grasp_point": None,
                "release_speed": None, "ballistic_speed": T.ballistic_speed(T.release_point(target), target),
                "landing": None, "free_flight_landing": None, "rest": None, "refilled": False}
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
        self.obs = self._get_obs()
        return self.obs, reward, False, False, info

    def close(self) -> None:
        self.scene = None
