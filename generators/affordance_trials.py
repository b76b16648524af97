"""Simulated suction and parallel-jaw grasp trials in SAPIEN (physics only: nothing here renders).

Suction (a cup of radius r approaching along the surface normal):
1. Seal, geometric, from the surface points the camera sees around the contact: every point within r of the
   cup's axis must belong to the contacted object, cover the cup's disk (95 % of its 3 mm cells: no hole or edge under it), and lie
   within `flatness_m` of the contact's tangent plane; porous objects never seal.
2. Hold, in physics: the cup is a kinematic body joined to the object at the contact by a spring drive whose
   force is capped at the vacuum force F = dP * pi r^2 and whose torque is capped at F * r (the seal peels
   about the cup's rim). The cup lifts 10 cm and shakes; if the contact slips more than `max_slip_m` or tilts
   more than `max_tilt_deg` the seal is lost. A heavy object held far from its centre of mass fails on torque,
   one heavier than F fails on force; objects on top of it or caught under others add their loads.

Parallel-jaw (top-down, horizontal closing direction at `angle`): ManiSkill's floating Panda gripper (its
URDF from the mani_skill wheel, a 6-DoF driven root and two force-capped finger joints) is placed open over
the grasp point with its fingertips down to 40 % of the surface's height there (at most 4.5 cm below the
surface, the fingers' length), but never below what the heightmap
shows under the finger pads (the real gripper stops on contact while descending); it closes with
`grip_force_n` per finger, lifts 10 cm and holds. Success: an object rose with the gripper and the fingers
did not close on nothing. (A hand-made gripper of a kinematic palm and dynamic fingers on D6 drives let
objects squeeze out; the articulation's reduced-coordinate joints hold them.)

Every trial starts from the same settled scene (`World.reset`) and is a pure function of its parameters."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from shelftote.constants import PHYSICS_STEP_S as DT
# PhysX caps a drive per solver step as an impulse (SAPIEN does not set eDRIVE_LIMITS_ARE_FORCES: a "force" cap
# of 0.7 N holds a 0.6 kg box), so force and torque caps are passed as force x DT


@dataclass(frozen=True)
class SuctionConfig:
    cup_radius_m: float = 0.0175
    flatness_m: float = 0.004
    vacuum_kpa: float = 50.0
    lift_m: float = 0.10
    shake_amp_m: float = 0.015
    shake_hz: float = 2.0
    max_slip_m: float = 0.012
    max_tilt_deg: float = 15.0

    @property
    def force_n(self) -> float:
        return self.vacuum_kpa * 1e3 * np.pi * self.cup_radius_m ** 2

    @property
    def torque_nm(self) -> float:
        return self.force_n * self.cup_radius_m


@dataclass(frozen=True)
class GripperConfig:
    """ManiSkill's floating Panda gripper (panda_v2_gripper.urdf), 2.2 cm wide finger pads, with the finger
    travel extended from 4 to 5.5 cm per finger: an 11 cm opening (most APC products are wider than the Panda's
    8 cm)."""

    grip_force_n: float = 20.0  # per finger (the joint drive's force limit)
    max_depth_m: float = 0.045  # fingertips at most this far below the surface (the fingers' length)
    depth_fraction: float = 0.6  # ... and down to this fraction of the surface's height above the floor
    lift_m: float = 0.10
    max_opening_m: float = 0.11
    pad_width_m: float = 0.022  # across the closing direction
    pad_thickness_m: float = 0.015  # along it


def to_dict(cfg) -> dict:
    return {k: float(v) for k, v in asdict(cfg).items()}


def seal_check(points: np.ndarray, owner: np.ndarray, center: np.ndarray, normal: np.ndarray, target: int,
               porous: bool, cfg: SuctionConfig) -> tuple[bool, str, float]:
    """(sealed, reason, flatness in m) from the visible surface `points` (N x 3, world) with `owner` (the
    object index under each point, -1 = background) around the contact `center` with outward `normal`."""
    if target < 0:
        return False, "background", float("nan")
    if porous:
        return False, "porous", float("nan")
    n = normal / np.linalg.norm(normal)
    rel = points - center
    along = rel @ n
    radial = np.linalg.norm(rel - np.outer(along, n), axis=1)
    under = (radial < cfg.cup_radius_m) & (np.abs(along) < 0.03)
    if under.sum() < 10:
        return False, "no surface", float("nan")
    if (owner[under] != target).any():
        return False, "edge", float("nan")
    # coverage: 3 mm cells of the cup's disk (in its plane) must hold points, 95 % of them (no hole or edge)
    u = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    cell = 0.003
    k = int(np.ceil(cfg.cup_radius_m / cell))
    r = rel[under]
    iu = np.clip(np.floor(r @ u / cell).astype(int) + k, 0, 2 * k - 1)
    iv = np.clip(np.floor(r @ v / cell).astype(int) + k, 0, 2 * k - 1)
    filled = np.zeros((2 * k, 2 * k), bool)
    filled[iu, iv] = True
    cu = (np.arange(2 * k) - k + 0.5) * cell
    in_disk = np.hypot(*np.meshgrid(cu, cu, indexing="ij")) < cfg.cup_radius_m - cell / 2
    if filled[in_disk].mean() < 0.95:
        return False, "not covered", float("nan")
    flat = float(np.abs(along[under]).max())
    if flat > cfg.flatness_m:
        return False, "not flat", flat
    return True, "sealed", flat


def frame_from_normal(point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """4x4 pose at `point` whose z axis is `normal`."""
    z = normal / np.linalg.norm(normal)
    x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0, 0], z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, point
    return T


from .envs.gripper import TIP_M, URDF as GRIPPER_URDF  # noqa: E402  (the one gripper asset and its tip)
_PARK = np.array([0.0, 0.0, 5.0])


class World:
    """A settled SAPIEN scene and its dynamic objects; `reset` puts everything back before each trial."""

    def __init__(self, scene, actors):
        import sapien

        self.scene = scene
        self.entities = [e for e, _ in actors]
        self.obj_ids = [oid for _, oid in actors]
        self.bodies = [e.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent) for e in self.entities]
        self.settled = [e.get_pose() for e in self.entities]
        self._tools = []
        self._gripper = None

    def reset(self) -> None:
        for e in self._tools:
            self.scene.remove_entity(e)
        self._tools = []
        for e, b, p in zip(self.entities, self.bodies, self.settled):
            e.set_pose(p)
            b.set_linear_velocity([0, 0, 0])
            b.set_angular_velocity([0, 0, 0])

    def pose(self, i: int) -> np.ndarray:
        return self.entities[i].get_pose().to_transformation_matrix().astype(np.float64)

    def gripper(self):
        """The floating gripper, loaded into this world on first use: (articulation, its 8 active joints: x, y, z,
        rx, ry, rz of the floating root, then the two fingers)."""
        if self._gripper is None:
            import os

            import mani_skill

            loader = self.scene.create_urdf_loader()
            loader.fix_root_link = True
            robot = loader.load(os.path.join(os.path.dirname(mani_skill.__file__), GRIPPER_URDF))
            self._gripper = (robot, robot.get_active_joints())
        return self._gripper

    def park_gripper(self) -> None:
        """Out of the way, far above the scene."""
        import sapien

        if self._gripper is not None:
            self._gripper[0].set_root_pose(sapien.Pose(_PARK))

    def anchor(self, pose: np.ndarray):
        """A kinematic body without collision at `pose` (the suction cup); removed by the next reset."""
        import sapien

        ent = sapien.Entity()
        ent.set_name("suction-cup")
        body = sapien.physx.PhysxRigidDynamicComponent()
        ent.add_component(body)
        ent.set_pose(sapien.Pose(pose))
        self.scene.add_entity(ent)
        body.set_kinematic(True)
        self._tools.append(ent)
        return body


def _rot_angle_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def suction_physics(world: World, target: int, contact: np.ndarray, normal: np.ndarray, cfg: SuctionConfig) -> dict:
    """The hold test of a sealed suction (see the module doc). `contact`, `normal`: world frame."""
    import sapien

    world.reset()
    T_c = frame_from_normal(contact, normal)
    cup_body = world.anchor(T_c)
    local = np.linalg.inv(world.pose(target)) @ T_c  # the contact in the object's frame
    drive = sapien.physx.PhysxDriveComponent(world.bodies[target])
    drive.parent = cup_body
    drive.pose_in_parent = sapien.Pose()
    drive.pose_in_child = sapien.Pose(local)
    for axis in "xyz":
        getattr(drive, f"set_drive_property_{axis}")(3000.0, 60.0, cfg.force_n * DT)
    drive.set_drive_property_slerp(1000.0, 20.0, cfg.torque_nm * DT)
    world.entities[target].add_component(drive)  # a drive lives on its child body's entity
    lift_steps, shake_steps = int(0.4 / DT), int(0.6 / DT)
    slip = tilt = 0.0
    result = {"success": True, "reason": "held"}
    for k in range(lift_steps + shake_steps):
        T = T_c.copy()
        T[2, 3] += cfg.lift_m * min(1.0, (k + 1) / lift_steps)
        if k >= lift_steps:
            t = (k - lift_steps) * DT
            T[0, 3] += cfg.shake_amp_m * np.sin(2 * np.pi * cfg.shake_hz * t)
        cup_body.set_kinematic_target(sapien.Pose(T))
        world.scene.step()
        held = world.pose(target) @ local
        slip = max(slip, float(np.linalg.norm(held[:3, 3] - T[:3, 3])))
        tilt = max(tilt, _rot_angle_deg(T[:3, :3].T @ held[:3, :3]))
        if slip > cfg.max_slip_m or tilt > cfg.max_tilt_deg:
            result = {"success": False, "reason": "torque" if tilt > cfg.max_tilt_deg else "force",
                      "t_fail_s": round(k * DT, 4)}
            break
    world.entities[target].remove_component(drive)
    result.update(max_slip_m=round(slip, 5), max_tilt_deg=round(tilt, 3))
    return result


def grasp_physics(world: World, center: np.ndarray, angle_rad: float, tip_z: float, cfg: GripperConfig) -> dict:
    """A top-down parallel-jaw grasp: fingertips at height `tip_z` (world), centred on `center` (x, y), closing
    along the horizontal direction at `angle_rad` from the world x axis."""
    import sapien

    world.reset()
    robot, joints = world.gripper()
    for j in joints[:6]:
        j.set_drive_properties(1e4, 1e3, 200.0)
    for j in joints[6:]:
        j.set_limits(np.array([[0.0, cfg.max_opening_m / 2]]))
        j.set_drive_properties(1e3, 1e2, cfg.grip_force_n)
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    T = np.eye(4)  # panda_hand: z points down (towards the fingertips), y is the closing direction
    T[:3, 1], T[:3, 2] = [c, s, 0], [0, 0, -1]
    T[:3, 0] = np.cross(T[:3, 1], T[:3, 2])
    T[:3, 3] = [center[0], center[1], tip_z + TIP_M]
    robot.set_root_pose(sapien.Pose(T))
    q = np.zeros(len(joints))
    q[6:] = cfg.max_opening_m / 2
    robot.set_qpos(q)
    robot.set_qvel(np.zeros(len(joints)))
    for j, v in zip(joints, q):
        j.set_drive_target(float(v))
    z0 = [world.pose(i)[2, 3] for i in range(len(world.entities))]
    for j in joints[6:]:
        j.set_drive_target(0.0)
    for _ in range(int(0.4 / DT)):
        world.scene.step()
    lift_steps = int(0.4 / DT)
    for k in range(lift_steps + int(0.2 / DT)):
        joints[2].set_drive_target(-cfg.lift_m * min(1.0, (k + 1) / lift_steps))  # the root's z is the hand's
        world.scene.step()
    gap = float(robot.get_qpos()[6:].sum())
    rose = [i for i in range(len(world.entities)) if world.pose(i)[2, 3] - z0[i] > 0.6 * cfg.lift_m]
    world.park_gripper()
    ok = gap > 0.002 and bool(rose)
    return {"success": ok, "reason": "lifted" if ok else ("closed on nothing" if gap <= 0.002 else "slipped"),
            "gap_m": round(gap, 5), "lifted": [world.obj_ids[i] for i in rose]}
