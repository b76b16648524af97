"""`shelftote score ...` (registered through the entry-point group `shelftote.commands`)."""

from __future__ import annotations

import argparse
import json
import math


def _clean(o):
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    return o


def score_main(argv: list[str]) -> int:
    from . import score

    p = argparse.ArgumentParser(prog="shelftote score", description="Score prediction files; prints one JSON "
                                "object (NaN as null).")
    sub = p.add_subparsers(dest="task", required=True)
    s = sub.add_parser("pose")
    s.add_argument("--gt", required=True, help="ground truth BOP pose CSV")
    s.add_argument("--pred", required=True, help="estimates BOP pose CSV")
    s.add_argument("--models-info", required=True, help="models_info.json (obj_OBJID.ply beside it for bop)")
    s.add_argument("--metric", choices=["apc16", "bop"], default="apc16")
    s.add_argument("--errors", help="write one row per scored estimate to this CSV")
    s.add_argument("--intrinsics", help="3x3 camera matrix file, for MSPD of per-image poses")
    s.add_argument("--lenient", action="store_true", help="skip and count bad rows instead of stopping")
    for name in ("suction", "grasp"):
        s = sub.add_parser(name)
        s.add_argument("--labels", required=True)
        s.add_argument("--pred", required=True)
    s = sub.add_parser("recognition")
    s.add_argument("--episodes", required=True)
    s.add_argument("--pred", required=True)
    s.add_argument("--lenient", action="store_true")
    a = p.parse_args(argv)
    if a.task == "pose":
        out = score.score_pose(a.gt, a.pred, a.models_info, a.metric, a.errors, a.intrinsics, a.lenient)
    elif a.task == "suction":
        out = score.score_suction(a.labels, a.pred)
    elif a.task == "grasp":
        out = score.score_grasp(a.labels, a.pred)
    else:
        out = score.score_recognition(a.episodes, a.pred, a.lenient)
    print(json.dumps(_clean(out)))
    return 0
