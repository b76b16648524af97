"""`shelftote score ...` (registered through the entry-point group `shelftote.commands`)."""

from __future__ import annotations

import argparse
import json


def score_main(argv: list[str]) -> int:
    from . import score
    from .report import json_safe

    p = argparse.ArgumentParser(prog="shelftote score", description="Score prediction files; prints one JSON "
                                "object (NaN as null).")
    sub = p.add_subparsers(dest="task", required=True)
    s = sub.add_parser("pose")
    s.add_argument("--gt", required=True, help="ground truth: a BOP pose CSV, or a canonical dataset folder")
    s.add_argument("--pred", required=True, help="estimates BOP pose CSV")
    s.add_argument("--models-info", help="models_info.json (obj_OBJID.ply beside it for bop); default with a "
                                         "dataset: its models/models_info.json")
    s.add_argument("--split", default="test", help="with a dataset as --gt: which split")
    s.add_argument("--metric", choices=["apc16", "bop"], default="apc16")
    s.add_argument("--errors", help="write one row per scored estimate to this CSV")
    s.add_argument("--intrinsics", help="3x3 camera matrix file, for MSPD of per-image poses")
    s.add_argument("--lenient", action="store_true", help="skip and count bad rows instead of stopping")
    for name in ("suction", "grasp"):
        s = sub.add_parser(name)
        s.add_argument("--labels", required=True, help="an ARC-layout folder (scored on --split) or a label folder")
        s.add_argument("--pred", required=True, help="folder of NAME.npy predictions")
        s.add_argument("--split", default="test")
    s = sub.add_parser("recognition")
    s.add_argument("--episodes", required=True)
    s.add_argument("--pred", required=True)
    s.add_argument("--lenient", action="store_true")
    a = p.parse_args(argv)
    if a.task == "pose":
        out = score.score_pose(a.gt, a.pred, a.models_info, a.metric, a.errors, a.intrinsics, a.lenient, a.split)
    elif a.task == "suction":
        out = score.score_suction(a.labels, a.pred, a.split)
    elif a.task == "grasp":
        out = score.score_grasp(a.labels, a.pred, a.split)
    else:
        out = score.score_recognition(a.episodes, a.pred, a.lenient)
    print(json.dumps(json_safe(out)))
    return 0


def eval_main(argv: list[str]) -> int:
    import sys
    from pathlib import Path

    from . import methods, report

    p = argparse.ArgumentParser(prog="shelftote eval", description="Run (--method) or score (--predictions) a "
                                "method on a benchmark; prints the thesis-shaped table; --out gets results.json, "
                                "the raw predictions and report.html.")
    p.add_argument("--task", required=True, choices=methods.TASKS)
    p.add_argument("--dataset", help="canonical dataset (segmentation, pose), ARC layout folder (suction, grasp) "
                                     "or episodes folder (recognition); default: the embedded mini benchmark")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--method", help="registered name, module:attr or path/to/file.py; several, comma separated, "
                                    "share one table (e.g. a method and its ablations)")
    g.add_argument("--predictions", help="a prediction file/folder in the documented format")
    p.add_argument("--split", default="test")
    p.add_argument("--out", help="output folder (one subfolder per method when there are several)")
    p.add_argument("--no-bop", action="store_true", help="pose: skip the BOP metrics")
    p.add_argument("--regenerate", action="store_true", help="regenerate the embedded mini benchmark first")
    a = p.parse_args(argv)
    if a.dataset is None:
        from shelftote.minibench import mini_benchmark

        a.dataset = str(mini_benchmark(a.task, regenerate=a.regenerate))
    specs = [m for m in a.method.split(",") if m] if a.method else [None]
    loaded = [methods.load(m, a.task) for m in specs] if a.method else [None]  # check them all before running any
    results = []
    for spec, method in zip(specs, loaded):
        out = Path(a.out) if a.out else None
        if out and len(specs) > 1:
            out = out / method.name
        label, result = _evaluate_one(a, method, out)
        results.append((label, result))
    report.print_tables(results)
    if a.out:
        print(f"wrote {a.out}", file=sys.stderr)
    return 0


