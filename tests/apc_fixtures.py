"""Fixture trees in the original APC 2016 benchmark layout, built from the real sample scene: scene folders under
venue/session/environment/, calibration folders, and `labels.mat` / `objects.mat` written with scipy in the
layout the original `getError.m` reads (cell arrays of structs)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

SAMPLE_NAME = "warehouse/competition/shelf/scene-0006"
DUP_NAME = "office/test/shelf/scene-0000"


def rot(axis: str, deg: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler(axis, deg, degrees=True).as_matrix()


def cells(entries: list[dict]) -> np.ndarray:
    out = np.empty((len(entries), 1), dtype=object)
    for i, e in enumerate(entries):
        out[i, 0] = e
    return out


def copy_scene(sample: Path, dst: Path, objects: list[str] | None = None, n_frames: int = 15) -> Path:
    """The sample scene's files (segm labels included) at `dst`, with its object list replaced by `objects`."""
    dst.mkdir(parents=True)
    info = (sample / "cam.info.txt").read_text().splitlines()
    if objects is not None:
        info = [("# Objects: " + json.dumps(objects)) if line.startswith("# Objects") else line for line in info]
    (dst / "cam.info.txt").write_text("\n".join(info) + "\n")
    for k in range(n_frames):
        for kind in ("color", "depth"):
            shutil.copy(sample / f"frame-{k:06d}.{kind}.png", dst / f"frame-{k:06d}.{kind}.png")
    shutil.copytree(sample / "segm", dst / "segm")
    return dst


def sample_predictions(shared: Path) -> list[dict]:
    from shelftote.apc2016 import read_predictions_mat
    from shelftote.catalog import Catalog

    entries = read_predictions_mat(shared / "apc2016" / "evaluation" / "predictions.mat", Catalog())
    return [e for e in entries if e["scene"] == SAMPLE_NAME]


def benchmark_tree(root: Path, shared: Path) -> dict:
    """Two scenes: the sample at its benchmark name, and a copy of it at office/test/shelf/scene-0000 whose object
    list holds the tissue box twice; `labels.mat`, `objects.mat` and a `predictions.mat` in the original layout.
    Labels and predictions are the original system's own predictions for the sample, moved by known amounts,
    so that every error can be worked out by hand (tests/test_benchmark_import.py does). objects.mat takes the
    joke book's (24) symmetries away (the catalogue gives it 180 about every axis) and flags the bunny book (19)
    deformable (the catalogue does not)."""
    import scipy.io

    from shelftote.catalog import Catalog

    sample = shared / "apc2016" / "sample" / "scene-0000"
    cat = Catalog()
    names = ["creativity_chenille_stems", "i_am_a_bunny_book", "kleenex_tissue_box", "laugh_out_loud_joke_book"]
    copy_scene(sample, root / SAMPLE_NAME)
    copy_scene(sample, root / DUP_NAME, names + ["kleenex_tissue_box"])
    for venue in ("warehouse", "office"):
        shutil.copytree(shared / "apc2016" / "sample" / "calibration", root / venue / "calibration")
    pred = {cat.by_id(e["obj_id"]).name: e["obj_to_world"] for e in sample_predictions(shared)}
    chenille, bunny, tissue, joke = (pred[n] for n in names)
    gt = {  # scene -> [(object, pose, occlusion %)]
        SAMPLE_NAME: [
            ("creativity_chenille_stems", moved(chenille, rot("z", 10), (0.03, 0, 0)), 2.0),
            ("i_am_a_bunny_book", moved(bunny, rot("x", 50), (0, 0.06, 0)), [10.0, np.nan, 20.0]),
            ("kleenex_tissue_box", moved(tissue, rot("z", 170)), 45.0),
            ("laugh_out_loud_joke_book", moved(joke, rot("z", 170), (0, 0, 0.049)), 0.0),
        ],
        DUP_NAME: [
            ("creativity_chenille_stems", chenille, 1.0),
            ("i_am_a_bunny_book", bunny, 1.0),
            ("kleenex_tissue_box", moved(tissue, dt=(0.2, 0, 0)), 1.0),
            ("kleenex_tissue_box", moved(tissue, rot("x", 30), (0.01, 0, 0)), 35.0),
            ("laugh_out_loud_joke_book", joke, 1.0),
        ],
    }
    labels = [{"sceneName": s, "objectName": o, "objectPose": T, "occlusion": np.asarray(occ, dtype=np.float64)}
              for s, lst in gt.items() for o, T, occ in lst]
    scipy.io.savemat(str(root / "labels.mat"), {"labels": cells(labels)})
    objects = []
    for o in cat:
        sym = [0, 0, 0] if o.obj_id == 24 else list(o.symmetry)
        objects.append({"xSymmetry": float(sym[0]), "ySymmetry": float(sym[1]), "zSymmetry": float(sym[2]),
                        "isDeformable": bool(o.is_("deformable") or o.obj_id == 19), "noDepth": o.is_("no_depth"),
                        "isThin": o.is_("thin")})
    scipy.io.savemat(str(root / "objects.mat"), {"objects": cells(objects)})
    nan_pose = np.full((4, 4), np.nan)
    predictions = [(SAMPLE_NAME, n, pred[n], 0.7) for n in names] + [
        (DUP_NAME, "creativity_chenille_stems", chenille, 0.9),
        (DUP_NAME, "i_am_a_bunny_book", nan_pose, 0.5),  # no pose: skipped
        (DUP_NAME, "kleenex_tissue_box", tissue, 0.8),  # nearest label: the 1 cm one, 30 degrees about x
        (DUP_NAME, "kleenex_tissue_box", moved(tissue, dt=(0.2, 0, 0)), 0.6),  # exactly the other label
        (DUP_NAME, "laugh_out_loud_joke_book", joke, 0.0),  # confidence 0: skipped
    ]
    rows = [{"sceneName": s, "objectName": o, "objectPose": T, "confidence": c, "segmPrecision": np.nan,
             "segmRecall": np.nan} for s, o, T, c in predictions]
    scipy.io.savemat(str(root / "predictions.mat"), {"predictions": cells(rows)})
    return {"gt": gt, "pred": pred}


