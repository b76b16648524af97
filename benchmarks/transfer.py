"""Benchmark (issue 21, part 4): does the registered RealSense depth make generated training data transfer better
to the real benchmark? FCN segmentation trained on generated scenes with the new sensor model and on the same
scenes with the old one, both run on the real sample scene (warehouse/competition/shelf/scene-0006, 15 views).

    generators run shelftote --config C.yaml --scenes 40 --seed 100 --split train --out new   # C: use_scans: false
    generators run shelftote --config C-old.yaml ... --out old       # C-old adds sensor: {registered: false}
    shelftote train fcn-seg --data new --variant color+depth --out NEW
    shelftote train fcn-seg --data old --variant color+depth --out OLD
    python benchmarks/transfer.py --model new=NEW/model.pt --model old=OLD/model.pt [--readme]
    # optionally a third, "real look": the scans and textured bins (C-real.yaml: models_dir: .../apc2016/models)
    python benchmarks/transfer.py ... --model "real look=REAL/model.pt"

Scored by the APC 2016 protocol (per view and object P and R, undefined under 200 true-positive pixels; means
over views, then over objects; F from the mean P and R: what `shelftote eval --task segmentation` reports) against
- the sample's ground-truth labels (`segm/`, the benchmark's own annotation): precision, recall, F-score;
- the original APC 2016 system's masks (`masks/`, its FCN's confidences thresholded by its `.thresh.txt`): the
  F-score of agreement. Those are another system's predictions, not ground truth.
Each network's masks are its confidences above its own per-object threshold (FcnSeg.predict). Also writes
benchmarks/figures/transfer.png: the middle view with the ground truth, the original's masks and each network's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> None:
    from baselines.fcn_seg import FcnSeg, TrainConfig, config_from, load_checkpoint
    from eval import segmentation
    from shelftote import apc2016
    from shelftote.catalog import Catalog

    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", default=str(ROOT.parent / "shared" / "data"))
    ap.add_argument("--model", action="append", required=True, help="LABEL=PATH/model.pt (fcn-seg checkpoints)")
    ap.add_argument("--readme", action="store_true")
    ap.add_argument("--block", default="transfer", choices=["transfer", "transfer-pretrained"],
                    help="the docs block to write: the sensor-model experiment, or from scratch against the "
                         "pretrained trunk (per object)")
    a = ap.parse_args()
    scene_dir = Path(a.shared) / "apc2016" / "sample" / "scene-0000"
    cat = Catalog()
    scene = apc2016.read_scene(scene_dir, 0, cat, venue="competition")
    names = sorted({o.name for o in scene.objects})
    ids = {n: cat.id_of(n) for n in names}
    gt = {fr.im_id: fr.label for fr in scene.frames}
    thr, load = apc2016.read_confidences(scene_dir, [o.name for o in scene.objects], len(scene.frames))
    orig = {(fr.im_id, n): load(fr.im_id, n) / 65535.0 > thr[n] for fr in scene.frames for n in names}

    def score(masks) -> dict:
        """The APC 2016 protocol, as `shelftote eval --task segmentation` scores: per view and object P and R
        (undefined under 200 true-positive pixels), each object's mean over its views, and over the objects the
        mean P and R with F from those means; the agreement with the original's masks the same way."""
        out, pr, pr_orig = {}, [], []
        for n in names:
            g = np.array([segmentation.confusion(masks[(k, n)], gt[k] == ids[n]) for k in gt])
            o = np.array([segmentation.confusion(masks[(k, n)], orig[(k, n)]) for k in gt])
            pr.append(segmentation.apc16_object_pr(*g.T))
            pr_orig.append(segmentation.apc16_object_pr(*o.T))
            p, r = pr[-1]
            out[n] = {"precision": round(100 * p, 1), "recall": round(100 * r, 1),
                      "f": round(100 * segmentation.f_score(p, r), 1)}
        m, mo = segmentation.apc16_summary(pr), segmentation.apc16_summary(pr_orig)
        out["mean"] = {"precision": round(m["precision"], 1), "recall": round(m["recall"], 1),
                       "f": round(m["f_score"], 1), "f_vs_original": round(mo["f_score"], 1)}
        return out

    results = {"original system": score(orig)}
    models = {}
    for spec in a.model:
        label, path = spec.split("=", 1)
        cfg = config_from(TrainConfig, load_checkpoint(Path(path), "fcn-seg")["config"], path)
        m = type("Seg", (FcnSeg,), {"variant": cfg.variant, "trunk": cfg.trunk})(checkpoint=path)
        conf, th = m.predict(scene)
        masks = {(k, n): conf[k][ids[n]] > th[ids[n]] for k in conf for n in names}
        models[label] = masks
        results[label] = score(masks)
    print(json.dumps(results, indent=1))
    fig = "transfer.png" if a.block == "transfer" else "transfer-pretrained.png"
    figure(scene, names, ids, gt, orig, models, ROOT / "benchmarks" / "figures" / fig)
    if a.readme and a.block == "transfer-pretrained":
        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        from shelftote.hashing import file_sha256

        head = "| masks | trained on | " + " | ".join(names) + " | mean P / R / F | F vs original's masks |"
        rows = [head, "|" + "---|" * (len(names) + 4)]
        looks = {s.split("=", 1)[0]: training_look(Path(s.split("=", 1)[1])) for s in a.model}
        for label, r in results.items():
            m = r["mean"]
            rows.append(f"| {label} | {looks.get(label, '-')} | "
                        + " | ".join("—" if r[n]["f"] != r[n]["f"] else f"{r[n]['f']}" for n in names)
                        + f" | {m['precision']} / {m['recall']} / {m['f']} | "
                        + ("-" if label == "original system" else f"{m['f_vs_original']}") + " |")
        shas = ", ".join(f"{s.split('=', 1)[0]} {file_sha256(s.split('=', 1)[1])[:12]}" for s in a.model)
        readme.update("transfer-pretrained", (
            "Segmentation on the real sample scene's 15 views (`python benchmarks/transfer.py --block "
            "transfer-pretrained --model LABEL=PATH ... --readme`): F-score per object against its ground-truth "
            "labels (`segm/`) over the 15 views, and the mean P / R / F over the objects, by the APC 2016 protocol "
            "(as `shelftote eval --task segmentation` scores); the networks trained on 40 generated scenes (seed 100), "
            "with the products as procedural stand-ins (procedural) or with the real look (the scanned products, the "
            f"bins textured from their scans; `models_dir`), as each one's manifest says (weights sha256: {shas}); "
            "the original APC 2016 system's own masks scored the same way.\n\n" + "\n".join(rows)
            + "\n\n![segmentation on the real sample](benchmarks/figures/transfer-pretrained.png)\n"))
    elif a.readme:
        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        from generators.shelftote_gen import VERSION as gen_version

        rows = []
        for label, r in results.items():
            m = r["mean"]
            vs = "-" if label == "original system" else f"{m['f_vs_original']}"
            rows.append(f"| {label} | {m['precision']} | {m['recall']} | {m['f']} | {vs} |")
        readme.update("transfer", (
            "Transfer to the real sample scene (`python benchmarks/transfer.py`; issue 21 part 4): fcn-seg color+depth "
            "trained on 40 generated scenes (procedural products) with the registered RealSense depth (new) and on "
            "the same scenes with the earlier color-camera depth (old)"
            + (", and with the registered depth on 40 scenes with the real look (real look: the scanned products, "
               "the bins textured from their scans, `models_dir`)" if "real look" in results else "")
            + f", generator version {gen_version}; run on the 15 real views of the sample "
            "scene; precision / recall / F against its ground-truth labels (`segm/`) by the APC 2016 protocol "
            "over its 4 objects (as `shelftote eval --task segmentation` scores), and the F of agreement with the original APC 2016 system's masks (`masks/` thresholded by "
            "`.thresh.txt`: that system's predictions, not ground truth). The original system's own row is its "
            "masks scored against the same labels.\n\n"
            "| masks | precision | recall | F | F vs original's masks |\n|---|---|---|---|---|\n"
            + "\n".join(rows) + "\n\n![transfer](benchmarks/figures/transfer.png)\n"))