def _evaluate_one(a, method, out):
    import time
    from pathlib import Path

    from shelftote.errors import InputError
    from shelftote.predictions import read_pose_csv, write_pose_csv

    from . import harness, report

    if out:
        out.mkdir(parents=True, exist_ok=True)
    label = method.name if method else Path(a.predictions).name
    t0 = time.perf_counter()
    meta = {"task": a.task, "dataset": str(Path(a.dataset).resolve()), "split": a.split, "method": label,
            "predictions": a.predictions}
    if a.task in ("pose", "segmentation"):
        from shelftote.bop import Dataset

        ds = Dataset(a.dataset)
        if a.split not in ds.splits():
            raise InputError(a.dataset, f"no split {a.split!r} (have {', '.join(ds.splits()) or 'none'})")
        meta["dataset_sha256"] = ds.metadata_hash()
        if a.task == "pose":
            est = harness.run_pose_method(ds, a.split, method) if method else read_pose_csv(a.predictions)[0]
            result = harness.evaluate_pose(ds, a.split, est, with_bop=not a.no_bop)
            if out:
                write_pose_csv(out / "predictions.csv", est)
        else:
            root = harness.run_segmentation_method(ds, a.split, method, out) if method else Path(a.predictions)
            result = harness.evaluate_segmentation(ds, a.split, root)
    elif a.task in ("suction", "grasp"):
        result = _eval_affordance(a, method, out)
    else:
        result = _eval_recognition(a, method, out)
    meta["wall_s"] = round(time.perf_counter() - t0, 3)
    meta["versions"] = harness.versions()
    if out:
        report.write_json(out / "results.json", {"result": result, "config": meta})
        report.write_html(out / "report.html", result, label, {k: v for k, v in meta.items() if k != "versions"}
                          | {"versions": ", ".join(f"{k} {v}" for k, v in meta["versions"].items())})
    return label, result


def _eval_affordance(a, method, out):
    from pathlib import Path

    import numpy as np

    from shelftote import arc2017

    from . import affordance, score

    root = Path(a.dataset)
    pred_dir = (out / "predictions") if out else None
    if pred_dir:
        pred_dir.mkdir(exist_ok=True)
    protocol = []

    def pairs():
        samples = (arc2017.suction_samples if a.task == "suction" else arc2017.grasp_samples)(root, a.split)
        for name, sample, labels in samples:
            if method:
                pred = np.asarray(method.predict(sample), dtype=np.float64)
                if pred_dir:
                    np.save(pred_dir / f"{name}.npy", pred.astype(np.float32))
            else:
                pred = score.read_affordance_pred(Path(a.predictions) / f"{name}.npy", 2 if a.task == "suction" else 3,
                                                  None if a.task == "suction" else 16)
            if a.task == "suction":
                yield pred, labels()
            else:
                yield from affordance.grasp_rotation_pairs(pred, labels, protocol)

    r = affordance.pooled_precision(pairs(), smooth=a.task == "suction")
    r["task"] = a.task
    if protocol:
        r["protocol"] = protocol[0]
    return r


def _eval_recognition(a, method, out):
    from pathlib import Path

    import numpy as np

    from . import score

    root = Path(a.dataset)
    ep_path = root / "episodes.json"
    if method:
        from .recognition_data import episode_inputs

        lines = ["episode_id,scores,novelty"]
        for e, ep in episode_inputs(root, ("val", "test")):  # train episodes are for training
            s, nov = method.predict(ep)
            lines.append(f"{e['id']},{' '.join(repr(float(x)) for x in np.asarray(s))},{float(nov)!r}")
        pred_path = (out / "predictions.csv") if out else root / ".predictions.partial.csv"
        pred_path.write_text("\n".join(lines) + "\n")
    else:
        pred_path = Path(a.predictions)
    r = score.score_recognition(ep_path, pred_path)
    r["task"] = "recognition"
    return r
