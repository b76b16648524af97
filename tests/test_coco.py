"""COCO masks and mask AP (pycocotools), worked out by hand."""

import json

import numpy as np
import pytest

from shelftote.coco import coco_bbox, rle, segm_ap


def _gt(mask):
    h, w = mask.shape
    return {"images": [{"id": 1, "width": w, "height": h}], "categories": [{"id": 8, "name": "x"}],
            "annotations": [{"id": 1, "image_id": 1, "category_id": 8, "iscrowd": 0, "area": int(mask.sum()),
                             "bbox": coco_bbox(mask), "segmentation": rle(mask)}]}


def test_perfect_and_shifted_predictions():
    m = np.zeros((60, 80), bool)
    m[10:30, 20:40] = True
    assert coco_bbox(m) == [20.0, 10.0, 20.0, 20.0]
    r = segm_ap(_gt(m), [{"image_id": 1, "category_id": 8, "segmentation": rle(m), "score": 0.9}])
    assert r["ap"] == pytest.approx(100.0) and r["ap50"] == pytest.approx(100.0)
    # shifted by 5 px: IoU = 15 x 20 / (400 + 400 - 300) = 0.6, so it counts at IoU 0.50, 0.55, 0.60 of the ten
    # thresholds 0.50:0.95: AP = 3 / 10
    s = np.roll(m, 5, axis=1)
    r = segm_ap(_gt(m), [{"image_id": 1, "category_id": 8, "segmentation": rle(s), "score": 0.9}])
    assert r["ap"] == pytest.approx(30.0) and r["ap50"] == pytest.approx(100.0) and r["ap75"] == pytest.approx(0.0)
    assert segm_ap(_gt(m), [])["ap"] == 0.0
    json.dumps(rle(m))  # JSON-safe


def test_scene_gt_coco_written_with_the_bop_files(tmp_path):
    """A generated-style dataset gets scene_gt_coco.json per scene: one annotation per visible instance mask,
    amodal box from the full mask, RLE decoding back to the mask."""
    from pycocotools import mask as mask_utils

    from shelftote import bop
    from shelftote.atomic import atomic_dir
    from shelftote.catalog import Catalog
    from shelftote.convert import write_models
    from tests.helpers import tiny_scene

    root = tmp_path / "ds"
    with atomic_dir(root) as tmp:
        bop.write_scene(tmp / "test" / "000000", tiny_scene())
        write_models(tmp / "models", Catalog(), [8, 22, 29])
        bop.write_bop_extras(tmp)
        bop.write_dataset_info(tmp, "tiny", ["test"])
    c = json.loads((root / "test" / "000000" / "scene_gt_coco.json").read_text())
    assert [im["id"] for im in c["images"]] == [0, 1]
    anns = [a for a in c["annotations"] if a["image_id"] == 1]
    assert [a["category_id"] for a in anns] == [22, 8]
    m = mask_utils.decode(anns[0]["segmentation"]).astype(bool)
    assert m.sum() == 150 and anns[0]["area"] == 150  # the visible 10 x 15 px of the tissue box
    assert anns[0]["bbox"] == [5.0, 5.0, 20.0, 10.0]  # amodal: the full 10 x 20 px