def moved(T, R=np.eye(3), dt=(0, 0, 0)) -> np.ndarray:
    """T with its rotation turned by R (in the object's frame) and its translation moved by dt (world, m)."""
    out = T.copy()
    out[:3, :3] = T[:3, :3] @ R
    out[:3, 3] = T[:3, 3] + np.asarray(dt)
    return out


def training_tree(root: Path, objects=("crayola_24_ct", "rawlings_baseball"), scenes: int = 2, frames: int = 2,
                  h: int = 96, w: int = 128, seed: int = 0) -> list[tuple[str, str, Path]]:
    """The APC 2016 self-supervised training set's layout, small: <env>/<object>/scene-NNNN/ with color, APC-encoded
    depth, masks/ and HHA/ per frame; each object a coloured blob on a grey background at a random place.
    Returns (environment, object, scene folder) for every scene."""
    from shelftote import images

    rng = np.random.default_rng(seed)
    out = []
    colours = {o: rng.integers(40, 220, 3) for o in objects}
    for env in ("shelf", "tote"):
        for obj in objects:
            for s in range(scenes):
                d = root / env / obj / f"scene-{s:04d}"
                (d / "masks").mkdir(parents=True)
                (d / "HHA").mkdir()
                for k in range(frames):
                    y, x = rng.integers(10, h - 40), rng.integers(10, w - 50)
                    mask = np.zeros((h, w), np.uint8)
                    mask[y:y + 30, x:x + 40] = 255
                    color = np.full((h, w, 3), 120, np.uint8)
                    color[mask > 0] = colours[obj]
                    depth = np.full((h, w), 0.6, np.float32)
                    depth[mask > 0] = 0.5
                    images.write_color(d / f"frame-{k:06d}.color.png", color)
                    images.write_png(d / f"frame-{k:06d}.depth.png", images.encode_apc2016_depth(depth))
                    images.write_png(d / "masks" / f"frame-{k:06d}.mask.png", mask)
                    images.write_color(d / "HHA" / f"frame-{k:06d}.HHA.png",
                                       np.stack([mask, mask // 2, np.full_like(mask, 128)], axis=-1))
                out.append((env, obj, d))
    return out
