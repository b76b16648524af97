"""The parallel-jaw gripper of the tabletop environments (`PushGrasp-v0`, `Toss-v0`), written once for both: a
guarded, force-limited top-down grasp, a push with the closed fingers, and a throw that carries the held object
through a swing and lets go by opening the fingers.

What is simulated, and with what (the originals used a UR5 with an OnRobot RG2 gripper: V-REP in VPG's
simulation, PyBullet in TossingBot's):
- **Fingers**: ManiSkill's floating Panda gripper (`panda_v2_gripper.urdf` in the mani_skill wheel): its hand and
  finger-pad collision shapes, each finger on its own prismatic joint. Opening, force and speed are the RG2's
  (OnRobot RG2 datasheet): `max_opening_m` 0.085 (VPG's V-REP model; the RG2's full stroke is 0.110, which
  the Panda's fingers cannot reach without leaving their guides), `grip_force_n` 20 N per finger (the RG2
  grips with 3-40 N), `finger_speed_m_s` 0.11 m/s for the gap (the RG2 closes at 38-127 mm/s). The fingers
  close by a ramp of their position targets at that speed under that force limit, so they squeeze what they
  meet with the grip force and no more, and they do not slam into it.
- **Friction**: the finger pads 1.0 static and dynamic (rubber), everything else PhysX's default 0.3 / 0.3 with
  restitution 0.1; PhysX averages the two bodies' coefficients, so pad on object is 0.65.
- **Guarded descent**: the open hand comes down at `descent_speed_m_s` with its vertical drive limited to
  `descent_force_n` (10 N), stops at its first contact with anything (a contact impulse between a gripper link
  and another body) and backs off `contact_backoff_m` (3 mm). A grasp that lands on top of a block therefore
  closes just clear of it and lifts off, as a real closing gripper over a packed cluster does; it neither
  ploughs the block aside nor drags it along under its load. The hand's own weight is carried by the arm
  (gravity off on the gripper's links), as a UR5 carries it.
- **The arm** is not simulated: the hand's root is driven in Cartesian space (six joints of a fixed floating
  base, stiff PD drives), and between primitives it is placed, not moved (teleported above the start of a
  motion; parked far away after it).
- **The throw** (`throw`): the held object is carried to the start of the swing with its pose in the fingers
  kept (placed, not moved: the arm's transport is idealised), then the hand swings from rest about a horizontal
  axis `swing_radius_m` up and behind the grasp point, with constant angular acceleration over `swing_s`, so that
  at the release point its grasp point moves at the commanded velocity; there the fingers open at their speed
  while the hand follows through straight on at that velocity (no longer turning; `follow_through="turning"`:
  it keeps turning at the release's angular speed, as an arm's swing does, so that the object leaves spinning
  with it and its centre of mass moves at that turn's speed where it is, not the grasp point's), and the object
  leaves when it no longer touches them. Its release velocity is
  the one it has then (`release_velocity`), set by the grasp's offset from its centre of mass, its slip and
  turn in the fingers during the swing, and the fingers' opening.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from shelftote.constants import PHYSICS_STEP_S as DT
from shelftote.tossing import FOLLOW_THROUGH

URDF = "assets/robots/panda/panda_v2_gripper.urdf"  # inside the mani_skill wheel
TIP_M = 0.1129  # panda_hand -> the finger pads' lowest point
TCP_M = 0.1034  # panda_hand -> the pads' centre (panda_hand_tcp)
PARK = (0.0, 2.0, 2.0)
PAD_FRICTION = 1.0


@dataclass(frozen=True)
class GripperSpec:
    """The gripper's physical parameters (module doc for their sources)."""

    max_opening_m: float = 0.085
    grip_force_n: float = 20.0
    finger_speed_m_s: float = 0.11
    descent_speed_m_s: float = 0.3
    descent_force_n: float = 10.0
    contact_backoff_m: float = 0.003
    lift_m: float = 0.10


