"""The throwing benchmark's definitions (TossingBot, Zeng et al. RSS 2019; thesis Chapter 5): the frame, the
picking workspace, the target boxes, the objects, the ballistic release speed and the throw logs
(`throws.csv`) that `shelftote eval --task throw` writes and `shelftote score throw` reads.

Frame (meters): the robot's base at the origin, z up, the picking workspace's plane at z = 0. The picking
workspace (a bin on a platform) is x in [-0.95, -0.05], y in [-0.35, 0.35] (0.9 m x 0.7 m), seen as a 180 x 140
heightmap at 5 mm; the boxes stand on the floor, 0.30 m below that plane (`FLOOR_Z`), on the other side of the
base, beyond a UR5's reach (0.85 m), so that a throw released at c_h comes down into them. The original's layout
is not published; ours, recorded here:
- 12 target boxes (`BOXES["train"]`), 20 cm tall, 25 cm (along y) x 15 cm (along x) openings (inner), walls
  1.5 cm thick, in a 4 x 3 grid: x = 1.00, 1.25, 1.50, 1.75 m, y = -0.30, 0.00, 0.30 m (row-major: box 0 at
  x = 1.00, y = -0.30; box 1 at x = 1.00, y = 0.00; ...);
- 12 other locations for the unseen-locations test (`BOXES["unseen"]`): the same grid shifted by (+0.125, +0.15)
  m, so that no location coincides with a training one.
A box's target point is the middle of its opening (its centre at z = FLOOR_Z + 0.20 = -0.10).

Release (the thesis's throwing primitive): the gripper's grasp point at c_d = 0.7 m from the base on the line
to the target, c_h = 0.04 m above the workspace plane, moving at speed v at 45 degrees upwards towards the
target. Ballistic speed (eq. 5.2; the landing height below the release is z_r - z_p, the horizontal distance d):
    v_hat = sqrt(g d^2 / (d + z_r - z_p)),
which a drag-free point released at 45 degrees needs to pass through the target point.

Objects (a name, rigid parts: kind, size, offset from the object frame, density; the centre of mass follows):
- training ("seen"): `ball` 4 cm diameter; `cube` 4 cm; `rod` 3 cm x 16 cm (diameter x length); `hammer` a 2 cm x
  12 cm rod and a 10 x 4 x 2.5 cm block (head) at its end, 16 cm long;
- test ("unseen", ours, each with its mass off the centre): `mallet` a 2 cm x 14 cm rod with a 4.5 cm x 6 cm
  cylinder across its end; `bracket` an L of two 9 x 3 x 2 cm bars, one of them dense; `weighted-rod` a 3 cm x
  16 cm rod whose last third is dense; `dumbbell` a 4.5 cm and a 2.5 cm ball on a 1.5 cm x 9 cm bar.
Densities (kg/m^3): foam 150 (the ball), wood-like 600 (cube, rod, handles), dense parts 2400 (hammer head, mallet head, the
dense bar, the weighted third, the large ball). The heightmap sees them; 12 copies with random colors are
dropped into the bin per scene."""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError
from .textfiles import csv_lines

WORKSPACE_M = ((-0.95, -0.05), (-0.35, 0.35), (0.0, 0.3))
PIXEL_M = 0.005
HEIGHTMAP_SHAPE = (140, 180)  # rows (y), columns (x)
RELEASE_DISTANCE_M = 0.7  # c_d
RELEASE_HEIGHT_M = 0.04  # c_h
RELEASE_ANGLE_DEG = 45.0
# the hand while the fingers open at the release point: straight on at the release velocity, or turning on at
# the swing's angular speed (generators.envs.gripper.Gripper.throw)
FOLLOW_THROUGH = ("straight", "turning")
GRAVITY = 9.81
FLOOR_Z = -0.30
BOX_HEIGHT_M = 0.20
BOX_OPENING_M = (0.15, 0.25)  # along x, along y (inner)
BOX_WALL_M = 0.015
_GRID_X = (1.00, 1.25, 1.50, 1.75)
_GRID_Y = (-0.30, 0.00, 0.30)
BOXES = {
    "train": tuple((x, y) for x in _GRID_X for y in _GRID_Y),
    "unseen": tuple((x + 0.125, y + 0.15) for x in _GRID_X for y in _GRID_Y),
}
N_COPIES = 12
FOAM, LIGHT, DENSE = 150.0, 600.0, 2400.0


@dataclass(frozen=True)
class Part:
    kind: str  # sphere | box | cylinder (axis along the object's x)
    size: tuple  # sphere (radius,), box half sizes (x, y, z), cylinder (radius, half_length)
    offset: tuple  # centre in the object frame (m)
    density: float


def _rod(radius, length, x0, density):
    return Part("cylinder", (radius, length / 2), (x0 + length / 2, 0.0, 0.0), density)


