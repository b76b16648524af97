"""The object catalogue: the 39 APC 2016 products, in the order of the original `objectNames.mat`.

Object id = 1-based index in that order (the original label images store `6 * id`).

Symmetry and properties are ours, defined from each product's shape, because the original `objects.mat`
(per-axis symmetry and the deformable / no-depth / thin flags) was never published. `apc16_symmetry` gives
the rotational symmetry order about the model's x, y, z axes as the original evaluator reads it
(0 none, 90 square, 180 axis, 360 radial); `size_m` gives the extents along x, y, z of the product
(the axis convention of our procedural models: the longest side along x, a cylinder's axis along z).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .constants import N_OBJECTS
from .errors import InputError

SHAPES = ("box", "cylinder", "sphere", "bag", "flat", "irregular")
PROPERTY_FLAGS = ("deformable", "thin", "no_depth", "porous")


@dataclass(frozen=True)
class CatalogObject:
    """One product. `model_path` is None where no scan is available (a procedural model stands in)."""

    obj_id: int
    name: str
    shape: str
    size_m: tuple[float, float, float]
    mass_kg: float
    symmetry: tuple[int, int, int]
    flags: frozenset[str] = field(default_factory=frozenset)
    model_path: Path | None = None

    @property
    def properties(self) -> dict:
        props = {f: (f in self.flags) for f in PROPERTY_FLAGS}
        props.update(mass_kg=self.mass_kg, shape=self.shape, size_m=list(self.size_m))
        return props

    def is_(self, flag: str) -> bool:
        if flag not in PROPERTY_FLAGS:
            raise KeyError(flag)
        return flag in self.flags


# name, shape, size (x, y, z) m, mass kg, apc16 symmetry (x, y, z), flags
_TABLE = [
    ("barkely_hide_bones", "box", (0.20, 0.13, 0.05), 0.30, (180, 180, 180), ""),
    ("cherokee_easy_tee_shirt", "bag", (0.26, 0.20, 0.05), 0.20, (0, 0, 0), "deformable"),
    ("clorox_utility_brush", "irregular", (0.25, 0.09, 0.07), 0.15, (0, 0, 0), "porous"),
    ("cloud_b_plush_bear", "irregular", (0.25, 0.15, 0.12), 0.25, (0, 0, 0), "deformable porous"),
    ("command_hooks", "box", (0.19, 0.12, 0.04), 0.10, (180, 180, 180), ""),
    ("cool_shot_glue_sticks", "box", (0.19, 0.09, 0.025), 0.12, (180, 180, 180), "thin"),
    ("crayola_24_ct", "box", (0.14, 0.10, 0.03), 0.15, (180, 180, 180), ""),
    ("creativity_chenille_stems", "bag", (0.28, 0.12, 0.04), 0.10, (0, 0, 0), "deformable porous"),
    ("dasani_water_bottle", "cylinder", (0.066, 0.066, 0.22), 0.52, (0, 0, 360), "no_depth"),
    ("dove_beauty_bar", "box", (0.095, 0.065, 0.035), 0.12, (180, 180, 180), ""),
    ("dr_browns_bottle_brush", "irregular", (0.28, 0.09, 0.05), 0.06, (0, 0, 0), "porous thin"),
    ("easter_turtle_sippy_cup", "irregular", (0.17, 0.09, 0.09), 0.14, (0, 0, 0), ""),
    ("elmers_washable_no_run_school_glue", "irregular", (0.17, 0.07, 0.035), 0.18, (0, 0, 0), ""),
    ("expo_dry_erase_board_eraser", "box", (0.13, 0.055, 0.035), 0.05, (180, 180, 180), ""),
    ("fiskars_scissors_red", "flat", (0.22, 0.09, 0.015), 0.08, (0, 0, 0), "thin"),
    ("fitness_gear_3lb_dumbbell", "cylinder", (0.07, 0.07, 0.16), 1.36, (180, 180, 360), "no_depth"),
    ("folgers_classic_roast_coffee", "cylinder", (0.15, 0.15, 0.16), 0.96, (0, 0, 360), ""),
    ("hanes_tube_socks", "bag", (0.26, 0.12, 0.05), 0.25, (0, 0, 0), "deformable porous"),
    ("i_am_a_bunny_book", "box", (0.21, 0.17, 0.02), 0.35, (180, 180, 180), "thin"),
    ("jane_eyre_dvd", "box", (0.19, 0.135, 0.015), 0.10, (180, 180, 180), "thin"),
    ("kleenex_paper_towels", "box", (0.28, 0.22, 0.11), 0.50, (180, 180, 180), "deformable"),
    ("kleenex_tissue_box", "box", (0.24, 0.12, 0.09), 0.20, (180, 180, 180), ""),
    ("kyjen_squeakin_eggs_plush_puppies", "irregular", (0.20, 0.15, 0.08), 0.12, (0, 0, 0), "deformable porous"),
    ("laugh_out_loud_joke_book", "box", (0.18, 0.11, 0.015), 0.15, (180, 180, 180), "thin"),
    ("oral_b_toothbrush_green", "flat", (0.24, 0.06, 0.02), 0.05, (0, 0, 0), "thin"),
    ("oral_b_toothbrush_red", "flat", (0.24, 0.06, 0.02), 0.05, (0, 0, 0), "thin"),
    ("peva_shower_curtain_liner", "bag", (0.28, 0.22, 0.04), 0.45, (0, 0, 0), "deformable"),
    ("platinum_pets_dog_bowl", "cylinder", (0.17, 0.17, 0.06), 0.26, (0, 0, 360), ""),
    ("rawlings_baseball", "sphere", (0.074, 0.074, 0.074), 0.145, (360, 360, 360), ""),
    ("rolodex_jumbo_pencil_cup", "cylinder", (0.105, 0.105, 0.135), 0.20, (0, 0, 360), "no_depth porous"),
    ("safety_first_outlet_plugs", "box", (0.17, 0.11, 0.03), 0.06, (180, 180, 180), ""),
    ("scotch_bubble_mailer", "bag", (0.30, 0.20, 0.02), 0.05, (0, 0, 0), "deformable thin"),
    ("scotch_duct_tape", "cylinder", (0.10, 0.10, 0.05), 0.25, (180, 180, 360), ""),
    ("soft_white_lightbulb", "box", (0.115, 0.065, 0.065), 0.06, (90, 180, 180), ""),
    ("staples_index_cards", "box", (0.14, 0.085, 0.03), 0.20, (180, 180, 180), ""),
    ("ticonderoga_12_pencils", "box", (0.20, 0.06, 0.015), 0.10, (180, 180, 180), "thin"),
    ("up_glucose_bottle", "cylinder", (0.06, 0.06, 0.18), 0.18, (0, 0, 360), ""),
    ("womens_knit_gloves", "bag", (0.25, 0.10, 0.03), 0.07, (0, 0, 0), "deformable porous thin"),
    ("woods_extension_cord", "irregular", (0.20, 0.13, 0.05), 0.30, (0, 0, 0), ""),
]

assert len(_TABLE) == N_OBJECTS
BIN_IDS = tuple("ABCDEFGHIJKL")


class Catalog:
    """The 39 objects, optionally bound to a models directory holding `objects/NAME.ply` scans."""

    def __init__(self, models_dir: str | Path | None = None):
        self.models_dir = None if models_dir is None else Path(models_dir)
        objs = []
        for i, (name, shape, size, mass, sym, flags) in enumerate(_TABLE, start=1):
            path = None
            if self.models_dir is not None:
                p = self.models_dir / "objects" / f"{name}.ply"
                path = p if p.is_file() else None
            objs.append(CatalogObject(i, name, shape, size, mass, sym, frozenset(flags.split()), path))
        self._objects = tuple(objs)
        self._by_name = {o.name: o for o in objs}

    def __len__(self) -> int:
        return len(self._objects)

    def __iter__(self):
        return iter(self._objects)

    def by_id(self, obj_id: int) -> CatalogObject:
        if not 1 <= obj_id <= len(self._objects):
            raise KeyError(f"unknown object id {obj_id} (valid: 1-{len(self._objects)})")
        return self._objects[obj_id - 1]

    def by_name(self, name: str) -> CatalogObject:
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"unknown object name {name!r}") from None

    def id_of(self, name: str) -> int:
        return self.by_name(name).obj_id

    def names(self) -> list[str]:
        return [o.name for o in self._objects]

    def bin_model_path(self, bin_id: str) -> Path | None:
        """Scan of shelf bin `bin_id` ('A'-'L') or of the tote ('tote')."""
        if self.models_dir is None:
            return None
        p = self.models_dir / "bins" / ("tote.ply" if bin_id == "tote" else f"bin{bin_id}.ply")
        return p if p.is_file() else None


def apc16_to_bop_symmetries(symmetry: tuple[int, int, int]) -> dict:
    """BOP `symmetries_discrete` (flattened 4x4, mm) and `symmetries_continuous` from per-axis orders.

    180 about an axis -> one discrete half-turn; 90 -> quarter, half and three-quarter turns; 360 ->
    a continuous symmetry about that axis. Offsets are zero: our models are centred.
    """
    axes = np.eye(3)
    discrete, continuous = [], []
    for k, order in enumerate(symmetry):
        if order == 360:
            continuous.append({"axis": axes[k].tolist(), "offset": [0.0, 0.0, 0.0]})
        elif order in (90, 180):
            step = np.deg2rad(order)
            for m in range(1, int(round(2 * np.pi / step))):
                discrete.append(_axis_rotation(k, m * step))
        elif order != 0:
            raise ValueError(f"symmetry order must be 0, 90, 180 or 360, got {order}")
    out = {}
    if discrete:
        out["symmetries_discrete"] = [T.reshape(-1).round(12).tolist() for T in discrete]
    if continuous:
        out["symmetries_continuous"] = continuous
    return out


def _axis_rotation(axis: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    T = np.eye(4)
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def read_object_names_mat(path: str | Path) -> list[str]:
    """The object names from the original `objectNames.mat` (a 39x1 cell array)."""
    import scipy.io

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    try:
        m = scipy.io.loadmat(str(path))["objectNames"]
    except (KeyError, ValueError, OSError) as e:
        raise InputError(path, f"not an objectNames .mat file ({e})") from None
    return [str(np.asarray(x).reshape(-1)[0]) for x in np.asarray(m).reshape(-1)]


def catalog_json(catalog: Catalog) -> str:
    return json.dumps([{"obj_id": o.obj_id, "name": o.name, "apc16_symmetry": list(o.symmetry), **o.properties}
                       for o in catalog], indent=1)
