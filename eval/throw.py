"""Metrics of the throwing benchmark (thesis Chapter 5), from throw logs (shelftote.tossing.ThrowRow):

- grasp success: successful grasps / steps (every step is a grasp attempt);
- throw success: throws that came to rest in the target box / throws (steps whose grasp succeeded);
- picks per hour (Table 5.4's MPPH) of simulated time: 3,600 x throws into the target box / the steps'
  duration, with the primitives' durations we assume (`GRASP_S` per step, `THROW_S` more per throw: the
  simulator runs the motions faster than a UR5, so these stand for the real arm's cycle);
- training curves: grasp success over the last 1,000 grasp attempts and throw success over the last 1,000
  throws (steps whose grasp succeeded), each the plain rate among those attempts made so far, as TossingBot's
  curves are (eval/curves.py `rate_over_last`; NaN before the first attempt)."""

from __future__ import annotations

import numpy as np

from .curves import rate_over_last

GRASP_S = 3.0
THROW_S = 2.5
INTERVAL = 1000


def summarize(rows) -> dict:
    n = len(rows)
    grasps = sum(r.grasp_success for r in rows)
    hits = sum(r.throw_success for r in rows)
    seconds = n * GRASP_S + grasps * THROW_S
    return {"steps": n, "grasps": grasps, "throws_in_box": hits,
            "grasp_success": 100.0 * grasps / n if n else None,
            "throw_success": 100.0 * hits / grasps if grasps else None,
            "mpph": 3600.0 * hits / seconds if seconds else None}


def by_set(rows) -> dict[str, dict]:
    sets: dict[str, list] = {}
    for r in rows:
        sets.setdefault(r.set, []).append(r)
    return {k: summarize(v) for k, v in sets.items()}


def training_curves(rows, interval: int = INTERVAL) -> dict[str, np.ndarray]:
    """Per step of a training log (dicts or ThrowRows with grasp_success and throw_success)."""
    get = (lambda r, k: r[k]) if rows and isinstance(rows[0], dict) else (lambda r, k: getattr(r, k))  # noqa: E731
    gs = np.array([bool(get(r, "grasp_success")) for r in rows], bool)
    ts = np.array([bool(get(r, "throw_success")) for r in rows], bool)
    n = len(rows)
    throws = np.flatnonzero(gs)
    return {"grasp_success": rate_over_last(np.arange(n), gs.astype(np.int64), n, interval),
            "throw_success": rate_over_last(throws, ts[throws].astype(np.int64), n, interval)}


def speeds_by_box_row(rows, boxes: str = "train") -> list[dict]:
    """The release speeds a policy chose, per row of target boxes (the rows at one distance along x from the
    robot, nearest first): over the steps whose grasp succeeded, the mean release speed and the mean ballistic
    speed of their targets (m/s; None where none was thrown) and how many. A policy whose throw does not follow
    the target shows one speed in every row (rows: ThrowRows)."""
    from shelftote import tossing as T

    out = []
    for x in sorted({bx for bx, _ in T.BOXES[boxes]}):
        ks = {k for k, (bx, _) in enumerate(T.BOXES[boxes]) if bx == x}
        sel = [r for r in rows if r.grasp_success and r.target_box in ks and np.isfinite(r.release_speed)]
        out.append({"x_m": x, "throws": len(sel),
                    "release_speed": float(np.mean([r.release_speed for r in sel])) if sel else None,
                    "ballistic_speed": float(np.mean([r.ballistic_speed for r in sel])) if sel else None})
    return out
