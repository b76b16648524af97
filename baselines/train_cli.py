"""`shelftote train fcn-seg|suction-fcn|grasp-fcn|recognition|push-grasp|throw ...` (registered through the entry-point group
`shelftote.commands`). Each writes model.pt and manifest.json to --out, by default where the registered method
looks ($SHELFTOTE_MODELS, else ~/.cache/shelftote/models/NAME/); prints one JSON line when done."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from shelftote import argtypes


def _log(s: str) -> None:
    print(s, file=sys.stderr, flush=True)


def main(argv: list[str]) -> int:
    print(json.dumps(run(argv)))
    return 0


def run(argv: list[str]) -> dict:
    """`shelftote train ARGV`'s work; returns the summary `main` prints (out, wall_s and what was trained)."""
    return _train(parser().parse_args(argv))


def train(what: str, **params) -> dict:
    """`shelftote.train(WHAT, **params)` (shelftote/api.py)."""
    from shelftote.api import argv_of, parsed

    return _train(parsed(parser().parse_args, [what, *argv_of(params)]))


def parser() -> argparse.ArgumentParser:
    from . import affordance_fcn, fcn_seg, recognition_nets, tossing, trunks, vpg

    p = argparse.ArgumentParser(prog="shelftote train", description="Train a baseline from scratch on CPU.")
    sub = p.add_subparsers(dest="what", required=True)

    s = sub.add_parser("fcn-seg", help="FCN segmentation (Table 2.1)")
    s.add_argument("--data", required=True, help="a canonical dataset with label images (e.g. generated), or the "
                                                   "APC 2016 training set in its original layout")
    s.add_argument("--split", type=argtypes.split_name, help="train on this split only")
    s.add_argument("--variant", choices=fcn_seg.VARIANTS, default="color")
    trunks.add_argument(s, "color and color+depth: its towers under a trained decoder, input 2x downsampled, not 4x")
    s.add_argument("--epochs", type=argtypes.count, default=fcn_seg.TrainConfig.epochs)
    s.add_argument("--batch", type=argtypes.count, default=fcn_seg.TrainConfig.batch)
    s.add_argument("--lr", type=argtypes.positive, default=fcn_seg.TrainConfig.lr)
    s.add_argument("--fraction", type=argtypes.fraction, default=1.0, help="use this fraction of the frames (1 %% / 10 %% ablation)")
    s.add_argument("--environment", choices=fcn_seg.ENVIRONMENTS,
                   help="train on this environment's frames only: the original's separate shelf and tote networks")
    s.add_argument("--workers", type=argtypes.nonneg, default=0, help="DataLoader worker processes when streaming a large set")
    s.add_argument("--seed", type=argtypes.seed, default=0)
    s.add_argument("--out", help="checkpoint folder (default: where the registered method looks)")

    for kind, data_help in (("suction", "an ARC-layout suction folder (e.g. generators run affordance's suction/)"),
                            ("grasp", "an ARC-layout parallel-jaw folder (e.g. generators run affordance's "
                                      "parallel-jaw/)")):
        d = affordance_fcn.AffordanceTrainConfig
        s = sub.add_parser(f"{kind}-fcn", help=f"{kind} affordance FCN (Table 3.1 'ConvNet'); trains on the train split")
        s.add_argument("--data", required=True, help=data_help)
        s.add_argument("--epochs", type=argtypes.count, default=d.epochs)
        s.add_argument("--batch", type=argtypes.count, default=d.batch)
        s.add_argument("--lr", type=argtypes.positive, default=d.lr)
        s.add_argument("--width", type=argtypes.count, default=32 if kind == "suction" else 16, help="channels of the first stage")
        s.add_argument("--seed", type=argtypes.seed, default=0)
        if kind == "grasp":
            s.add_argument("--per-angle", action="store_true", help="the ablation: one network per rotation")
        trunks.add_argument(s, "its towers under a trained decoder; suction input then 2x downsampled, not 4x")
        s.add_argument("--workers", type=argtypes.nonneg, default=0, help="DataLoader worker processes reading the images")
        s.add_argument("--out", help="checkpoint folder (default: where the registered method looks)")

    s = sub.add_parser("recognition", help="recognition networks (Table 3.3): all variants and the two-stage threshold")
    s.add_argument("--data", required=True, help="a products folder (generators run products) with episodes.json")
    recognition_nets.add_train_args(s)
    s.add_argument("--out", help="checkpoint folder (default: where the registered methods look)")

    s = sub.add_parser("push-grasp", help="pushing-for-grasping policies (Tables 4.1-4.2): self-supervised in "
                                          "PushGrasp-v0; resumable (run again with the same --out)")
    s.add_argument("--method", required=True, choices=list(vpg.POLICIES))
    s.add_argument("--steps", type=argtypes.count, required=True, help="training actions in all (a resumed run trains up to it)")
    s.add_argument("--objects", type=argtypes.count, default=10, help="blocks per random training scene")
    s.add_argument("--heuristic-bootstrap", action="store_true",
                   help="the original's option: a push or grasp whose last two tries changed nothing is placed by "
                        "its hand-made rule instead of the network (training only)")
    s.add_argument("--seed", type=argtypes.seed, default=0)
    s.add_argument("--save-every", type=argtypes.count, default=50, help="checkpoint every N steps")
    s.add_argument("--out", help="training folder (default: where the registered method looks)")

    s = sub.add_parser("throw", help="throwing policies (Tables 5.1, 5.2, 5.5): trial and error in Toss-v0; resumable")
    s.add_argument("--method", required=True, choices=list(tossing.POLICIES))
    s.add_argument("--steps", type=argtypes.count, required=True, help="grasp-and-throw steps in all (a resumed run trains up to it)")
    s.add_argument("--seed", type=argtypes.seed, default=0)
    s.add_argument("--save-every", type=argtypes.count, default=50, help="checkpoint every N steps")
    s.add_argument("--out", help="training folder (default: where the registered method looks)")

    return p