OBJECTS: dict[str, tuple[Part, ...]] = {
    "ball": (Part("sphere", (0.02,), (0, 0, 0), FOAM),),
    "cube": (Part("box", (0.02, 0.02, 0.02), (0, 0, 0), LIGHT),),
    "rod": (_rod(0.015, 0.16, -0.08, LIGHT),),
    "hammer": (_rod(0.01, 0.12, -0.08, LIGHT), Part("box", (0.02, 0.05, 0.0125), (0.06, 0.0, 0.0), DENSE)),
    "mallet": (_rod(0.01, 0.14, -0.08, LIGHT), Part("cylinder", (0.0225, 0.03), (0.06, 0.0, 0.0), DENSE)),
    "bracket": (Part("box", (0.045, 0.015, 0.01), (0.0, 0.0, 0.0), LIGHT),
                Part("box", (0.015, 0.03, 0.01), (0.03, 0.045, 0.0), DENSE)),
    "weighted-rod": (_rod(0.015, 0.1067, -0.08, LIGHT), _rod(0.015, 0.0533, 0.0267, DENSE)),
    "dumbbell": (Part("sphere", (0.0225,), (-0.045, 0, 0), DENSE), Part("box", (0.045, 0.0075, 0.0075), (0, 0, 0), LIGHT),
                 Part("sphere", (0.0125,), (0.045, 0, 0), LIGHT)),
}
SEEN = ("ball", "cube", "rod", "hammer")
UNSEEN = ("mallet", "bracket", "weighted-rod", "dumbbell")
OBJECT_SETS = {"balls": ("ball",), "cubes": ("cube",), "rods": ("rod",), "hammers": ("hammer",), "seen": SEEN,
               "unseen": UNSEEN}


def part_volume(p: Part) -> float:
    if p.kind == "sphere":
        return 4 / 3 * math.pi * p.size[0] ** 3
    if p.kind == "box":
        return 8 * p.size[0] * p.size[1] * p.size[2]
    return math.pi * p.size[0] ** 2 * 2 * p.size[1]


def mass_properties(name: str) -> tuple[float, np.ndarray]:
    """(mass kg, centre of mass in the object frame) of an object."""
    parts = OBJECTS[name]
    m = np.array([part_volume(p) * p.density for p in parts])
    c = np.array([p.offset for p in parts], np.float64)
    return float(m.sum()), (m[:, None] * c).sum(0) / m.sum()


AIR_DENSITY = 1.2  # kg/m^3


def part_area(p: Part) -> float:
    if p.kind == "sphere":
        return 4 * math.pi * p.size[0] ** 2
    if p.kind == "box":
        a, b, c = (2 * x for x in p.size)
        return 2 * (a * b + b * c + a * c)
    r, h = p.size[0], 2 * p.size[1]
    return 2 * math.pi * r * (r + h)


def drag_params(name: str) -> tuple[float, float]:
    """(drag coefficient, reference area m^2) of the optional quadratic drag F = -1/2 rho Cd A |v| v: a sphere
    0.47 over its cross-section; the other objects 1.0 over a quarter of their parts' surface (the mean
    projected area of a convex body, Cauchy's formula)."""
    parts = OBJECTS[name]
    if len(parts) == 1 and parts[0].kind == "sphere":
        return 0.47, math.pi * parts[0].size[0] ** 2
    return 1.0, sum(part_area(p) for p in parts) / 4


def target_point(boxes: str, k: int) -> np.ndarray:
    x, y = BOXES[boxes][k]
    return np.array([x, y, FLOOR_Z + BOX_HEIGHT_M])


def release_point(target: np.ndarray) -> np.ndarray:
    """The grasp point's position at release: c_d from the base towards the target, c_h high."""
    u = np.asarray(target[:2], np.float64) / np.linalg.norm(target[:2])
    return np.array([u[0] * RELEASE_DISTANCE_M, u[1] * RELEASE_DISTANCE_M, RELEASE_HEIGHT_M])


def ballistic_speed(release: np.ndarray, target: np.ndarray, g: float = GRAVITY) -> float:
    """The speed at 45 degrees upwards from `release` that passes a drag-free point through `target` (eq. 5.2)."""
    d = float(np.linalg.norm(np.asarray(target[:2]) - np.asarray(release[:2])))
    drop = float(release[2] - target[2])
    den = d + drop
    if den <= 0:
        raise ValueError("target out of reach at 45 degrees")
    return math.sqrt(g * d * d / den)


def release_velocity(release: np.ndarray, target: np.ndarray, speed: float) -> np.ndarray:
    u = (np.asarray(target[:2], np.float64) - release[:2])
    u /= np.linalg.norm(u)
    c = math.cos(math.radians(RELEASE_ANGLE_DEG))
    return np.array([u[0] * c, u[1] * c, math.sin(math.radians(RELEASE_ANGLE_DEG))]) * speed


LANDINGS = ("crossing", "free-flight")  # which landing point a throw's hindsight label is computed from


