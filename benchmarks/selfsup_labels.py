"""Benchmark: how good the self-supervised labels of `generators run selfsup` are, against the true masks.

    python benchmarks/selfsup_labels.py [--scenes 8] [--readme]

Generates the scenes (one object each, seed 0) into a temporary folder and scores the automatic labels
(`OUT/predictions/selfsup`) with `shelftote eval --task segmentation`: the APC 2016 F-score overall and by the
object flags (deformable, no depth, thin).
"""

import argparse
import sys
import tempfile
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=8)
    ap.add_argument("--readme", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "ss"
        import shelftote

        shelftote.generate("selfsup", scenes=a.scenes, seed=0, split="test", out=out)
        r = shelftote.evaluate("segmentation", dataset=out, predictions=out / "predictions" / "selfsup").result
    t = r["table"]
    parts = {k: t[k] for k in ("all", "deformable", "no_depth", "thin") if t[k].get("n_objects")}
    text = (f"Self-supervised labels (`python benchmarks/selfsup_labels.py --scenes {a.scenes} --readme`: "
            f"{a.scenes} single-object scenes labelled by background subtraction, against the true masks): F "
            + ", ".join(f"{k.replace('_', ' ')} {v['f_score']:.1f} % ({v['n_objects']} scenes)" for k, v in parts.items())
            + f"; pooled pixel IoU {r['pixel']['iou']:.1f} %.")
    print(text)
    if a.readme:
        sys.path.insert(0, str(Path(__file__).parent))
        import readme

        readme.update("selfsup", text)


if __name__ == "__main__":
    from evaluations import run_main

    run_main(main, hard_exit=True)
