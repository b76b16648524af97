"""Benchmark: the Table 2.1- and 2.2-shaped numbers on the embedded mini benchmark, from scratch.

    python benchmarks/minibench_tables.py [--train-scenes 40] [--epochs 8] [--work DIR] [--readme]

Generates the training scenes (`generators run shelftote --seed 100 --split train`), trains every fcn-seg variant
(color, color+depth, depth, hha, color+hha, and color on 10 % and 1 % of the frames) into a models folder of its
own, then scores segmentation (APC 2016 F-score, COCO AP) and pose (pose-icp on the color network, the ablations
pose-icp-gtseg, pose-icp-trimmed, pose-icp-gtseg-trimmed; apc16 accuracies and BOP AR per view) on the mini
benchmark, as a user would with the CLI. `--readme` writes the table into README.md.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

VARIANTS = [("color", "color", 1.0), ("color+depth", "color+depth", 1.0), ("depth", "depth", 1.0),
            ("hha", "hha", 1.0), ("color+hha", "color+hha", 1.0), ("color, 10 % data", "color", 0.1),
            ("color, 1 % data", "color", 0.01)]
POSE = ["pose-icp", "pose-icp-gtseg", "pose-icp-trimmed", "pose-icp-gtseg-trimmed"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--train-scenes", type=int, default=40)
    ap.add_argument("--epochs", type=int, default=8)
    ap.add_argument("--work", help="keep the training data and models here")
    ap.add_argument("--readme", action="store_true")
    a = ap.parse_args()
    work = Path(a.work) if a.work else Path(tempfile.mkdtemp(prefix="shelftote-minibench-"))
    import shelftote

    sys.path.insert(0, str(Path(__file__).parent))
    from evaluations import environment

    models = work / "models"
    data = work / "train-data"
    if not (data / "dataset_info.json").is_file() or a.work is None:
        t = time.perf_counter()
        shelftote.generate("shelftote", scenes=a.train_scenes, seed=100, split="train", out=data)
        print(f"generated {a.train_scenes} training scenes in {time.perf_counter() - t:.0f} s", file=sys.stderr)
    seg, train_s = {}, {}
    for label, variant, fraction in VARIANTS:
        name = f"fcn-seg-{variant.replace('+', '-')}"
        out = models / (name if fraction == 1.0 else f"{name}-{fraction}")
        t = time.perf_counter()
        shelftote.train("fcn-seg", data=data, variant=variant, epochs=a.epochs, fraction=fraction, out=out)
        train_s[label] = time.perf_counter() - t
        res_dir = work / "eval" / label.replace(" ", "_").replace("%", "pct").replace(",", "")
        # the registered method looks at SHELFTOTE_MODELS/NAME: point it at this run's network
        where = out.parent
        if fraction != 1.0:
            stage = work / "stage" / name
            stage.mkdir(parents=True, exist_ok=True)
            for f in ("model.pt", "manifest.json"):
                (stage / f).write_bytes((out / f).read_bytes())
            where = stage.parent
        with environment(SHELFTOTE_MODELS=str(where)):
            seg[label] = shelftote.evaluate("segmentation", name, out=res_dir).result
        print(f"{label}: F {seg[label]['table']['all']['f_score']:.1f}", file=sys.stderr)
    pose = {}
    for m in POSE:
        with environment(SHELFTOTE_MODELS=str(models)):
            pose[m] = shelftote.evaluate("pose", m, out=work / "eval" / m).result
        print(f"{m}: {pose[m]['table']['all']['rot_acc']:.1f} / {pose[m]['table']['all']['trans_acc']:.1f}",
              file=sys.stderr)

    def f(v):
        return "—" if v is None else f"{v:.1f}"

    rows = ["| network (Table 2.1 shape) | all | shelf | tote | COCO AP | train min |", "|---|---|---|---|---|---|"]
    for label, r in seg.items():
        t = r["table"]
        rows.append(f"| fcn-seg {label} | {f(t['all']['f_score'])} | {f(t['shelf']['f_score'])} | "
                    f"{f(t['tote']['f_score'])} | {f(r.get('coco', {}).get('ap'))} | {train_s[label] / 60:.1f} |")
    rows += ["", "| method (Table 2.2 shape) | rot. | trans. | rot. strict | trans. strict | BOP AR | s / scene |",
             "|---|---|---|---|---|---|---|"]
    for m, r in pose.items():
        t, b = r["table"]["all"], r.get("bop", {})
        rows.append(f"| {m} | {f(t['rot_acc'])} | {f(t['trans_acc'])} | {f(t['rot_acc_strict'])} | "
                    f"{f(t['trans_acc_strict'])} | {b.get('ar', float('nan')):.3f} | {r['mean_time_s_per_scene']:.2f} |")
    text = (f"On the embedded mini benchmark (6 generated scenes; procedural textured products, so not comparable "
            f"with the thesis's real scenes), fcn-seg trained from scratch on {a.train_scenes} other generated scenes "
            f"({seg['color']['n_pairs']} scored scene-object pairs), {a.epochs} epochs "
            f"(`python benchmarks/minibench_tables.py --train-scenes {a.train_scenes} --epochs {a.epochs}`):\n\n"
            + "\n".join(rows) + "\n\nSegmentation: mean % F-score, APC 2016 protocol. Pose: % within 15 degrees / "
            "5 cm (strict: skipped and missing estimates count as failures), and BOP 2019 AR per view. pose-icp "
            "runs on the color network; about 30 objects make the mini benchmark's rotation accuracy noisy.")
    print(text)
    if a.readme:
        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        readme.update("minibench-tables", text)


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    from evaluations import exit_after

    exit_after(main)