def swing_axis(velocity: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The swing that moves a grasp point at `velocity` (m/s) about a horizontal axis `radius` (m) up and behind
    it: (n, the unit vector from the grasp point towards the axis, in the throwing plane and across the velocity;
    the axis's unit direction, about which the grasp point turns towards the velocity; the angular speed)."""
    v = np.asarray(velocity, np.float64)
    speed = float(np.linalg.norm(v))
    u = v / speed
    n = np.array([-u[0] * u[2], -u[1] * u[2], u[0] ** 2 + u[1] ** 2])
    n /= np.linalg.norm(n)
    axis = np.cross(u, n)
    return n, axis / np.linalg.norm(axis), speed / radius


def _rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(axis * angle).as_matrix()


class Gripper:
    """The gripper in one SAPIEN scene. `step` is the environment's physics step (it counts the engine's time)."""

    def __init__(self, scene, spec: GripperSpec, step):
        import importlib.util

        import sapien

        self.scene, self.spec, self._step = scene, spec, step
        # the asset's place in the mani_skill wheel, without importing mani_skill (and torch with it)
        pkg = os.path.dirname(importlib.util.find_spec("mani_skill").origin)
        loader = scene.create_urdf_loader()
        loader.fix_root_link = True
        self.robot = loader.load(os.path.join(pkg, URDF))
        self.joints = self.robot.get_active_joints()
        self.links = self.robot.get_links()
        self.hand = next(link for link in self.links if link.name == "panda_hand")
        pad = sapien.physx.PhysxMaterial(PAD_FRICTION, PAD_FRICTION, 0.0)
        for link in self.links:
            link.set_disable_gravity(True)
            if "finger" in link.name:
                for shape in link.get_collision_shapes():
                    shape.set_physical_material(pad)
        for j in self.joints:
            j.set_max_velocity(100.0)
        self._arm_drives(stiff=False)
        for j in self.joints[6:]:
            j.set_limits(np.array([[0.0, spec.max_opening_m / 2]]))
            j.set_drive_properties(1e3, 1e2, spec.grip_force_n)
        self._bodies = {link.entity for link in self.links}
        self.stopped_on: str | None = None  # what the last guarded descent met
        self.park()

    # --- drives -----------------------------------------------------------------------------------------------

    def _arm_drives(self, stiff: bool, z_force: float | None = None) -> None:
        """The root's six drives: moderate (placing, pushing, lifting) or the swing's; `z_force` limits the
        vertical one (the guarded descent)."""
        # the swing follows its velocity targets (damping-dominated): a stiff position drive would move the hand by
        # PhysX's position correction and leave its velocities, and what it carries, behind the motion
        k, d, f = (1e4, 1e5, 1e5) if stiff else (2e4, 2e3, 300.0)
        for i, j in enumerate(self.joints[:6]):
            if i < 3:
                j.set_drive_properties(k, d, z_force if (i == 2 and z_force is not None) else f)
            else:
                j.set_drive_properties(k / 100, d / 100, f / 10)

    def _targets(self) -> np.ndarray:
        return np.array([float(np.asarray(j.get_drive_target()).reshape(-1)[0]) for j in self.joints])

    def _set_targets(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        for i, j in enumerate(self.joints):
            j.set_drive_target(float(q[i]))
            j.set_drive_velocity_target(0.0 if qd is None else float(qd[i]))

    def gap(self) -> float:
        return float(self.robot.get_qpos()[6:].sum())

    # --- placing ----------------------------------------------------------------------------------------------

    def place(self, center_xy, direction, tip_z: float, opening: float) -> np.ndarray:
        """The hand above (center, tip_z), its fingers closing along `direction`, `opening` apart; the root's frame
        (4x4) is returned: its x, y, z joints move the hand along that frame's axes (z down)."""
        import sapien

        d = np.array([direction[0], direction[1], 0.0])
        T = np.eye(4)  # panda_hand: z down towards the fingertips, y the closing direction
        T[:3, 1], T[:3, 2] = d, [0, 0, -1]
        T[:3, 0] = np.cross(T[:3, 1], T[:3, 2])
        T[:3, 3] = [center_xy[0], center_xy[1], tip_z + TIP_M]
        self.robot.set_root_pose(sapien.Pose(T))
        q = np.zeros(len(self.joints))
        q[6:] = opening / 2
        self.robot.set_qpos(q)
        self.robot.set_qvel(np.zeros(len(self.joints)))
        self._arm_drives(stiff=False)
        self._set_targets(q)
        self.frame = T
        return T

    def park(self) -> None:
        import sapien

        self.robot.set_root_pose(sapien.Pose(list(PARK)))
        self.robot.set_qpos(np.zeros(len(self.joints)))
        self.robot.set_qvel(np.zeros(len(self.joints)))
        self._arm_drives(stiff=False)
        self._set_targets(np.zeros(len(self.joints)))

    # --- motions ----------------------------------------------------------------------------------------------

    def move(self, targets: np.ndarray, seconds: float, wait_s: float = 0.3) -> None:
        """Drive the root's x, y, z (in its frame) linearly to `targets` over `seconds`, then until the hand is
        within 1 mm of them (at most `wait_s` more: an obstacle may stop it)."""
        start = self._targets()
        n = max(1, int(seconds / DT))
        for k in range(n):
            q = start.copy()
            q[:3] = start[:3] + (targets - start[:3]) * (k + 1) / n
            self._set_targets(q)
            self._step()
        for _ in range(int(wait_s / DT)):
            if np.abs(self.robot.get_qpos()[:3] - targets).max() < 0.001:
                break
            self._step()

    def guarded_descent(self, depth: float) -> float:
        """Down by at most `depth` (m) at the descent speed, the vertical drive limited to the descent force;
        stops at its first contact with anything (`stopped_on` names what it met; None when it went the whole
        way) and backs off `contact_backoff_m`. Returns how far it went down."""
        s = self.spec
        self._arm_drives(stiff=False, z_force=s.descent_force_n)
        q = self._targets()
        qd = np.zeros(len(self.joints))
        z0 = q[2]
        qd[2] = s.descent_speed_m_s
        self.stopped_on = None
        for _ in range(int(np.ceil(depth / (s.descent_speed_m_s * DT)))):
            q[2] = min(q[2] + s.descent_speed_m_s * DT, z0 + depth)
            qd[2] = 0.0 if q[2] >= z0 + depth else s.descent_speed_m_s
            self._set_targets(q, qd)
            self._step()
            self.stopped_on = self.in_contact()
            if self.stopped_on:
                # stop on contact and back off, so that the fingers close just clear of what they touched
                # instead of dragging it along under the descent's load
                q[2] = float(self.robot.get_qpos()[2]) - s.contact_backoff_m
                break
        else:
            q[2] = float(self.robot.get_qpos()[2])
        self._set_targets(q)
        for _ in range(int(0.05 / DT)):  # let it come to rest
            self._step()
        self._arm_drives(stiff=False)
        return float(self.robot.get_qpos()[2]) - z0

    def _contacts(self):
        """(the other body's entity, the contact's points) of every contact between a gripper link and a body
        outside the gripper now."""
        for c in self.scene.get_contacts():
            a, b = c.bodies[0].entity, c.bodies[1].entity
            if (a in self._bodies) != (b in self._bodies):
                yield (b if a in self._bodies else a), c.points

    def in_contact(self) -> str | None:
        """The name of a body outside the gripper that one of its links presses on now (None: none)."""
        for other, points in self._contacts():
            if any(np.linalg.norm(p.impulse) > 0 for p in points):
                return other.name
        return None

    def close(self, max_s: float = 1.2) -> None:
        """Close at the fingers' speed under the grip force, until they stop (on an object, or shut)."""
        s = self.spec
        q = self._targets()
        per_step = s.finger_speed_m_s / 2 * DT  # each finger moves half the gap's speed
        still = 0
        prev = self.gap()
        for _ in range(int(max_s / DT)):
            q[6:] = np.maximum(q[6:] - per_step, 0.0)
            self._set_targets(q)
            self._step()
            g = self.gap()
            still = still + 1 if abs(prev - g) < 1e-5 else 0
            prev = g
            if (q[6:] == 0).all() and still > int(0.05 / DT):
                break
        q[6:] = 0.0
        self._set_targets(q)

    def top_down_grasp(self, p_xy, direction, tip_z: float, objects: list) -> tuple[bool, int | None, float]:
        """The open hand above (p_xy, tip_z) closing along `direction`, a guarded descent to tip_z (or first
        contact), close, lift `lift_m`. Returns (success: the fingers stopped more than 2 mm apart, the index of
        the object that rose most or None, how far it rose). The hand is left holding it."""
        s = self.spec
        z_before = [e.get_pose().p[2] for e in objects]
        approach = 0.15
        self.place(p_xy, direction, tip_z + approach, s.max_opening_m)
        self.guarded_descent(approach)
        self.close()
        q = self._targets()
        self.move(np.array([q[0], q[1], q[2] - s.lift_m]), 0.5)  # up: the root's z points down
        for _ in range(int(0.15 / DT)):
            self._step()
        success = self.gap() > 0.002
        if not objects or not success:
            return success, None, 0.0
        rise, k = max((e.get_pose().p[2] - z0, k) for k, (e, z0) in enumerate(zip(objects, z_before)))
        return success, k, float(rise)

    def push(self, start_xy, direction, tip_z: float, length: float, speed: float) -> None:
        """The closed fingers' broad side facing `direction`, down to tip_z at start_xy (a guarded descent: it stops
        on what it lands on), then `length` along `direction` at `speed`, then up."""
        d = np.asarray(direction, np.float64)
        side = np.array([-d[1], d[0]])
        T = self.place(start_xy, side, tip_z + 0.1, 0.0)
        self.guarded_descent(0.1)
        local = np.array([length * d @ T[:2, 0], length * d @ T[:2, 1]])
        z = self._targets()[2]
        self.move(np.array([local[0], local[1], z]), max(length / speed, DT))
        self.move(np.array([local[0], local[1], 0.0]), 0.2)

    # --- the grasp point ----------------------------------------------------------------------------------------

    def tcp(self) -> np.ndarray:
        """The grasp point's pose now: panda_hand moved along its z to the pads' centre."""
        H = self.hand.get_entity_pose().to_transformation_matrix().astype(np.float64)
        H[:3, 3] = H[:3, 3] + H[:3, 2] * TCP_M
        return H

    def touching(self, entity) -> bool:
        """Whether `entity` is in contact with any of the gripper's links now."""
        return any(other is entity and any(np.linalg.norm(p.impulse) > 0 or p.separation < 1e-4 for p in points)
                   for other, points in self._contacts())

    # --- the throw ----------------------------------------------------------------------------------------------

    def _hand_pose_for_tcp(self, tcp: np.ndarray) -> np.ndarray:
        H = tcp.copy()
        H[:3, 3] = tcp[:3, 3] - tcp[:3, 2] * TCP_M
        return H

    def _joints_for(self, hand: np.ndarray) -> np.ndarray:
        """The root's six joint values that put panda_hand at `hand` (the root frame `self.frame`; the joints are
        x, y, z translations then rotations about the moving x, y, z axes)."""
        from scipy.spatial.transform import Rotation

        M = np.linalg.inv(self.frame) @ hand
        return np.concatenate([M[:3, 3], Rotation.from_matrix(M[:3, :3]).as_euler("XYZ")])

    def throw(self, obj, rel: np.ndarray, release_tcp: np.ndarray, velocity: np.ndarray, swing_radius: float,
              swing_s: float, open_s: float = 0.1, follow_through: str = "straight") -> dict:
        """Swing the held object `obj` (its pose `rel` in the grasp point's frame) so that the grasp point passes
        `release_tcp` (4x4) moving at `velocity` (m/s), opening the fingers there (module doc); while they open
        the hand goes on straight at that velocity (`follow_through="straight"`) or keeps turning about the
        swing's axis at the release's angular speed (`"turning"`, as an arm's swing does). Returns
        {"release_velocity": the object's centre-of-mass velocity when it left the fingers (or when `open_s` was
        up), "release_angular_velocity", "separated_after_s": seconds from the release point to separation
        (None: still touching), "hand_velocity": the grasp point's velocity at the release point}. The gripper
        is parked afterwards; the object flies on from where it is."""
        import sapien

        v = np.asarray(velocity, np.float64)
        n, axis, omega = swing_axis(v, swing_radius)
        center = release_tcp[:3, 3] + swing_radius * n  # on the swing's axis
        alpha = omega / swing_s  # constant angular acceleration from rest

        if follow_through not in FOLLOW_THROUGH:
            raise ValueError(f"follow_through must be one of {', '.join(FOLLOW_THROUGH)}, got {follow_through!r}")

        def tcp_at(t: float) -> np.ndarray:  # t from the swing's start at rest; the release point at t = swing_s
            H = np.eye(4)
            if t > swing_s and follow_through == "straight":  # on at the release velocity, no longer turning
                H[:3, :3] = release_tcp[:3, :3]
                H[:3, 3] = release_tcp[:3, 3] + v * (t - swing_s)
                return H
            # the swing: from rest at constant angular acceleration to the release point; then on at its speed
            angle = alpha * t * t / 2 - omega * swing_s / 2 if t <= swing_s else omega * (t - swing_s)
            R = _rotation_about(axis, angle)
            H[:3, :3] = R @ release_tcp[:3, :3]
            H[:3, 3] = center + R @ (release_tcp[:3, 3] - center)
            return H

        # the root frame: the hand at the release point, so that the joints stay near zero through the swing
        hand_release = self._hand_pose_for_tcp(release_tcp)
        self.frame = hand_release
        self.robot.set_root_pose(sapien.Pose(hand_release))
        q0 = self._targets()
        q = np.concatenate([self._joints_for(self._hand_pose_for_tcp(tcp_at(0.0))), q0[6:]])
        self.robot.set_qpos(np.concatenate([q[:6], self.robot.get_qpos()[6:]]))
        self.robot.set_qvel(np.zeros(len(self.joints)))
        self._arm_drives(stiff=True)
        self._set_targets(q)
        start = tcp_at(0.0) @ rel
        obj.set_pose(sapien.Pose(start))
        rb = obj.find_component_by_type(sapien.physx.PhysxRigidDynamicComponent)
        rb.set_linear_velocity(np.zeros(3, np.float32))
        rb.set_angular_velocity(np.zeros(3, np.float32))
        rb.set_linear_damping(0.0)
        rb.set_angular_damping(0.0)
        cmass = rb.get_cmass_local_pose()
        com = lambda: np.asarray((obj.get_pose() * cmass).p, np.float64)  # noqa: E731

        n_swing = int(round(swing_s / DT))
        fingers = q[6:].copy()
        per_step = self.spec.finger_speed_m_s / 2 * DT
        out = {"release_velocity": None, "release_angular_velocity": None, "separated_after_s": None,
               "hand_velocity": None}
        prev_tcp = tcp_at(0.0)[:3, 3]
        nxt = self._joints_for(self._hand_pose_for_tcp(tcp_at(DT)))
        for k in range(1, n_swing + int(open_s / DT) + 1):
            cur, nxt = nxt, self._joints_for(self._hand_pose_for_tcp(tcp_at((k + 1) * DT)))
            if k == n_swing + 1:  # the release point: let go, open from where the fingers are
                fingers = np.asarray(self.robot.get_qpos()[6:], np.float64)
            if k > n_swing:
                fingers = np.minimum(fingers + per_step, self.spec.max_opening_m / 2)
            opening = k > n_swing and (fingers < self.spec.max_opening_m / 2).any()
            speed_f = self.spec.finger_speed_m_s / 2 if opening else 0.0  # the fingers track their speed too
            self._set_targets(np.concatenate([cur, fingers]), np.concatenate([(nxt - cur) / DT, [speed_f, speed_f]]))
            self._step()
            p = self.tcp()[:3, 3]
            if k == n_swing:
                out["hand_velocity"] = ((p - prev_tcp) / DT).tolist()
            prev_tcp = p
            if k > n_swing and not self.touching(obj):
                out["separated_after_s"] = (k - n_swing) * DT
                break
        out["release_velocity"] = np.asarray(rb.get_linear_velocity(), np.float64).tolist()
        out["release_angular_velocity"] = np.asarray(rb.get_angular_velocity(), np.float64).tolist()
        out["release_com"] = com().tolist()
        self.park()
        return out
