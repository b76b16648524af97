"""The thesis's breakdowns (Tables 2.1 / 2.2), as boolean masks over scored items.

Each item (an estimate, or a scene-object pair) carries its scene's venue, environment and clutter (number of
objects), its object's occlusion (fraction, averaged over views; None = unknown) and flags. As in `getError.m`:
clutter 1-3 / 4-5 / 6+; occlusion < 5 % / 5-30 % / >= 30 %, where an unknown occlusion (the original's nanmean
over views that are all NaN) lands in the >= 30 % column, as the original's if / elseif / else does. `warehouse` includes the competition scenes, which
were recorded in the warehouse (the original's "not office" branch); synthetic scenes belong to neither.
"""

from __future__ import annotations

import numpy as np

from .reference import BREAKDOWN_COLUMNS


def masks(venue, environment, clutter, occlusion, deformable, no_depth, thin) -> dict[str, np.ndarray]:
    venue = np.asarray(venue, dtype=object)
    env = np.asarray(environment, dtype=object)
    clutter = np.asarray(clutter)
    occ = np.array([np.nan if o is None else float(o) for o in occlusion], dtype=np.float64)
    m = {
        "all": np.ones(len(venue), bool),
        "cptn": venue == "competition",
        "office": venue == "office",
        "warehouse": np.isin(venue, ["warehouse", "competition"]),
        "shelf": env == "shelf",
        "tote": env == "tote",
        "clutter_1_3": clutter <= 3,
        "clutter_4_5": (clutter >= 4) & (clutter <= 5),
        "clutter_6": clutter >= 6,
        "occl_lt5": occ < 0.05,
        "occl_5_30": (occ >= 0.05) & (occ < 0.30),
        "occl_gt30": ~(occ < 0.30),  # as getError.m's else branch: an unknown occlusion (NaN) falls through here
        "deformable": np.asarray(deformable, bool),
        "no_depth": np.asarray(no_depth, bool),
        "thin": np.asarray(thin, bool),
    }
    assert list(m) == BREAKDOWN_COLUMNS
    return m


def flags(obj_ids, models_info: dict[int, dict]) -> dict[str, np.ndarray]:
    """Per item: the deformable / no-depth / thin flags of its object, from the dataset's models_info.json (which
    holds the benchmark's objects.mat flags where it was converted with them), else from the catalogue."""
    from shelftote.catalog import Catalog

    cat = Catalog()

    def flag(o: int, f: str) -> bool:
        if f in models_info.get(o, {}):
            return bool(models_info[o][f])
        return cat.by_id(o).is_(f) if 1 <= o <= len(cat) else False

    return {f: np.array([flag(int(o), f) for o in obj_ids], bool) for f in ("deformable", "no_depth", "thin")}
