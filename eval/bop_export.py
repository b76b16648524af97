"""Pose estimates as bop_toolkit's evaluator reads them: one row per image (world-frame poses projected into every
view with the view's camera pose from scene_camera.json), in a file named METHOD_DATASET-SPLIT.csv."""

from __future__ import annotations

import re
from pathlib import Path

from shelftote import argtypes
from shelftote.bop import Dataset
from shelftote.errors import InputError
from shelftote.predictions import PoseRows, pose_csv_text


def bop_name(text: str) -> str:
    """A method name as BOP result file names allow it: letters, digits and '-' (bop_toolkit splits the name at
    '_' and drops what follows a '.')."""
    return re.sub(r"[^A-Za-z0-9-]+", "-", text).strip("-") or "method"


def bop_dataset_name(text: str) -> str:
    """A dataset (or split) name as bop_toolkit's file-name parser keeps it whole: letters and digits only (it
    splits DATASET-SPLIT-TYPE at '-', the name at '_', and drops what follows a '.'); lower case, as BOP's own
    dataset names. `shelftote-synthetic-seed2016` -> `shelftotesyntheticseed2016`."""
    return re.sub(r"[^a-z0-9]+", "", text.lower()) or "dataset"


def bop_result_name(method: str, dataset: str, split: str) -> str:
    """METHOD_DATASET-SPLIT.csv, each part as `bop_toolkit`'s eval_bop19_pose.py parses it back."""
    return f"{bop_name(method)}_{bop_dataset_name(dataset)}-{bop_dataset_name(split)}.csv"


def parse_bop_result_name(name: str) -> tuple[str, str, str, str | None]:
    """(method, dataset, split, split type) as bop_toolkit's eval_bop19_pose.py reads a result file's name:
    the base name up to its first '.', split at '_': the method, then DATASET-SPLIT[-TYPE] split at '-'."""
    info = Path(name).name.split(".")[0].split("_")
    dataset_info = info[1].split("-")
    return info[0], dataset_info[0], dataset_info[1], dataset_info[2] if len(dataset_info) > 2 else None


def write_bop_results(out: Path, ds: Dataset, split: str, est: PoseRows, method: str,
                      dataset_name: str | None = None) -> Path:
    """Write `out/METHOD_DATASET-SPLIT.csv` (per-image poses, mm; `bop_result_name`); returns its path. bop_toolkit
    finds the dataset by that DATASET: the folder it evaluates against must be named so (its dataset_params
    registered under it), a link to ours will do."""
    from shelftote.atomic import atomic_file

    from .task_pose import per_view_estimates

    rows = per_view_estimates(ds, split, est)
    path = Path(out) / bop_result_name(method, dataset_name or ds.name, split)
    try:
        with atomic_file(path) as f:
            f.write(pose_csv_text(rows))
    except OSError as e:
        raise InputError(path, f"cannot write ({e.strerror or e})") from None
    return path


def main(argv: list[str]) -> int:
    """`shelftote export-bop-results PRED.csv --dataset DS [--split test] [--method NAME] --out DIR`."""
    import argparse

    from shelftote.predictions import read_pose_csv

    p = argparse.ArgumentParser(prog="shelftote export-bop-results",
                                description="World-frame pose estimates -> per-image rows named as bop_toolkit "
                                            "expects (METHOD_DATASET-SPLIT.csv)")
    p.add_argument("pred", help="a pose CSV (world-frame rows im_id -1, or per-image rows)")
    p.add_argument("--dataset", required=True, help="the canonical dataset the estimates are for")
    p.add_argument("--split", type=argtypes.split_name, default="test")
    p.add_argument("--method", help="method name in the file name (default: the CSV's name)")
    p.add_argument("--dataset-name", help="dataset name in the file name, as registered in bop_toolkit's "
                                          "dataset_params (default: the dataset's name)")
    p.add_argument("--out", required=True, help="output folder")
    a = p.parse_args(argv)
    from shelftote.atomic import check_output_folder

    check_output_folder(a.out)
    ds = Dataset(a.dataset)
    ds.require_split(a.split)
    est, _ = read_pose_csv(a.pred)
    from .task_pose import check_predictions_against

    check_predictions_against(ds, a.split, est, a.pred)
    path = write_bop_results(Path(a.out), ds, a.split, est, a.method or Path(a.pred).stem, a.dataset_name)
    print(path)
    import sys

    method, dataset, _, _ = parse_bop_result_name(path.name)
    if dataset != (a.dataset_name or ds.name):
        print(f"note: bop_toolkit will look for the dataset as {dataset!r} (its file-name rule allows letters and "
              f"digits only); name the dataset folder so, or link it", file=sys.stderr)
    if method != (a.method or Path(a.pred).stem):
        print(f"note: the method is named {method!r} in the file name (bop_toolkit's rule allows letters, digits "
              f"and '-')", file=sys.stderr)
    return 0