def _train(a) -> dict:
    from shelftote.atomic import check_output_folder

    from . import affordance_fcn, fcn_seg, recognition_nets, tossing, trunks, vpg
    from .training import default_checkpoint

    if a.what == "throw":
        from dataclasses import replace

        from shelftote.errors import InputError

        if a.steps < 1 or a.save_every < 1:
            raise InputError(None, "--steps and --save-every must be at least 1")
        cfg = replace(tossing.VARIANTS[a.method], seed=a.seed)
        out = Path(a.out) if a.out else default_checkpoint(a.method).parent
        check_output_folder(out)
        m = tossing.train(a.method, out, a.steps, cfg, save_every=a.save_every, log=_log)
        return {"out": str(out), "wall_s": m["wall_s"], "steps": m["steps"],
                "final_throw_success": m["final_throw_success"]}
    if a.what == "push-grasp":
        from dataclasses import replace

        from shelftote.errors import InputError

        if a.steps < 1 or a.objects < 1 or a.save_every < 1:
            raise InputError(None, "--steps, --objects and --save-every must be at least 1")
        cfg = replace(vpg.VARIANTS[a.method], n_objects=a.objects, seed=a.seed,
                      heuristic_bootstrap=a.heuristic_bootstrap)
        out = Path(a.out) if a.out else default_checkpoint(a.method).parent
        check_output_folder(out)
        m = vpg.train(a.method, out, a.steps, cfg, save_every=a.save_every, log=_log)
        return {"out": str(out), "wall_s": m["wall_s"], "steps": m["steps"], "runs": m["runs"],
                "final_grasp_success": m["final_grasp_success"]}
    if a.what == "fcn-seg":
        cfg = fcn_seg.TrainConfig(a.variant, a.epochs, a.batch, a.lr, a.fraction, a.seed,
                                  environment=a.environment, workers=a.workers, trunk=a.trunk,
                                  scale=fcn_seg.SCALE if a.trunk == trunks.SCRATCH else 2)
        out = Path(a.out) if a.out else fcn_seg.default_checkpoint(a.variant, a.environment, a.trunk).parent
        check_output_folder(out)
        m = fcn_seg.train(a.data, out, cfg, a.split, log=_log)
        summary = {"frames": m["frames"], "final_loss": m["loss"][-1]}
    elif a.what in ("suction-fcn", "grasp-fcn"):
        kind = a.what.split("-")[0]
        per_angle = getattr(a, "per_angle", False)
        scale = (4 if a.trunk == trunks.SCRATCH else 2) if kind == "suction" else 2
        cfg = affordance_fcn.AffordanceTrainConfig(kind, a.epochs, a.batch, a.lr, a.seed, a.width, scale, per_angle,
                                                   a.workers, a.trunk)
        out = Path(a.out) if a.out else default_checkpoint(affordance_fcn.method_name(cfg)).parent
        check_output_folder(out)
        m = affordance_fcn.train(a.data, out, cfg, log=_log)
        summary = {"images": m["images"], "items": m["items"]}
    else:
        out = Path(a.out) if a.out else default_checkpoint(recognition_nets.checkpoint_name(a.trunk)).parent
        check_output_folder(out)
        m = recognition_nets.train_from_args(a.data, out, a, log=_log)
        summary = {k: m[k] for k in ("images", "val_threshold")}
    return {"out": str(out), "wall_s": m["wall_s"], **summary}