def training_look(checkpoint: Path) -> str:
    """What the generated scenes a checkpoint was trained on looked like, from its manifest: "procedural" (the
    products as procedural stand-ins, `use_scans: false`) or "real look" (the scanned products and the bins
    textured from their scans), read from the shipped manifest's data configuration or, for a model trained here,
    from its data folder's generator_run.json; "unknown" where neither says."""
    import yaml

    man_path = Path(checkpoint).parent / "manifest.json"
    if not man_path.is_file():
        return "unknown"
    man = json.loads(man_path.read_text())
    cfg = None
    configs = man.get("reference", {}).get("data_configs")
    if configs:
        cfg = yaml.safe_load(next(iter(configs.values()))) or {}
    elif man.get("data") and (Path(man["data"]) / "generator_run.json").is_file():
        cfg = json.loads((Path(man["data"]) / "generator_run.json").read_text()).get("config", {})
    if cfg is None:
        return "unknown"
    return "real look" if cfg.get("use_scans", True) else "procedural"


def figure(scene, names, ids, gt, orig, models, path: Path) -> None:
    import cv2

    from shelftote.show import palette

    fr = scene.frames[len(scene.frames) // 2]
    k = fr.im_id
    colors = palette(len(names))

    def panel(masks_of, title):
        img = fr.color.astype(np.float32) * 0.45
        for j, n in enumerate(names):
            m = masks_of(n)
            img[m] = img[m] * 0.3 + colors[j] * 0.7
        img = img.clip(0, 255).astype(np.uint8)
        img = cv2.resize(img, (320, 240), interpolation=cv2.INTER_AREA)
        cv2.putText(img, title, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        return img

    panels = [panel(lambda n: gt[k] == ids[n], "ground truth (segm)"),
              panel(lambda n: orig[(k, n)], "original system's masks")]
    panels += [panel(lambda n, m=m: m[(k, n)], f"fcn-seg, {label}") for label, m in models.items()]
    while len(panels) % 2:
        panels.append(np.zeros_like(panels[0]))
    grid = np.vstack([np.hstack(panels[i:i + 2]) for i in range(0, len(panels), 2)])
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(grid, cv2.COLOR_RGB2BGR))


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main)
