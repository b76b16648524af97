"""Benchmark: the Table 2.1- and 2.2-shaped numbers on the embedded mini benchmark, by the shipped networks.

    python benchmarks/minibench_tables.py [--work DIR] [--readme]

One definition of each reference network: every fcn-seg variant that ships (color, color+depth, depth, hha,
color+hha in baselines/reference_models) is scored as shipped, the weights a user of `shelftote eval` gets; the
data-fraction rows, which do not ship, are trained by the shipped color network's own recipe (its manifest's
generator command and data configuration, its training configuration with the fraction changed), and the data
is checked to be the one it was trained on (sha256). Then segmentation (APC 2016 F-score, COCO AP) and pose
(pose-icp on the shipped color network, the ablations pose-icp-gtseg, pose-icp-trimmed, pose-icp-gtseg-trimmed;
apc16 accuracies and BOP AR per view) on the mini benchmark, as a user would with the CLI; the block names the
mini benchmark's content sha256. `--readme` writes the block `minibench-tables`.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import tempfile
import time
from pathlib import Path

# the shipped networks' rows: (label, registered name)
SHIPPED = [("color", "fcn-seg-color"), ("color+depth", "fcn-seg-color-depth"), ("depth", "fcn-seg-depth"),
           ("hha", "fcn-seg-hha"), ("color+hha", "fcn-seg-color-hha"),
           ("color, pretrained trunk", "fcn-seg-color-pretrained"),
           ("color+depth, pretrained trunk", "fcn-seg-color-depth-pretrained")]
FRACTIONS = [("color, 10 % data", 0.1), ("color, 1 % data", 0.01)]
POSE = ["pose-icp", "pose-icp-pretrained", "pose-icp-gtseg", "pose-icp-trimmed", "pose-icp-gtseg-trimmed"]


def recipe(manifest: dict, work: Path) -> dict:
    """The generator parameters of a shipped network's training data (its data_command, with its data configs
    written into `work`)."""
    ref = manifest["reference"]
    for name, text in ref.get("data_configs", {}).items():
        (work / name).write_text(text)
    tok = shlex.split(ref["data_command"])
    assert tok[:3] == ["generators", "run", "shelftote"], ref["data_command"]
    kw = {}
    for flag, value in zip(tok[3::2], tok[4::2]):
        key = flag.lstrip("-").replace("-", "_")
        if key == "out":
            continue
        kw[key] = str(work / value) if key == "config" else int(value) if value.isdigit() else value
    return kw


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--work", help="keep the training data and models here")
    ap.add_argument("--readme", action="store_true")
    a = ap.parse_args()
    work = Path(a.work) if a.work else Path(tempfile.mkdtemp(prefix="shelftote-minibench-"))
    work.mkdir(parents=True, exist_ok=True)
    import shelftote
    from baselines.training import REFERENCE_MODELS
    from shelftote.torchdata import SegmentationFrames

    sys.path.insert(0, str(Path(__file__).parent))
    from evaluations import environment

    seg, train_min, shas = {}, {}, {}
    for variant, name in SHIPPED:
        man = json.loads((REFERENCE_MODELS / name / "manifest.json").read_text())
        train_min[variant] = man["wall_s"] / 60
        shas[name] = man["reference"]["model_sha256"]
        with environment(SHELFTOTE_MODELS=str(work / "no-user-models")):
            r = shelftote.evaluate("segmentation", name, out=work / "eval" / name)
        seg[variant], content = r.result, r.config["dataset_content_sha256"]
        print(f"{variant}: F {seg[variant]['table']['all']['f_score']:.1f}", file=sys.stderr)
    color = json.loads((REFERENCE_MODELS / "fcn-seg-color" / "manifest.json").read_text())
    data = work / "train-data"
    if not (data / "dataset_info.json").is_file():
        t = time.perf_counter()
        shelftote.generate("shelftote", out=data, **recipe(color, work))
        print(f"generated the color network's training data in {time.perf_counter() - t:.0f} s", file=sys.stderr)
    if SegmentationFrames(data).fingerprint() != color["data_sha256"]:
        from shelftote.errors import InputError

        raise InputError(data, "not the data the shipped fcn-seg-color was trained on (sha256 differs)")
    models = work / "models"
    for label, fraction in FRACTIONS:
        out = models / f"fcn-seg-color-{fraction}"
        cfg = {k: v for k, v in color["config"].items() if k in ("epochs", "batch", "lr", "seed")}
        t = time.perf_counter()
        shelftote.train("fcn-seg", data=data, variant="color", fraction=fraction, out=out, **cfg)
        train_min[label] = (time.perf_counter() - t) / 60
        stage = work / "stage" / f"frac-{fraction}" / "fcn-seg-color"  # the registered method looks at SHELFTOTE_MODELS/NAME
        stage.mkdir(parents=True, exist_ok=True)
        for f in ("model.pt", "manifest.json"):
            (stage / f).write_bytes((out / f).read_bytes())
        with environment(SHELFTOTE_MODELS=str(stage.parent)):
            seg[label] = shelftote.evaluate("segmentation", "fcn-seg-color", out=work / "eval" / f"frac-{fraction}").result
        print(f"{label}: F {seg[label]['table']['all']['f_score']:.1f}", file=sys.stderr)
    pose = {}
    for m in POSE:
        with environment(SHELFTOTE_MODELS=str(work / "no-user-models")):
            pose[m] = shelftote.evaluate("pose", m, out=work / "eval" / m).result
        print(f"{m}: {pose[m]['table']['all']['rot_acc']:.1f} / {pose[m]['table']['all']['trans_acc']:.1f}",
              file=sys.stderr)

    def f(v):
        return "—" if v is None or v != v else f"{v:.1f}"

    rows = ["| network (Table 2.1 shape) | all | shelf | tote | COCO AP | train min |", "|---|---|---|---|---|---|"]
    for label, r in seg.items():
        t = r["table"]
        rows.append(f"| fcn-seg {label} | {f(t['all']['f_score'])} | {f(t['shelf']['f_score'])} | "
                    f"{f(t['tote']['f_score'])} | {f(r.get('coco', {}).get('ap'))} | {train_min[label]:.1f} |")
    rows += ["", "| method (Table 2.2 shape) | rot. | trans. | rot. strict | trans. strict | BOP AR | s / scene |",
             "|---|---|---|---|---|---|---|"]
    for m, r in pose.items():
        t, b = r["table"]["all"], r.get("bop", {})
        rows.append(f"| {m} | {f(t['rot_acc'])} | {f(t['trans_acc'])} | {f(t['rot_acc_strict'])} | "
                    f"{f(t['trans_acc_strict'])} | {b.get('ar', float('nan')):.3f} | {r['mean_time_s_per_scene']:.2f} |")
    text = (f"On the embedded mini benchmark (6 generated scenes, content sha256 {content[:12]}; procedural textured "
            f"products, so not comparable with the thesis's real scenes; {seg['color']['n_pairs']} scored "
            f"scene-object pairs), by the shipped fcn-seg networks (trained on 40 other generated scenes, 8 "
            f"epochs, from scratch or, the pretrained rows, a decoder under the frozen ImageNet-pretrained "
            f"EfficientNet-Lite0 towers; weights sha256 " + ", ".join(f"{n} {h[:12]}" for n, h in shas.items())
            + "), the data-fraction rows trained by the color network's recipe "
            "(`python benchmarks/minibench_tables.py --readme`):\n\n"
            + "\n".join(rows) + "\n\nSegmentation: mean % F-score, APC 2016 protocol. Pose: % within 15 degrees / "
            "5 cm (strict: skipped and missing estimates count as failures), and BOP 2019 AR per view. pose-icp "
            "runs on the shipped color network (the main job's), pose-icp-pretrained on the color network on the "
            "pretrained trunk; about 30 objects make the mini benchmark's "
            "rotation accuracy noisy.")
    print(text)
    if a.readme:
        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        readme.update("minibench-tables", text)


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    from evaluations import run_main

    run_main(main, hard_exit=True)
