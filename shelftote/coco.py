"""COCO-format segmentation ground truth and results (pycocotools RLE), as bop_toolkit's calc_gt_coco.py writes
them: one `scene_gt_coco.json` per scene (images: the scene's views; annotations: each GT instance's visible mask
as RLE, its amodal box from the full mask, area, `ignore` when less than 10 % visible; categories: the objects)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import images
from .errors import InputError


def rle(mask: np.ndarray) -> dict:
    """pycocotools' compressed RLE of a boolean HxW mask, with `counts` as text (JSON-safe)."""
    from pycocotools import mask as mask_utils

    r = mask_utils.encode(np.asfortranarray(mask.astype(np.uint8)))
    r["counts"] = r["counts"].decode("ascii")
    return r


def coco_bbox(mask: np.ndarray) -> list[float]:
    """[x, y, w, h] of a mask as pycocotools' toBbox gives it (w, h = extent in pixels, max - min + 1)."""
    from pycocotools import mask as mask_utils

    return [float(v) for v in mask_utils.toBbox(mask_utils.encode(np.asfortranarray(mask.astype(np.uint8))))]


def scene_gt_coco(scene_dir: Path, categories: list[dict]) -> dict:
    """The COCO ground truth of one written canonical scene (instance masks in mask/ and mask_visib/,
    scene_gt.json, scene_gt_info.json)."""
    from .textfiles import load_json

    scene_dir = Path(scene_dir)
    gts = load_json(scene_dir / "scene_gt.json")
    info_p = scene_dir / "scene_gt_info.json"
    infos = load_json(info_p) if info_p.is_file() else {}
    out = {"info": {"description": "shelftote scene_gt_coco (bop_toolkit calc_gt_coco layout)"}, "licenses": [],
           "categories": categories, "images": [], "annotations": []}
    ann_id = 1
    for key in sorted(gts, key=int):
        im = int(key)
        rgb = scene_dir / "rgb" / f"{im:06d}.png"
        hdr = images.png_header(rgb) if rgb.is_file() else None
        w, h = (hdr[0], hdr[1]) if hdr else (640, 480)
        out["images"].append({"id": im, "file_name": f"rgb/{im:06d}.png", "width": w, "height": h})
        for g, inst in enumerate(gts[key]):
            vp = scene_dir / "mask_visib" / f"{im:06d}_{g:06d}.png"
            fp = scene_dir / "mask" / f"{im:06d}_{g:06d}.png"
            if not vp.is_file():
                continue
            vis = images.read_uint8(vp) > 0
            if not vis.any():
                continue
            full = images.read_uint8(fp) > 0 if fp.is_file() else vis
            e = infos.get(key, [{}] * (g + 1))[g] if g < len(infos.get(key, [])) else {}
            # visib_fract is unknown where no model was rendered (a visible mask from labels alone): not ignored
            ignore = e.get("px_count_all", 1) > 0 and e.get("visib_fract", 1.0) < 0.1
            out["annotations"].append({"id": ann_id, "image_id": im, "category_id": int(inst["obj_id"]),
                                       "iscrowd": 0, "area": int(vis.sum()), "bbox": coco_bbox(full if full.any() else vis),
                                       "segmentation": rle(vis), "width": w, "height": h,
                                       "ignore": bool(ignore)})
            ann_id += 1
    return out


def segm_ap(gt: dict, results: list[dict]) -> dict:
    """pycocotools' COCOeval (iouType "segm") on `gt` (a COCO dict) and `results` (a list of {image_id,
    category_id, segmentation, score}): AP at IoU .50:.95, .50, .75 and AR@100, percent. Empty results give 0."""
    import contextlib
    import copy
    import io

    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    if not gt["annotations"]:
        raise InputError(None, "no ground-truth masks to compute COCO AP on")
    with contextlib.redirect_stdout(io.StringIO()):
        coco_gt = COCO()
        coco_gt.dataset = copy.deepcopy(gt)
        coco_gt.createIndex()
        if not results:
            return {"ap": 0.0, "ap50": 0.0, "ap75": 0.0, "ar100": 0.0, "n_results": 0}
        coco_dt = coco_gt.loadRes(copy.deepcopy(results))
        ev = COCOeval(coco_gt, coco_dt, iouType="segm")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    s = ev.stats
    return {"ap": 100 * float(s[0]), "ap50": 100 * float(s[1]), "ap75": 100 * float(s[2]),
            "ar100": 100 * float(s[8]), "n_results": len(results)}
