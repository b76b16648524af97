"""The pushing-for-grasping benchmark's files (Zeng et al., "Learning Synergies between Pushing and Grasping",
IROS 2018; thesis Chapter 4): the original simulator's test cases, the toy-block meshes, and the action logs
`shelftote eval --task push-grasp` writes and `shelftote score push-grasp` reads.

Frames and units as the original simulator's: meters, the workspace x in [-0.724, -0.276], y in [-0.224, 0.224],
z in [-0.0001, 0.4], seen as a 224 x 224 heightmap at 2 mm per pixel (row = y, column = x, not flipped).

Test case file (`test-10-obj-NN.txt`), one object a line: mesh file (only its name, `N.obj`, matters), color
r g b in [0, 1], position x y z, orientation as three angles (rad) that compose as R = Rx(a) Ry(b) Rz(c) and turn
the frame the original simulator gave the shape on import; `MESH_AXES` maps that frame to the mesh's. Objects
outside the workspace are parked (the files hold 10 lines, the cases 3 to 6 objects) and are left out.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError
from .textfiles import csv_lines, read_lines

def data_dir() -> Path:
    """The blocks and test cases: $SHELFTOTE_VPG_DATA, else the downloaded `vpg2018` dataset."""
    env = os.environ.get("SHELFTOTE_VPG_DATA")
    if env:
        return Path(env)
    from .paths import data_dir as root

    return root() / "vpg2018" / "raw"


WORKSPACE_M = ((-0.724, -0.276), (-0.224, 0.224), (-0.0001, 0.4))
PIXEL_M = 0.002
HEIGHTMAP_SIZE = 224
BLOCK_MESHES = ("0.obj", "1.obj", "2.obj", "3.obj", "4.obj", "6.obj", "7.obj", "8.obj")
CASE_OBJECTS = (4, 5, 3, 5, 5, 6, 3, 6, 6, 5, 4)  # the 11 challenging arrangements, files 00-10
MAX_NO_CHANGE = 10  # the original's: a run restarts when no_change_count[0] + no_change_count[1] > 10
# rows: the simulator frame's x, y, z axes written in the mesh's axes. Fitted to the 11 test cases: of the maps
# that rest every in-workspace object 0.8-1.0 mm above the table (the data README's maps do that too), these are
# the ones under which no two objects interpenetrate (the README's put 200 cm^3 of 0.obj inside its neighbours:
# the two prisms of case 03 nest only this way, and case 09's 8.obj only rests in the two 1.obj grooves this way).
# 2.obj (a 25 mm thick square plate with chamfered corners) has its square's sides turned 15.39 degrees about the
# mesh's x axis; the simulator's frame has them along its axes (the plate then rests 1 mm above the table, not 4 mm
# inside it on a corner). The other symmetric blocks use the identity.
_C2, _S2 = math.cos(math.radians(15.39)), math.sin(math.radians(15.39))
MESH_AXES = {
    "0.obj": ((0, 0, 1), (0, 1, 0), (-1, 0, 0)),
    "1.obj": ((0, 0, 1), (0, 1, 0), (-1, 0, 0)),
    "2.obj": ((1, 0, 0), (0, _C2, _S2), (0, -_S2, _C2)),
    "7.obj": ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    "8.obj": ((0, 0, -1), (0, 1, 0), (1, 0, 0)),
}
# the original's object colors (Tableau 10), in its order: blue, green, brown, orange, yellow, gray, red,
# purple, cyan, pink; random scenes take them in turn
PALETTE = ((78, 121, 167), (89, 161, 79), (156, 117, 95), (242, 142, 43), (237, 201, 72), (186, 176, 172),
           (255, 87, 89), (176, 122, 161), (118, 183, 178), (255, 157, 167))


@dataclass(frozen=True)
class CaseObject:
    mesh: str  # "N.obj"
    color: tuple[float, float, float]  # in [0, 1]
    position: tuple[float, float, float]  # m, the original simulator's frame
    euler: tuple[float, float, float]  # rad, R = Rx Ry Rz


def in_workspace(p) -> bool:
    (x0, x1), (y0, y1), _ = WORKSPACE_M
    return x0 <= p[0] <= x1 and y0 <= p[1] <= y1 and -0.05 <= p[2] <= 0.4


def euler_xyz(a: float, b: float, c: float) -> np.ndarray:
    """R = Rx(a) Ry(b) Rz(c) (rotations about the moving axes: X, then Y, then Z)."""
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    Rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    Ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    Rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return Rx @ Ry @ Rz


def mesh_to_world(obj: CaseObject) -> np.ndarray:
    """4x4 pose of the mesh (its own frame) in the simulator's world: R_sim @ A, A the mesh's axis map."""
    T = np.eye(4)
    A = np.asarray(MESH_AXES.get(obj.mesh, np.eye(3)), dtype=np.float64)
    T[:3, :3] = euler_xyz(*obj.euler) @ A
    T[:3, 3] = obj.position
    return T


def read_test_case(path: str | Path) -> list[CaseObject]:
    """The objects of a test case file inside the workspace (parked ones left out)."""
    path = Path(path)
    out = []
    for row, line in enumerate(read_lines(path), start=1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != 10:
            raise InputError(path, f"expected 10 fields (mesh, r g b, x y z, three angles), got {len(parts)}", row=row)
        mesh = Path(parts[0].replace("\\", "/")).name
        if mesh not in BLOCK_MESHES:
            raise InputError(path, f"unknown mesh {mesh!r} (the blocks are {', '.join(BLOCK_MESHES)})", row=row)
        try:
            v = [float(x) for x in parts[1:]]
        except ValueError:
            raise InputError(path, f"non-numeric value in {line.strip()[:60]!r}", row=row) from None
        if not all(math.isfinite(x) for x in v):
            raise InputError(path, "values must be finite", row=row)
        if not all(0 <= c <= 1 for c in v[:3]):
            raise InputError(path, f"colors must lie in [0, 1], got {v[:3]}", row=row)
        obj = CaseObject(mesh, tuple(v[:3]), tuple(v[3:6]), tuple(v[6:9]))
        if in_workspace(obj.position):
            out.append(obj)
    if not out:
        raise InputError(path, "no object inside the workspace")
    return out


# --- action logs ------------------------------------------------------------------------------------------------

ACTIONS_HEADER = ["case", "run", "step", "primitive", "rotation", "y", "x", "grasp_success", "changed"]
PRIMITIVES = ("push", "grasp")


@dataclass
class ActionRow:
    case: str
    run: int
    step: int
    primitive: str
    rotation: int
    y: int
    x: int
    grasp_success: bool
    changed: bool
    line: int = 0  # the row's line in the file it was read from (0: not read from a file)


def write_actions_csv(path: str | Path, rows: list[ActionRow]) -> None:
    from .atomic import atomic_file

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(ACTIONS_HEADER)
    for r in rows:
        w.writerow([r.case, r.run, r.step, r.primitive, r.rotation, r.y, r.x, int(r.grasp_success), int(r.changed)])
    with atomic_file(path) as f:
        f.write(buf.getvalue())


def _bool(s: str) -> bool:
    if s.strip() in ("1", "true", "True"):
        return True
    if s.strip() in ("0", "false", "False"):
        return False
    raise ValueError(f"expected 0 or 1, got {s.strip()!r}")


def read_actions_csv(path: str | Path) -> list[ActionRow]:
    """An action log: one row per executed action, `case,run,step,primitive,rotation,y,x,grasp_success,changed`
    (primitive push or grasp, rotation 0-15, y and x heightmap pixels 0-223, the two flags 0 / 1)."""
    path = Path(path)
    lines = csv_lines(path, ACTIONS_HEADER)
    out = []
    for row, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        parts = line.split(",")
        try:
            if len(parts) != len(ACTIONS_HEADER):
                raise ValueError(f"expected {len(ACTIONS_HEADER)} columns, got {len(parts)}")
            case, run, step, prim, rot, y, x, gs, ch = parts
            run, step, rot, y, x = (int(v) for v in (run, step, rot, y, x))
            if prim.strip() not in PRIMITIVES:
                raise ValueError(f"primitive must be push or grasp, got {prim.strip()!r}")
            if not 0 <= rot < 16 or not 0 <= y < HEIGHTMAP_SIZE or not 0 <= x < HEIGHTMAP_SIZE or run < 0 or step < 0:
                raise ValueError("rotation must be 0-15, y and x 0-223, run and step >= 0")
            r = ActionRow(case.strip(), run, step, prim.strip(), rot, y, x, _bool(gs), _bool(ch), row)
            if r.primitive == "push" and r.grasp_success:
                raise ValueError("a push cannot be a successful grasp")
        except ValueError as e:
            msg = str(e) if "invalid literal" not in str(e) else "non-integer value"
            raise InputError(path, msg, row=row) from None
        out.append(r)
    return out
