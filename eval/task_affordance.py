"""The affordance tasks (Table 3.1): suction and parallel-jaw grasp affordance maps, scored by the ARC 2017
evaluator (`evaluate.m`, eval/affordance.py: precision of the pixels above the Top-1 / 1 % / 5 % / 10 %
thresholds, pooled over images). Sets labelled with grasp endpoints (the real ARC set) are scored on the original's
40 x 40 grid per rotation; others per pixel (eval.affordance.grasp_rotation_pairs).

Phases (shelftote.protocol.Task): run (the predictions, one image at a time, through shelftote.arc2017's one reader
of the ARC layout: samples, labels, splits), match (per image or rotation: thresholds, TP / FP,
`affordance.match_pair`), accumulate (`affordance.pool`), summarize."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shelftote import arc2017, argtypes
from shelftote.errors import InputError
from shelftote.params import EvalParams, option
from shelftote.predictions import read_affordance_pred

from . import affordance
from . import reference as ref
from .methods import call


@dataclass
class AffordanceScoreParams:
    labels: str = option(None, "an ARC-layout folder (scored on --split) or a label folder", required=True)
    pred: str = option(None, "folder of NAME.npy predictions", required=True)
    split: str = option("test", "with an ARC-layout folder as --labels: which split", parse=argtypes.split_name)


class _AffordanceTask:
    name = ""
    kind = ""
    dataset_help = "an ARC 2017-layout folder (real, or generators run affordance's suction/ or parallel-jaw/)"
    Params = EvalParams  # no options of its own
    ScoreParams = AffordanceScoreParams

    def default_dataset(self, params) -> Path:
        raise InputError(None, f"no embedded mini benchmark for task {self.name!r} yet; pass --dataset (an ARC "
                               "layout folder: shelftote download arc2017-suction, or generators run affordance)")

    def _pairs(self, predictions, protocol: list):
        """(prediction, label) per image (suction) or rotation (grasp) of `run`'s (name, prediction, labels)."""
        for name, pred, labels in predictions:
            if self.kind == "suction":
                yield pred, labels()
            else:
                yield from affordance.grasp_rotation_pairs(pred, labels, protocol)

    def _checked(self, method, name: str, sample) -> np.ndarray:
        try:
            pred = np.asarray(call(method, "predict", f"image {name}", sample), dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise InputError(None, f"method {method.name!r}, image {name}: predict must return numbers ({e})") from None
        want = sample["color"].shape[:2]
        shape = want if self.kind == "suction" else (arc2017.N_ROTATIONS,) + want
        if pred.shape != shape or not np.isfinite(pred).all() or (pred.size and (pred.min() < 0 or pred.max() > 1)):
            raise InputError(None, f"method {method.name!r}, image {name}: predict must return finite values in "
                                   f"[0, 1] of shape {shape}, got {pred.shape}")
        return pred

    def run(self, params, method, out):
        """The predictions, one image at a time (a grasp image's 16 maps are too large to hold for a whole set):
        an iterator of (name, prediction, labels), the method's checked (and saved under `out`) or the
        prediction folder's read; consumed by `match`, which so counts the method's time."""
        root = Path(params.dataset)
        samples = (arc2017.suction_samples if self.kind == "suction" else arc2017.grasp_samples)(root, params.split)
        pred_dir = (out / "predictions") if out else None
        if pred_dir:
            pred_dir.mkdir(exist_ok=True)
        ndim, n_rot = (2, None) if self.kind == "suction" else (3, arc2017.N_ROTATIONS)
        for name, sample, labels in samples:
            if method:
                pred = self._checked(method, name, sample)
                if pred_dir:
                    np.save(pred_dir / f"{name}.npy", pred.astype(np.float32))
            else:
                pred = read_affordance_pred(Path(params.predictions) / f"{name}.npy", ndim, n_rot)
            yield name, pred, labels

    def match(self, params, run) -> tuple[list, str | None]:
        """(per image, or per rotation of a grasp image: {level: (TP, FP)} or None when unlabelled, the grasp
        labels' protocol)."""
        protocol: list = []
        records = [affordance.match_pair(pred, label, smooth=self.kind == "suction")
                   for pred, label in self._pairs(run, protocol)]
        return records, protocol[0] if protocol else None

    def accumulate(self, params, matched) -> tuple[dict, str | None]:
        records, protocol = matched
        return affordance.pool(records), protocol

    def summarize(self, params, accumulated) -> dict:
        r, protocol = accumulated
        r["task"] = self.name
        if protocol:
            r["protocol"] = protocol
        return r

    def score(self, params) -> dict:
        labels, pred_dir = Path(params.labels), Path(params.pred)
        label_dir = labels / "label" if (labels / "label").is_dir() else labels
        protocol: list = []

        def pairs():
            for name in arc2017.split_names(labels, self.kind, params.split):
                if self.kind == "suction":
                    from shelftote import images

                    pred = read_affordance_pred(pred_dir / f"{name}.npy", 2)
                    lab = images.read_affordance_label(label_dir / f"{name}.png")
                    if lab.shape != pred.shape:  # the prediction is the file at fault
                        raise InputError(pred_dir / f"{name}.npy", f"prediction is {pred.shape[1]}x{pred.shape[0]}, "
                                                                   f"its label {lab.shape[1]}x{lab.shape[0]}")
                    yield pred, lab
                else:
                    pred = read_affordance_pred(pred_dir / f"{name}.npy", 3, arc2017.N_ROTATIONS)
                    yield from affordance.grasp_rotation_pairs(
                        pred, arc2017.GraspLabels(label_dir, name, pred.shape[1:]), protocol)

        r = affordance.pooled_precision(pairs(), smooth=self.kind == "suction")
        out = {k: r[k] for k in ("top1", "top1pct", "top5pct", "top10pct", "counts", "n_scored", "n_skipped")}
        if self.kind == "grasp":
            out["protocol"] = protocol[0] if protocol else None
        return out

    def table(self, result: dict, label: str):
        cols = ref.AFFORDANCE_COLUMNS
        rows = [(label, [result[c] for c in cols])]
        rows += [(f"thesis: {k}", v) for k, v in ref.TABLE_3_1[self.kind].items()]
        return [ref.AFFORDANCE_TITLES[c] for c in cols], rows

    def plots(self, result: dict, label: str):
        from .report import figure_png, plt

        fig, ax = plt().subplots(figsize=(6, 3.6))
        xs = [0, 1, 5, 10]
        ax.plot(xs, [result[c] for c in ref.AFFORDANCE_COLUMNS], "o-", lw=2.5, label=label)
        for k, v in ref.TABLE_3_1[self.kind].items():
            ax.plot(xs, v, "--", alpha=0.6, label=f"thesis: {k}")
        ax.set_xticks(xs, ["Top-1", "1%", "5%", "10%"])
        ax.set_xlabel("confidence percentile")
        ax.set_ylabel("precision (%)")
        ax.set_ylim(0, 100)
        ax.legend(fontsize=8)
        return [("Precision vs confidence percentile", figure_png(fig))]

    def html_extra(self, result: dict) -> str:
        if result.get("protocol") == "arc2017-grid":
            return "<p>Scored as evaluate.m scores the real set: on the 40 x 40 grid of each rotation.</p>"
        return ""


class SuctionTask(_AffordanceTask):
    name = "suction"
    kind = "suction"
    title = "Table 3.1-shaped: suction precision (%)"


class GraspTask(_AffordanceTask):
    name = "grasp"
    kind = "grasp"
    title = "Table 3.1-shaped: grasping precision (%)"