def free_flight_crossing(p: np.ndarray, v: np.ndarray, z: float, drag_per_mass: float = 0.0, g: float = GRAVITY,
                         dt: float = 1 / 240, max_s: float = 5.0) -> np.ndarray | None:
    """Where a point at `p` moving at `v` comes down through the plane at height `z` in free flight: under gravity
    and, with `drag_per_mass` (1/2 rho Cd A / m, 1/m) > 0, the quadratic drag -drag_per_mass |v| v; stepped as the
    simulator steps a free body (semi-implicit Euler, steps of `dt`: the velocity first, then the position), so that
    it continues a simulated flight where the simulator would have, and interpolated to the plane. None when its
    path does not come down through `z` within `max_s` (it is below `z` already and falling, for one)."""
    p, v = np.asarray(p, np.float64).copy(), np.asarray(v, np.float64).copy()
    if p[2] < z and v[2] <= 0:
        return None
    for _ in range(int(max_s / dt)):
        a = -drag_per_mass * np.linalg.norm(v) * v
        a[2] -= g
        v = v + a * dt
        q = p + v * dt
        if p[2] >= z > q[2]:
            return p + (p[2] - z) / (p[2] - q[2]) * (q - p)
        p = q
    return None


def box_of(point: np.ndarray, boxes: str) -> int:
    """The box (index) whose inside holds `point` (an object's resting centre of mass): within its opening
    and below its rim; -1 otherwise (the floor, a rim, anywhere else)."""
    hx, hy = BOX_OPENING_M[0] / 2, BOX_OPENING_M[1] / 2
    for k, (x, y) in enumerate(BOXES[boxes]):
        if abs(point[0] - x) < hx and abs(point[1] - y) < hy and \
                FLOOR_Z - 0.01 < point[2] < FLOOR_Z + BOX_HEIGHT_M - 0.005:
            return k
    return -1


# --- throw logs -------------------------------------------------------------------------------------------------

THROWS_HEADER = ["set", "step", "object", "grasp_success", "target_box", "landed_box", "release_speed",
                 "ballistic_speed"]


@dataclass
class ThrowRow:
    set: str
    step: int
    object: str  # the grasped object's name; "" when nothing was grasped
    grasp_success: bool
    target_box: int
    landed_box: int  # -1: not in a box (or nothing thrown)
    release_speed: float  # m/s; NaN when nothing was thrown
    ballistic_speed: float
    line: int = 0

    @property
    def throw_success(self) -> bool:
        return self.grasp_success and self.landed_box == self.target_box


def write_throws_csv(path, rows: list[ThrowRow]) -> None:
    from .atomic import atomic_file

    buf = io.StringIO()
    buf.write(",".join(THROWS_HEADER) + "\n")
    for r in rows:
        buf.write(f"{r.set},{r.step},{r.object},{int(r.grasp_success)},{r.target_box},{r.landed_box},"
                  f"{r.release_speed:.6g},{r.ballistic_speed:.6g}\n")
    with atomic_file(path) as f:
        f.write(buf.getvalue())


def read_throws_csv(path) -> list[ThrowRow]:
    """A throw log: one row per step (`set,step,object,grasp_success,target_box,landed_box,release_speed,
    ballistic_speed`; set one of OBJECT_SETS, object one of OBJECTS or empty, boxes 0-11 (landed -1 too))."""
    path = Path(path)
    lines = csv_lines(path, THROWS_HEADER)
    out = []
    for row, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        parts = [p.strip() for p in line.split(",")]
        try:
            if len(parts) != len(THROWS_HEADER):
                raise ValueError(f"expected {len(THROWS_HEADER)} columns, got {len(parts)}")
            s, step, obj, gs, tb, lb, rs, bs = parts
            if s not in OBJECT_SETS:
                raise ValueError(f"set must be one of {', '.join(OBJECT_SETS)}, got {s!r}")
            if obj and obj not in OBJECTS:
                raise ValueError(f"unknown object {obj!r}")
            if gs not in ("0", "1"):
                raise ValueError(f"grasp_success must be 0 or 1, got {gs!r}")
            step, tb, lb = int(step), int(tb), int(lb)
            rs, bs = float(rs), float(bs)
            if step < 0 or not 0 <= tb < 12 or not -1 <= lb < 12:
                raise ValueError("step must be >= 0, target_box 0-11, landed_box -1-11")
            if gs == "1" and (not obj or not math.isfinite(rs) or not math.isfinite(bs)):
                raise ValueError("a successful grasp needs its object and finite speeds")
            if gs == "1" and not (0 < rs <= 20 and 0 < bs <= 20):
                raise ValueError(f"release and ballistic speeds must be in (0, 20] m/s, got {rs:g} and {bs:g}")
            if gs == "0" and lb != -1:
                raise ValueError("nothing was thrown (grasp_success 0), so landed_box must be -1")
        except ValueError as e:
            msg = str(e) if "invalid literal" not in str(e) and "could not convert" not in str(e) else \
                "non-numeric value"
            raise InputError(path, msg, row=row) from None
        out.append(ThrowRow(s, step, obj, gs == "1", tb, lb, rs, bs, row))
    return out
